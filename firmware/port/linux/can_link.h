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
 * CAN_RAW_RECV_OWN_MSGS).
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

/* 0 on success, negative errno on failure. */
int fw_link_send(fw_can_link_t *link, const fw_can_frame_t *frame);

/* Waits up to timeout_us (0: poll, <0: forever).
 * Returns 1 with a frame, 0 on timeout, -EBADMSG for a datagram/frame that
 * could not be decoded (counted by the caller), other negative errno on error. */
int fw_link_recv(fw_can_link_t *link, fw_can_frame_t *frame, int64_t timeout_us);

/* File descriptor for poll(); -1 if none. */
int fw_link_fd(const fw_can_link_t *link);

void fw_link_close(fw_can_link_t *link);

#endif /* FW_CAN_LINK_H */
