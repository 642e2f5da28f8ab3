/*
 * can_udpmc.c: the udp_multicast back-end, on python-can's wire format
 * (pycan_msgpack.h), so the firmware shares a bus with
 * can.Bus(interface="udp_multicast", channel=GROUP, port=PORT).
 *
 * Two sockets:
 *   rx  bound to GROUP:PORT with SO_REUSEADDR + SO_REUSEPORT (python-can's
 *       sockets bind PORT too), member of GROUP, IP_MULTICAST_ALL off so
 *       other groups joined on this host are not delivered here.
 *   tx  bound to an ephemeral port and connected to GROUP:PORT, TTL 1,
 *       IP_MULTICAST_LOOP on (other local processes must get our frames).
 * Multicast loopback hands our own datagrams to rx as well. python-can sends
 * from PORT itself, so source ports do not tell python-can senders apart, but
 * ours is unique: datagrams from tx's own address and port are dropped, which
 * makes the link behave like SocketCAN without CAN_RAW_RECV_OWN_MSGS.
 *
 * Isolation: unless allow_real_network, open refuses while any non-loopback
 * interface is up (netguard.h), and the membership and tx are pinned to
 * loopback, twice over should an interface come up later: tx is bound to
 * 127.0.0.1 (Linux sends multicast out of the device that owns a bound source
 * address) and IP_MULTICAST_IF is 127.0.0.1 (tests/port checks that frames
 * stay off a link that comes up and takes the multicast route). With allow_real_network both follow the routing table, as
 * python-can's do, so the firmware reaches the same python-can processes.
 */
#include "can_link.h"
#include "netguard.h"
#include "pycan_msgpack.h"

#include <arpa/inet.h>
#include <errno.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

/* python-can reads 4096 bytes at most; anything longer is not a frame. */
#define UDPMC_RX_BUF 4096u

typedef struct {
    int rx;
    int tx;
    struct sockaddr_in tx_local;   /* where our own datagrams come from */
    uint8_t buf[UDPMC_RX_BUF + 1u];
} udpmc_t;

static void udpmc_close(void *impl)
{
    udpmc_t *u = impl;
    if (u == NULL) return;
    if (u->rx >= 0) close(u->rx);
    if (u->tx >= 0) close(u->tx);
    free(u);
}

static int set_int(int fd, int level, int opt, int value)
{
    return setsockopt(fd, level, opt, &value, sizeof value);
}

#define FAIL(...) do { snprintf(err, err_len, __VA_ARGS__); udpmc_close(u); return NULL; } while (0)

void *fw_link_udpmc_open(uint32_t group_be, uint16_t port, bool allow_real_network,
                         char *err, size_t err_len)
{
    char group_str[INET_ADDRSTRLEN];
    struct in_addr group = { .s_addr = group_be };
    inet_ntop(AF_INET, &group, group_str, sizeof group_str);

    if (!allow_real_network) {
        char names[96];   /* keeps the whole reason within a 256-byte buffer */
        int n = fw_netguard_list_up(names, sizeof names);
        if (n < 0) {
            snprintf(err, err_len, "refusing udp_multicast: cannot list network "
                     "interfaces (%s); run inside the armhil namespace "
                     "(scripts/armhil-ns run -- ...) or pass --allow-real-network",
                     strerror(-n));
            return NULL;
        }
        if (n > 0) {
            snprintf(err, err_len, "refusing udp_multicast: non-loopback interface(s) "
                     "up (%s); run inside the armhil namespace (scripts/armhil-ns "
                     "run -- ...) or pass --allow-real-network", names);
            return NULL;
        }
    }

    udpmc_t *u = calloc(1, sizeof *u);
    if (u == NULL) { snprintf(err, err_len, "udp_multicast: out of memory"); return NULL; }
    u->rx = u->tx = -1;

    struct in_addr lo = { .s_addr = htonl(INADDR_LOOPBACK) };
    struct in_addr via = allow_real_network ? (struct in_addr){ .s_addr = htonl(INADDR_ANY) } : lo;
    struct sockaddr_in dst = { .sin_family = AF_INET, .sin_port = htons(port), .sin_addr = group };

    /* rx */
    u->rx = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (u->rx < 0) FAIL("udp_multicast: socket: %s", strerror(errno));
    if (set_int(u->rx, SOL_SOCKET, SO_REUSEADDR, 1) != 0 ||
        set_int(u->rx, SOL_SOCKET, SO_REUSEPORT, 1) != 0)
        FAIL("udp_multicast: SO_REUSEADDR/SO_REUSEPORT: %s", strerror(errno));
    if (set_int(u->rx, IPPROTO_IP, IP_MULTICAST_ALL, 0) != 0)
        FAIL("udp_multicast: IP_MULTICAST_ALL: %s", strerror(errno));
    /* Bound to the group address: only datagrams sent to GROUP:PORT arrive. */
    if (bind(u->rx, (const struct sockaddr *)&dst, sizeof dst) != 0)
        FAIL("udp_multicast: cannot bind %s:%u: %s", group_str, (unsigned)port, strerror(errno));
    struct ip_mreq mreq = { .imr_multiaddr = group, .imr_interface = via };
    if (setsockopt(u->rx, IPPROTO_IP, IP_ADD_MEMBERSHIP, &mreq, sizeof mreq) != 0)
        FAIL("udp_multicast: cannot join %s: %s%s", group_str, strerror(errno),
             errno == ENODEV ? " (no multicast route? scripts/armhil-ns adds "
                               "224.0.0.0/4 dev lo)" : "");

    /* tx */
    u->tx = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (u->tx < 0) FAIL("udp_multicast: socket: %s", strerror(errno));
    if (set_int(u->tx, IPPROTO_IP, IP_MULTICAST_TTL, 1) != 0 ||
        set_int(u->tx, IPPROTO_IP, IP_MULTICAST_LOOP, 1) != 0)
        FAIL("udp_multicast: IP_MULTICAST_TTL/LOOP: %s", strerror(errno));
    if (!allow_real_network &&
        setsockopt(u->tx, IPPROTO_IP, IP_MULTICAST_IF, &lo, sizeof lo) != 0)
        FAIL("udp_multicast: IP_MULTICAST_IF 127.0.0.1: %s", strerror(errno));
    struct sockaddr_in src = { .sin_family = AF_INET, .sin_port = 0, .sin_addr = via };
    if (bind(u->tx, (const struct sockaddr *)&src, sizeof src) != 0)
        FAIL("udp_multicast: cannot bind the send socket: %s", strerror(errno));
    if (connect(u->tx, (const struct sockaddr *)&dst, sizeof dst) != 0)
        FAIL("udp_multicast: cannot send to %s:%u: %s", group_str, (unsigned)port,
             strerror(errno));
    socklen_t sl = sizeof u->tx_local;
    if (getsockname(u->tx, (struct sockaddr *)&u->tx_local, &sl) != 0)
        FAIL("udp_multicast: getsockname: %s", strerror(errno));
    return u;
}

static int udpmc_send(void *impl, const fw_can_frame_t *frame)
{
    udpmc_t *u = impl;
    uint8_t out[FW_PYCAN_MAX_ENCODED];
    struct timespec now;
    clock_gettime(CLOCK_REALTIME, &now);   /* python-can stamps with time.time() */
    double ts = (double)now.tv_sec + (double)now.tv_nsec * 1e-9;

    int n = fw_pycan_encode(frame, ts, out, sizeof out);
    if (n < 0) return -EINVAL;
    ssize_t sent;
    do {
        sent = send(u->tx, out, (size_t)n, 0);
    } while (sent < 0 && errno == EINTR);
    if (sent < 0) return -errno;
    return sent == n ? 0 : -EIO;
}

static bool is_own(const udpmc_t *u, const struct sockaddr_in *from)
{
    return from->sin_port == u->tx_local.sin_port &&
           from->sin_addr.s_addr == u->tx_local.sin_addr.s_addr;
}

static int udpmc_recv(void *impl, fw_can_frame_t *frame, int64_t timeout_us)
{
    udpmc_t *u = impl;
    int64_t deadline = fw_link_deadline_us(timeout_us);
    for (;;) {
        struct sockaddr_in from;
        socklen_t fl = sizeof from;
        ssize_t n = recvfrom(u->rx, u->buf, sizeof u->buf, MSG_DONTWAIT | MSG_TRUNC,
                             (struct sockaddr *)&from, &fl);
        if (n < 0) {
            if (errno == EINTR) continue;
            if (errno != EAGAIN && errno != EWOULDBLOCK) return -errno;
            if (deadline >= 0 && fw_link_now_us() >= deadline) return 0;
            int rc = fw_link_wait_readable(u->rx, deadline);
            if (rc <= 0) return rc;
            continue;
        }
        if (fl >= sizeof from && from.sin_family == AF_INET && is_own(u, &from)) continue;
        if ((size_t)n > UDPMC_RX_BUF) return -EBADMSG;   /* MSG_TRUNC: real length */
        return fw_pycan_decode(u->buf, (size_t)n, frame) == FW_PYCAN_OK ? 1 : -EBADMSG;
    }
}

static int udpmc_fd(const void *impl)
{
    const udpmc_t *u = impl;
    return u->rx;
}

const fw_link_ops_t fw_link_udpmc_ops = {
    .name = "udp_multicast",
    .send = udpmc_send,
    .recv = udpmc_recv,
    .fd = udpmc_fd,
    .close = udpmc_close,
};
