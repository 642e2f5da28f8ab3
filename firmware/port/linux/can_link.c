/*
 * can_link.c: spec parsing and dispatch to the back-ends (see can_link.h).
 */
#include "can_link.h"

#include <arpa/inet.h>
#include <errno.h>
#include <net/if.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define UDPMC_DEFAULT_PORT 43113u

struct fw_can_link {
    const fw_link_ops_t *ops;
    void *impl;
};

static void set_err(char *err, size_t err_len, const char *msg)
{
    if (err != NULL && err_len > 0u) snprintf(err, err_len, "%s", msg);
}

/* "GROUP[:PORT]" -> group (network order), port. Reasons name the input. */
static int parse_udp(const char *rest, uint32_t *group_be, uint16_t *port,
                     char *err, size_t err_len)
{
    char host[64];
    const char *colon = strrchr(rest, ':');
    const char *port_str = NULL;
    struct in6_addr a6;

    /* IPv6 (bare or [bracketed]) first: it contains colons itself. */
    if (strchr(rest, ':') != colon || rest[0] == '[' ||
        inet_pton(AF_INET6, rest, &a6) == 1) {
        snprintf(err, err_len, "udp_multicast: only IPv4 multicast groups are "
                 "supported, got '%s' (use e.g. udp_multicast:239.74.163.2:43113)", rest);
        return -1;
    }
    size_t host_len = colon ? (size_t)(colon - rest) : strlen(rest);
    if (colon) port_str = colon + 1;
    if (host_len == 0u || host_len >= sizeof host) {
        snprintf(err, err_len, "udp_multicast: missing or bad group in '%s' "
                 "(use udp_multicast:GROUP[:PORT])", rest);
        return -1;
    }
    memcpy(host, rest, host_len);
    host[host_len] = '\0';

    struct in_addr a4;
    if (inet_pton(AF_INET, host, &a4) != 1) {
        snprintf(err, err_len, "udp_multicast: '%s' is not an IPv4 address "
                 "(use a group in 224.0.0.0/4, e.g. 239.74.163.2)", host);
        return -1;
    }
    if ((ntohl(a4.s_addr) & 0xf0000000u) != 0xe0000000u) {
        snprintf(err, err_len, "udp_multicast: %s is not a multicast address "
                 "(use a group in 224.0.0.0/4, e.g. 239.74.163.2)", host);
        return -1;
    }

    unsigned long p = UDPMC_DEFAULT_PORT;
    if (port_str) {
        char *end = NULL;
        errno = 0;
        p = strtoul(port_str, &end, 10);
        if (port_str[0] < '0' || port_str[0] > '9' || errno || *end != '\0' ||
            p == 0u || p > 65535u) {
            snprintf(err, err_len, "udp_multicast: bad port '%s' (1..65535)", port_str);
            return -1;
        }
    }
    *group_be = a4.s_addr;
    *port = (uint16_t)p;
    return 0;
}

fw_can_link_t *fw_link_open(const char *spec, bool allow_real_network,
                            char *err, size_t err_len)
{
    char scratch[2];
    if (err == NULL || err_len == 0u) { err = scratch; err_len = sizeof scratch; }
    err[0] = '\0';
    if (spec == NULL) {
        set_err(err, err_len, "no CAN link given (use socketcan:IFNAME or udp_multicast:GROUP[:PORT])");
        return NULL;
    }

    const fw_link_ops_t *ops = NULL;
    void *impl = NULL;
    static const char sc[] = "socketcan:", um[] = "udp_multicast:";

    if (strncmp(spec, sc, sizeof sc - 1u) == 0) {
        const char *ifname = spec + sizeof sc - 1u;
        size_t n = strlen(ifname);
        if (n == 0u || n >= IFNAMSIZ || strchr(ifname, '/') || strchr(ifname, ' ')) {
            snprintf(err, err_len, "socketcan: bad interface name '%s' "
                     "(1..%d characters, e.g. vcan0)", ifname, IFNAMSIZ - 1);
            return NULL;
        }
        ops = &fw_link_socketcan_ops;
        impl = fw_link_socketcan_open(ifname, err, err_len);
    } else if (strncmp(spec, um, sizeof um - 1u) == 0) {
        uint32_t group_be = 0;
        uint16_t port = 0;
        if (parse_udp(spec + sizeof um - 1u, &group_be, &port, err, err_len) != 0)
            return NULL;
        ops = &fw_link_udpmc_ops;
        impl = fw_link_udpmc_open(group_be, port, allow_real_network, err, err_len);
    } else {
        snprintf(err, err_len, "unknown CAN link '%s' (use socketcan:IFNAME or "
                 "udp_multicast:GROUP[:PORT])", spec);
        return NULL;
    }
    if (impl == NULL) {
        if (err[0] == '\0') set_err(err, err_len, "cannot open the CAN link");
        return NULL;
    }

    fw_can_link_t *link = malloc(sizeof *link);
    if (link == NULL) {
        ops->close(impl);
        set_err(err, err_len, "out of memory");
        return NULL;
    }
    link->ops = ops;
    link->impl = impl;
    return link;
}

int fw_link_send(fw_can_link_t *link, const fw_can_frame_t *frame)
{
    if (link == NULL || frame == NULL) return -EINVAL;
    return link->ops->send(link->impl, frame);
}

size_t fw_link_send_many(fw_can_link_t *link, const fw_can_frame_t *frames, size_t n)
{
    if (link == NULL || (frames == NULL && n > 0u)) return n;
    if (link->ops->send_many != NULL) return link->ops->send_many(link->impl, frames, n);
    size_t failed = 0;
    for (size_t k = 0; k < n; k++) {
        if (link->ops->send(link->impl, &frames[k]) != 0) failed++;
    }
    return failed;
}

int fw_link_set_filter(fw_can_link_t *link, const fw_link_filter_t *filters, size_t n)
{
    if (link == NULL || (filters == NULL && n > 0u) || n > FW_LINK_MAX_FILTERS) return -EINVAL;
    for (size_t k = 0; k < n; k++) {
        if (filters[k].id > 0x7FFu || filters[k].mask > 0x7FFu) return -EINVAL;
    }
    return link->ops->set_filter(link->impl, filters, n);
}

int fw_link_recv(fw_can_link_t *link, fw_can_frame_t *frame, int64_t timeout_us)
{
    if (link == NULL || frame == NULL) return -EINVAL;
    return link->ops->recv(link->impl, frame, timeout_us);
}

int fw_link_fd(const fw_can_link_t *link)
{
    return link ? link->ops->fd(link->impl) : -1;
}

void fw_link_close(fw_can_link_t *link)
{
    if (link == NULL) return;
    link->ops->close(link->impl);
    free(link);
}

/* ------------------------------------------------------ shared helpers */

int64_t fw_link_now_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

int64_t fw_link_deadline_us(int64_t timeout_us)
{
    if (timeout_us < 0) return -1;
    return fw_link_now_us() + timeout_us;
}

int fw_link_wait_readable(int fd, int64_t deadline_us)
{
    struct pollfd pfd = { .fd = fd, .events = POLLIN, .revents = 0 };
    struct timespec ts, *tsp = NULL;
    if (deadline_us >= 0) {
        int64_t left = deadline_us - fw_link_now_us();
        if (left < 0) left = 0;
        ts.tv_sec = (time_t)(left / 1000000);
        ts.tv_nsec = (long)(left % 1000000) * 1000;
        tsp = &ts;
    }
    int rc = ppoll(&pfd, 1, tsp, NULL);
    if (rc < 0) return -errno;
    if (rc == 0) return 0;
    if (pfd.revents & POLLNVAL) return -EBADF;
    return 1;   /* POLLIN, or POLLERR: the read reports the error */
}
