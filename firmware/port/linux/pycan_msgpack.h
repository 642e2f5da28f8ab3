/*
 * pycan_msgpack.h: one CAN frame <-> python-can's udp_multicast datagram.
 *
 * python-can 4.x (can/interfaces/udp_multicast/utils.py) sends every frame as
 * one UDP datagram holding msgpack.packb(map, use_bin_type=True) of
 *
 *   timestamp (float), arbitration_id (int), is_extended_id, is_remote_frame,
 *   is_error_frame (bool), channel (any; usually nil), dlc (int),
 *   data (bin), is_fd, bitrate_switch, error_state_indicator (bool)
 *
 * and receivers build can.Message(check=True, **map). This module converts
 * that map to and from fw_can_frame_t. Pure C: no I/O, no allocation, no
 * statics; safe to call from any thread on distinct buffers.
 *
 * Encoding emits exactly python-can's keys in python-can's order with
 * msgpack-python's choice of formats (smallest int format, float64, bin8,
 * channel nil), so for the same message and timestamp the bytes equal
 * pack_message()'s.
 *
 * Decoding accepts what msgpack-python emits and is tolerant where that is
 * harmless (any int width, float32 or float64 or int timestamp, any scalar
 * for channel, unknown str keys skipped, nil data as empty). It accepts only
 * datagrams that a python-can receiver (unpack_message(check=True) with the
 * timestamp replaced) accepts as the same frame once unknown keys are
 * dropped, and it is stricter: arbitration_id, is_extended_id, dlc and data
 * must be present, keys must be str, a key must not repeat, booleans must be
 * msgpack booleans, ints must be ints, data must be bin (or nil), channel
 * must not be an array or map, ext values are rejected anywhere, and every
 * str must be valid UTF-8 and nested map keys str or bin (as msgpack-python
 * requires); nothing may follow the map. Timestamp values are not checked
 * (python-can receivers replace them with the receive time). As in python-can:
 *   - remote frames: data is ignored, len = dlc (<= 8), payload zeroed;
 *   - CAN FD: dlc is the byte length (<= 64) and must equal the data length;
 *     lengths that have no FD DLC code (e.g. 13) are accepted as python-can does;
 *   - remote + error, remote + FD, bitrate_switch/error_state_indicator on a
 *     classic frame are rejected.
 * Every read is bounds-checked; nested values are skipped to a depth of
 * FW_PYCAN_MAX_DEPTH. Input of any content and length is safe to decode.
 */
#ifndef FW_PYCAN_MSGPACK_H
#define FW_PYCAN_MSGPACK_H

#include <stddef.h>
#include <stdint.h>

#include "fw/can_frame.h"

/* Largest datagram fw_pycan_encode() writes (FD frame with 64 data bytes). */
#define FW_PYCAN_MAX_ENCODED 256u

/* Nesting limit when skipping values the decoder does not interpret. */
#define FW_PYCAN_MAX_DEPTH 8

/* Results; negative values are errors. Numbers are stable (tests use them). */
typedef enum {
    FW_PYCAN_OK          = 0,
    FW_PYCAN_E_ARG       = -1,  /* NULL pointer / bad argument */
    FW_PYCAN_E_TRUNCATED = -2,  /* input ends inside a value */
    FW_PYCAN_E_NOT_MAP   = -3,  /* top level is not a map */
    FW_PYCAN_E_KEY       = -4,  /* key not a str, or repeats; nested key not str/bin */
    FW_PYCAN_E_TYPE      = -5,  /* a known key's value has the wrong type; ext */
    FW_PYCAN_E_MISSING   = -6,  /* arbitration_id/is_extended_id/dlc/data absent */
    FW_PYCAN_E_RANGE     = -7,  /* id, dlc or data length out of range */
    FW_PYCAN_E_FLAGS     = -8,  /* contradictory flags (remote + fd, ...) */
    FW_PYCAN_E_TRAILING  = -9,  /* bytes after the map */
    FW_PYCAN_E_FORMAT    = -10, /* invalid msgpack (0xc1, bad UTF-8, too deep) */
    FW_PYCAN_E_NOSPACE   = -11  /* encode: output buffer too small */
} fw_pycan_result_t;

/*
 * Encodes frame as python-can's msgpack map into out[0..out_len).
 * timestamp_s: seconds (python-can uses time.time()); must be finite, >= 0.
 * Returns the number of bytes written (> 0), FW_PYCAN_E_RANGE/E_FLAGS for a
 * frame python-can would reject (unknown flag bits, id or len out of range,
 * remote + error, remote + FD), FW_PYCAN_E_ARG for a bad timestamp or NULL,
 * FW_PYCAN_E_NOSPACE if out_len is too small (FW_PYCAN_MAX_ENCODED always
 * suffices).
 */
int fw_pycan_encode(const fw_can_frame_t *frame, double timestamp_s,
                    uint8_t *out, size_t out_len);

/*
 * Decodes one datagram buf[0..len) into *frame (fully written on success,
 * unused payload bytes zeroed; untouched on failure).
 * Returns FW_PYCAN_OK or a negative fw_pycan_result_t.
 */
int fw_pycan_decode(const uint8_t *buf, size_t len, fw_can_frame_t *frame);

/* A short constant description of a fw_pycan_result_t. */
const char *fw_pycan_strerror(int result);

#endif /* FW_PYCAN_MSGPACK_H */
