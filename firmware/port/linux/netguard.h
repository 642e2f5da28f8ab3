/*
 * netguard.h: which network interfaces could carry multicast off this host.
 *
 * The udp_multicast back-end may only run where loopback is the only
 * interface that is up (a private network namespace, scripts/armhil-ns).
 * This module lists the others.
 *
 * It asks the kernel over netlink (getifaddrs(3)), which answers for the
 * calling process's network namespace. /sys/class/net is NOT used: after a
 * plain `unshare --net` sysfs still shows the namespace of whoever mounted
 * it (the host's eth0), so it would give the wrong answer either way.
 */
#ifndef FW_NETGUARD_H
#define FW_NETGUARD_H

#include <stddef.h>

/*
 * Writes the names of the interfaces that are up (IFF_UP) and not loopback
 * (IFF_LOOPBACK), sorted, each once, separated by ", ", NUL-terminated, into
 * names[0..names_len) (truncated with "..." if it does not fit; names may be
 * NULL when names_len is 0).
 * Returns how many there are (0: only loopback is up), or a negative errno
 * when the interfaces cannot be listed (callers must then refuse: fail closed).
 */
int fw_netguard_list_up(char *names, size_t names_len);

#endif /* FW_NETGUARD_H */
