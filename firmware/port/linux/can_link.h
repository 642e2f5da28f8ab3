/*
 * can_link.h: the Linux port's CAN back-ends behind one interface.
 *
 * Specs:
 *   "socketcan:IFNAME"            raw CAN socket (vcan0, can0)
 *   "udp_multicast:GROUP[:PORT]"  python-can's udp_multicast wire format
 *                                 (msgpack map per frame; IPv4 group; port
 *                                 default 43113)
 * The udp_multicast back-end refuses to open when any non-loopback interface
 * is up, unless allow_real_network is set: its frames must never leave a
 * private network namespace.
 *
 * Own frames are not received back (like SocketCAN without
 * CAN_RAW_RECV_OWN_MSGS); other processes on the bus do get them.
 *
 * Spec errors are reported by fw_link_open with one line naming the input:
 * IPv6 or non-multicast groups (udp_multicast needs 224.0.0.0/4), bad ports,
 * bad interface names, unknown prefixes; a kernel without SocketCAN or a
 * missing interface is reported as such.
 *
 * Threads: a link may be used by one sending and one receiving thread at the
 * same time; two threads must not receive (or send) on one link concurrently.
 * Ownership: fw_link_open allocates, fw_link_close frees. Nothing here is
 * async-signal-safe.
 */
#ifndef FW_CAN_LINK_H
#define FW_CAN_LINK_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "fw/can_frame.h"

typedef struct fw_can_link fw_can_link_t;

/* Opens a link; NULL on failure with a one-line reason in err. */
fw_can_link_t *fw_link_open(const char *spec, bool allow_real_network,
                            char *err, size_t err_len);

/* 0 on success, negative errno on failure: -EINVAL for a frame the bus cannot
 * carry (unknown flag bits, id >= 2^11 / 2^29, len > 8 / 64, remote + FD or
 * remote + error), -EPROTONOSUPPORT for an FD frame on a SocketCAN interface
 * without CAN FD, else the socket's errno (-ENOBUFS: TX queue full). */
int fw_link_send(fw_can_link_t *link, const fw_can_frame_t *frame);

/* Sends frames[0..n) in order, in as few system calls as the back-end can
 * (udp_multicast: one sendmmsg). Returns how many could not be sent (0: all
 * sent); a frame the bus cannot carry is skipped as fw_link_send would refuse
 * it, and the rest are still sent. */
size_t fw_link_send_many(fw_can_link_t *link, const fw_can_frame_t *frames, size_t n);

/* Receive filter with SocketCAN's meaning (CAN_RAW_FILTER): a frame is
 * delivered when (frame id & mask) == (id & mask) for one of the n filters,
 * whatever its flags (an extended or remote frame on a matching id still
 * arrives, so the caller can count it). Standard-id bits only (id, mask <=
 * 0x7FF). n == 0 removes the filter (everything arrives).
 *   socketcan      CAN_RAW_FILTER on the socket.
 *   udp_multicast  a kernel BPF prefilter on the receive socket: it drops
 *                  datagrams with python-can's exact classical-frame layout
 *                  and a standard id no filter matches; anything it cannot
 *                  read (other layouts, extended ids, garbage) still arrives
 *                  and is decoded (and rejected) in user space as before.
 *                  The same program also drops our own datagrams in the
 *                  kernel, whether or not a filter is set (see can_udpmc.c).
 * Returns 0 or a negative errno (-EINVAL for n > FW_LINK_MAX_FILTERS or a
 * mask/id beyond 11 bits). */
#define FW_LINK_MAX_FILTERS 8
typedef struct {
    uint32_t id;
    uint32_t mask;
} fw_link_filter_t;
int fw_link_set_filter(fw_can_link_t *link, const fw_link_filter_t *filters, size_t n);

/* Waits up to timeout_us (0: poll, <0: forever).
 * Returns 1 with a frame, 0 on timeout, -EBADMSG for a datagram/frame that
 * could not be decoded (counted by the caller), other negative errno on error.
 * A signal that interrupts the wait returns -EINTR (so a SIGINT/SIGTERM handler
 * that sets a flag is seen promptly); the caller may simply call again.
 * Own frames are dropped inside and do not end the wait early. */
int fw_link_recv(fw_can_link_t *link, fw_can_frame_t *frame, int64_t timeout_us);

/* File descriptor for poll() (readable when a frame may be waiting; a call to
 * fw_link_recv(..., 0) then returns 1, or 0 if it was an own frame); -1 if none. */
int fw_link_fd(const fw_can_link_t *link);

/* Closes the sockets and frees the link; NULL is ignored. */
void fw_link_close(fw_can_link_t *link);

/* ---- Port-internal: the back-end table (can_socketcan.c, can_udpmc.c) ----
 * fw_link_open() parses the spec and picks a table; the functions above only
 * dispatch. Not for use outside firmware/port/linux and its tests. */
typedef struct {
    const char *name;                                   /* "socketcan", ... */
    int  (*send)(void *impl, const fw_can_frame_t *frame);
    /* optional (NULL: one send per frame); returns the frames not sent */
    size_t (*send_many)(void *impl, const fw_can_frame_t *frames, size_t n);
    int  (*set_filter)(void *impl, const fw_link_filter_t *filters, size_t n);
    int  (*recv)(void *impl, fw_can_frame_t *frame, int64_t timeout_us);
    int  (*fd)(const void *impl);
    void (*close)(void *impl);
} fw_link_ops_t;

extern const fw_link_ops_t fw_link_socketcan_ops;
extern const fw_link_ops_t fw_link_udpmc_ops;

/* ifname: 1..IFNAMSIZ-1 chars. NULL on failure with a reason in err. */
void *fw_link_socketcan_open(const char *ifname, char *err, size_t err_len);

/* group_be: IPv4 multicast group, network byte order; port: host order.
 * Refuses (NULL, reason in err) while a non-loopback interface is up unless
 * allow_real_network. */
void *fw_link_udpmc_open(uint32_t group_be, uint16_t port, bool allow_real_network,
                         char *err, size_t err_len);

/* Waits until fd is readable or the CLOCK_MONOTONIC deadline_us passes
 * (deadline_us < 0: forever). 1 readable, 0 timed out, negative errno. */
int fw_link_wait_readable(int fd, int64_t deadline_us);

/* CLOCK_MONOTONIC in microseconds. */
int64_t fw_link_now_us(void);

/* Deadline for a timeout as fw_link_recv takes it (<0 stays <0: forever). */
int64_t fw_link_deadline_us(int64_t timeout_us);

#endif /* FW_CAN_LINK_H */
