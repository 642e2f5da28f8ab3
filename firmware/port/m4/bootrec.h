/*
 * bootrec.h: the boot configuration as records of exact integers, for a
 * target that cannot parse the Linux build's SI options (no floating point).
 * Hardware-free: the M4 image takes them over its UART (main.c), the host
 * build runs this module under tests (ctypes).
 *
 * A record is one line (no terminator here):
 *   F <field> <elem> <value_nano>   a field of fw/ctrl_cfg.h by its table name,
 *                                   element 0..count-1, nano-SI (int64)
 *   P <param> <joint> <value_q16>   a parameter of fw/params.h by its name,
 *                                   joint 0..2 (0 if not per joint), PS_VALUE's Q16
 * e.g. "F rate_hz 0 1000000000000", "P p 1 6553600". The Linux build prints
 * every record of the configuration its options give (`armfw
 * --print-boot-records OPTIONS`, firmware/port/linux/options.c) in the order
 * fw_bootrec_render gives: every field and element in the field table's
 * order, then every parameter and joint in the parameter table's.
 *
 * Taking records: the configuration starts as fw_ctrl_cfg_default() (the
 * core's defaults, what armfw starts from), each field record goes through
 * fw_cfg_field_set() and each parameter record through fw_param_set(): the
 * core's own setters and range checks, as armfw's option rows use them. A
 * parameter refused as out of range may depend on a record still to come
 * (an integral clamp above the effort limit in force until the effort limit
 * record arrives), so the refused ones are retried at the end, pass after
 * pass while any more is taken; then fw_ctrl_cfg_check(). Every record's
 * value ends up in force whatever the records' order.
 *
 * Identity: fw_bootrec_render writes a configuration's records back from its
 * fields (fw_cfg_field_get, fw_param_get), so equal record lists mean equal
 * fields; fw_bootrec_crc32 is the CRC-32 (zlib's) of all of them, each
 * followed by '\n' - exactly the bytes armfw --print-boot-records prints, so
 * a launcher compares one number. A field's nano-SI value is clamped to the
 * field's range when written: a stored value at the edge of the range can
 * convert back to a nano value just outside it (the Q format rounds), and
 * the clamped value sets the same stored value.
 *
 * No statics, no allocation, no floating point.
 */
#ifndef FW_BOOTREC_H
#define FW_BOOTREC_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "fw/ctrl_cfg.h"
#include "fw/params.h"

/* The longest record line, without terminator. */
#define FW_BOOTREC_LINE_MAX 64u
#define FW_BOOTREC_RETRY_MAX (3u * FW_PARAM_COUNT)

typedef struct {
    fw_ctrl_cfg_t cfg;          /* the configuration being built */
    uint16_t taken;             /* records applied */
    uint16_t refused;           /* records refused for good */
    uint8_t  deferred;          /* parameter records to retry at the end */
    struct {
        uint8_t  param;
        uint8_t  joint;
        uint32_t value_q16;
    } retry[FW_BOOTREC_RETRY_MAX];
} fw_bootrec_t;

typedef enum {
    FW_BOOTREC_OK = 0,
    FW_BOOTREC_DEFERRED = 1,    /* a parameter out of range for now: retried at the end */
    FW_BOOTREC_SYNTAX = 2,      /* not a record line */
    FW_BOOTREC_UNKNOWN = 3,     /* no field or parameter of that name */
    FW_BOOTREC_BAD_INDEX = 4,   /* element or joint out of range */
    FW_BOOTREC_OUT_OF_RANGE = 5 /* a field value its row refuses */
} fw_bootrec_result_t;

/* Starts from fw_ctrl_cfg_default(). */
void fw_bootrec_begin(fw_bootrec_t *b);

/* Applies one record line (len bytes, no terminator). Anything but OK and
 * DEFERRED counts in b->refused and leaves the configuration unchanged. */
fw_bootrec_result_t fw_bootrec_take(fw_bootrec_t *b, const char *line, size_t len);

/* Retries the deferred parameters, then checks the whole configuration.
 * Returns the number of problems (0: b->cfg may run); up to max of them are
 * written to out (may be NULL if max is 0): a deferred parameter still
 * refused ("refused by its row"), then fw_ctrl_cfg_check()'s. Records
 * refused by fw_bootrec_take are the caller's to report (b->refused). */
unsigned fw_bootrec_finish(fw_bootrec_t *b, fw_cfg_problem_t *out, unsigned max);

/* How many records a configuration has (the same for every configuration). */
unsigned fw_bootrec_count(void);

/* Writes record `index` (0..fw_bootrec_count()-1) of cfg to out, without a
 * terminator, NUL-terminated; returns its length (0 past the end). */
size_t fw_bootrec_render(const fw_ctrl_cfg_t *cfg, unsigned index, char out[FW_BOOTREC_LINE_MAX]);

/* CRC-32 (IEEE 802.3, zlib's crc32) of every record of cfg, each followed by '\n'. */
uint32_t fw_bootrec_crc32(const fw_ctrl_cfg_t *cfg);

/* The CRC-32 of n more bytes, from crc (0 to start). */
uint32_t fw_crc32_update(uint32_t crc, const void *data, size_t n);

/* Writes v in decimal to out (at least 21 bytes), NUL-terminated; returns
 * the length. For records and the port's reports (no printf in the image). */
size_t fw_bootrec_format_i64(int64_t v, char *out);

#endif /* FW_BOOTREC_H */
