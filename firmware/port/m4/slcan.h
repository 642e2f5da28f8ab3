/*
 * slcan.h: the SLCAN (Lawicel) text protocol of serial USB-CAN adapters, as
 * the adapter end speaks it: lines in, frames and answers out. Hardware-free
 * (no board header): the M4 image runs it on its UART, the host build runs
 * it under tests (ctypes).
 *
 * Lines end with CR (LF is taken as a terminator too; empty lines are
 * ignored, python-can sends one after S<n>). A line is one of
 *   frames   tIIILDD..  standard data frame (III hex id <= 7FF, L 0..8, 2L hex digits)
 *            TIIIIIIIILDD..  extended (id <= 1FFFFFFF)
 *            rIIIL / RIIIIIIIIL  remote frames (no data)
 *            dIIIL.. / DIIIIIIIIL.. / bIIIL.. / BIIIIIIIIL..  CAN FD (L hex
 *            0..F, the FD length code; b/B with bit-rate switch)
 *   commands O (open), C (close), S0..S8 (bit rate, while closed), V
 *            (version), N (serial number), F (status flags), Z0 (no
 *            timestamps); L, s, Z1, M, m, W, Y and the like are well-formed
 *            but not supported here (refused)
 *   port     lines starting with '!': the port's own (fw_slcan_line says so,
 *            the port handles them)
 * Hex digits in either case. Anything else is rejected: a frame line of the
 * wrong length or with a bad digit, an id or length out of range, an unknown
 * command letter, a line longer than FW_SLCAN_LINE_MAX (discarded up to its
 * terminator, never written past the buffer). A rejected line never affects
 * the next one: each line is decoded on its own, from its first byte.
 *
 * Answers, as Lawicel: CR for a command done, BEL (0x07) for one refused or
 * a line rejected; V, N, F answer with their value ("V0101\r"). Frames
 * received are not acknowledged with z/Z: python-can does not read them, and
 * the UART's time is better spent on frames.
 *
 * Frames out: fw_slcan_encode writes t/T/r/R lines (classical frames only).
 *
 * No statics, no allocation; one reader per byte stream.
 */
#ifndef FW_SLCAN_H
#define FW_SLCAN_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "fw/can_frame.h"

/* The longest line accepted: 'D' + 8 id digits + length code + 64 bytes. */
#define FW_SLCAN_LINE_MAX (1u + 8u + 1u + 2u * 64u)
/* The longest line fw_slcan_encode writes, with its CR: 'T' + 8 + 1 + 16 + CR. */
#define FW_SLCAN_ENCODE_MAX (1u + 8u + 1u + 16u + 1u)
/* The longest answer to a command, with its CR. */
#define FW_SLCAN_REPLY_MAX 8u

/* Line assembly from a byte stream. */
typedef struct {
    char     buf[FW_SLCAN_LINE_MAX];
    uint16_t len;
    bool     too_long;   /* the line under way overflowed: discarded at its end */
} fw_slcan_reader_t;

typedef enum {
    FW_SLCAN_MORE = 0,   /* no complete line yet */
    FW_SLCAN_LINE = 1,   /* a line: *line, *len (without its terminator) */
    FW_SLCAN_TOO_LONG = 2 /* a line longer than FW_SLCAN_LINE_MAX ended; rejected */
} fw_slcan_feed_t;

void fw_slcan_reader_init(fw_slcan_reader_t *r);

/* Takes one byte. On FW_SLCAN_LINE, *line points into r (valid until the
 * next call) and *len > 0; empty lines give FW_SLCAN_MORE. */
fw_slcan_feed_t fw_slcan_feed(fw_slcan_reader_t *r, uint8_t byte, const char **line, size_t *len);

/* The adapter's state. */
typedef struct {
    bool    open;        /* O: frames flow; C: they do not */
    bool    may_open;    /* set by the port once it can run (O is refused before) */
    uint8_t bitrate;     /* S<n>: 0..8 (8: 1 Mbit/s) */
} fw_slcan_state_t;

void fw_slcan_state_init(fw_slcan_state_t *st);

typedef enum {
    FW_SLCAN_L_FRAME = 0,   /* *frame is a frame for the node (channel open); no answer */
    FW_SLCAN_L_REPLY = 1,   /* a command, done: send reply */
    FW_SLCAN_L_REFUSED = 2, /* well-formed but refused now or not supported: send reply (BEL) */
    FW_SLCAN_L_PORT = 3,    /* a '!' line: the port's */
    FW_SLCAN_L_BAD = 4      /* malformed or unknown: send reply (BEL) and count it */
} fw_slcan_line_t;

/* Decodes one line (from fw_slcan_feed) against the adapter's state and
 * runs its command. reply (FW_SLCAN_REPLY_MAX bytes) gets the answer to send
 * (*reply_len bytes, 0 for a frame or a port line). A frame while the channel
 * is closed is FW_SLCAN_L_REFUSED. */
fw_slcan_line_t fw_slcan_line(fw_slcan_state_t *st, const char *line, size_t len,
                              fw_can_frame_t *frame, char reply[FW_SLCAN_REPLY_MAX],
                              size_t *reply_len);

/* Only the frame syntax: true and *frame for a valid frame line (any of the
 * letters above), false otherwise (not a frame, or a malformed one). */
bool fw_slcan_decode_frame(const char *line, size_t len, fw_can_frame_t *frame);

/* Writes the line of a classical frame (t/T/r/R, with its CR) to out
 * (FW_SLCAN_ENCODE_MAX bytes); returns its length, or 0 for a frame SLCAN's
 * classical lines cannot carry (FD, error, len > 8, id out of range). */
size_t fw_slcan_encode(const fw_can_frame_t *frame, char out[FW_SLCAN_ENCODE_MAX]);

#endif /* FW_SLCAN_H */
