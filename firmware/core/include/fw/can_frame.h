/*
 * fw/can_frame.h: the CAN frame as the firmware core sees it.
 *
 * Hardware-free: every CAN back-end (SocketCAN, python-can's udp_multicast
 * wire format, a test double) converts its own representation to this one.
 * The core never sees sockets or file descriptors.
 */
#ifndef FW_CAN_FRAME_H
#define FW_CAN_FRAME_H

#include <stdint.h>

#define FW_CAN_FLAG_EXTENDED 0x01u /* 29-bit identifier */
#define FW_CAN_FLAG_REMOTE   0x02u /* RTR frame, no data */
#define FW_CAN_FLAG_FD       0x04u /* CAN FD frame (len up to 64) */
#define FW_CAN_FLAG_ERROR    0x08u /* error frame */

#define FW_CAN_MAX_LEN 64u

typedef struct {
    uint32_t id;      /* 11- or 29-bit identifier, without flag bits */
    uint8_t  len;     /* payload length in bytes, 0..8 (0..64 for FD) */
    uint8_t  flags;   /* FW_CAN_FLAG_* */
    uint8_t  data[FW_CAN_MAX_LEN];
} fw_can_frame_t;

#endif /* FW_CAN_FRAME_H */
