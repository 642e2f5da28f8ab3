/*
 * pycan_msgpack.c: see pycan_msgpack.h. The decoder is written for fuzzing:
 * every byte is read through rd_*() which checks the bounds first, lengths
 * are compared against what is left before use (never added to a position
 * that could wrap), and recursion is limited to FW_PYCAN_MAX_DEPTH.
 */
#include "pycan_msgpack.h"

#include <stdbool.h>
#include <string.h>

_Static_assert(sizeof(double) == 8, "msgpack float64 needs a 64-bit double");

/* ------------------------------------------------------------------ keys */

/* python-can's keys, in pack_message()'s order (the encoder relies on it). */
enum {
    K_TIMESTAMP,
    K_ARBITRATION_ID,
    K_IS_EXTENDED_ID,
    K_IS_REMOTE_FRAME,
    K_IS_ERROR_FRAME,
    K_CHANNEL,
    K_DLC,
    K_DATA,
    K_IS_FD,
    K_BITRATE_SWITCH,
    K_ERROR_STATE_INDICATOR,
    K_COUNT
};

static const char *const key_names[K_COUNT] = {
    "timestamp", "arbitration_id", "is_extended_id", "is_remote_frame",
    "is_error_frame", "channel", "dlc", "data", "is_fd", "bitrate_switch",
    "error_state_indicator",
};

#define CAN_SFF_ID_LIMIT 0x800u       /* standard ids are < 2^11 */
#define CAN_EFF_ID_LIMIT 0x20000000u  /* extended ids are < 2^29 */
#define CAN_CLASSIC_MAX_LEN 8u

/* ---------------------------------------------------------------- reader */

typedef struct {
    const uint8_t *buf;
    size_t len;
    size_t pos;   /* invariant: pos <= len */
} reader_t;

static size_t rd_left(const reader_t *r) { return r->len - r->pos; }

static bool rd_u8(reader_t *r, uint8_t *v)
{
    if (rd_left(r) < 1u) return false;
    *v = r->buf[r->pos++];
    return true;
}

/* Big-endian unsigned of n (1, 2, 4 or 8) bytes. */
static bool rd_be(reader_t *r, size_t n, uint64_t *v)
{
    if (rd_left(r) < n) return false;
    uint64_t x = 0;
    for (size_t i = 0; i < n; i++) x = (x << 8) | r->buf[r->pos + i];
    r->pos += n;
    *v = x;
    return true;
}

static bool rd_skip(reader_t *r, uint64_t n)
{
    if ((uint64_t)rd_left(r) < n) return false;
    r->pos += (size_t)n;
    return true;
}

/* Strict UTF-8 as CPython decodes it: no overlong forms, no surrogates,
 * nothing above U+10FFFF, no truncated sequences. */
static bool utf8_valid(const uint8_t *s, size_t n)
{
    size_t i = 0;
    while (i < n) {
        uint8_t c = s[i];
        size_t more;
        uint8_t lo = 0x80, hi = 0xbf;   /* range of the first continuation byte */
        if (c < 0x80u) { i++; continue; }
        else if (c >= 0xc2u && c <= 0xdfu) more = 1;
        else if (c >= 0xe0u && c <= 0xefu) {
            more = 2;
            if (c == 0xe0u) lo = 0xa0;        /* overlong */
            else if (c == 0xedu) hi = 0x9f;   /* surrogates */
        } else if (c >= 0xf0u && c <= 0xf4u) {
            more = 3;
            if (c == 0xf0u) lo = 0x90;        /* overlong */
            else if (c == 0xf4u) hi = 0x8f;   /* > U+10FFFF */
        } else {
            return false;
        }
        if (n - i - 1u < more) return false;
        if (s[i + 1] < lo || s[i + 1] > hi) return false;
        for (size_t k = 2; k <= more; k++)
            if (s[i + k] < 0x80u || s[i + k] > 0xbfu) return false;
        i += more + 1u;
    }
    return true;
}

typedef enum {
    MP_NIL, MP_BOOL, MP_UINT, MP_NINT, MP_FLOAT, MP_STR, MP_BIN,
    MP_ARRAY, MP_MAP
} mp_kind_t;

typedef struct {
    mp_kind_t kind;
    uint64_t u;      /* BOOL: 0/1; UINT: value; ARRAY/MAP: element count;
                        STR/BIN: payload length */
    size_t off;      /* STR/BIN: payload offset in buf */
} mp_val_t;

/*
 * Reads one value's head. For str/bin the payload is bounds-checked and
 * consumed (a str must be valid UTF-8); for arrays and maps only the count is
 * read (the elements follow). Returns FW_PYCAN_OK, FW_PYCAN_E_TRUNCATED,
 * FW_PYCAN_E_FORMAT (0xc1, bad UTF-8) or FW_PYCAN_E_TYPE (ext).
 */
static int rd_head(reader_t *r, mp_val_t *v)
{
    uint8_t t;
    uint64_t n = 0;
    size_t width = 0;

    if (!rd_u8(r, &t)) return FW_PYCAN_E_TRUNCATED;
    v->u = 0;
    v->off = 0;

    if (t <= 0x7fu) { v->kind = MP_UINT; v->u = t; return FW_PYCAN_OK; }
    if (t >= 0xe0u) { v->kind = MP_NINT; return FW_PYCAN_OK; }
    if (t >= 0x80u && t <= 0x8fu) { v->kind = MP_MAP; v->u = t & 0x0fu; return FW_PYCAN_OK; }
    if (t >= 0x90u && t <= 0x9fu) { v->kind = MP_ARRAY; v->u = t & 0x0fu; return FW_PYCAN_OK; }
    if (t >= 0xa0u && t <= 0xbfu) { v->kind = MP_STR; n = t & 0x1fu; goto payload; }

    switch (t) {
    case 0xc0: v->kind = MP_NIL; return FW_PYCAN_OK;
    case 0xc2: v->kind = MP_BOOL; v->u = 0; return FW_PYCAN_OK;
    case 0xc3: v->kind = MP_BOOL; v->u = 1; return FW_PYCAN_OK;
    case 0xc4: v->kind = MP_BIN; width = 1; break;
    case 0xc5: v->kind = MP_BIN; width = 2; break;
    case 0xc6: v->kind = MP_BIN; width = 4; break;
    case 0xc7: case 0xc8: case 0xc9:
    case 0xd4: case 0xd5: case 0xd6: case 0xd7: case 0xd8:
        /* ext: python-can never sends one, and msgpack-python turns some
         * (type -1, timestamps) into errors: rejected outright. */
        return FW_PYCAN_E_TYPE;
    case 0xca: v->kind = MP_FLOAT;
        return rd_skip(r, 4) ? FW_PYCAN_OK : FW_PYCAN_E_TRUNCATED;
    case 0xcb: v->kind = MP_FLOAT;
        return rd_skip(r, 8) ? FW_PYCAN_OK : FW_PYCAN_E_TRUNCATED;
    case 0xcc: case 0xcd: case 0xce: case 0xcf:
        v->kind = MP_UINT;
        return rd_be(r, (size_t)1 << (t - 0xccu), &v->u) ? FW_PYCAN_OK
                                                          : FW_PYCAN_E_TRUNCATED;
    case 0xd0: case 0xd1: case 0xd2: case 0xd3: {
        size_t w = (size_t)1 << (t - 0xd0u);
        uint64_t raw;
        if (!rd_be(r, w, &raw)) return FW_PYCAN_E_TRUNCATED;
        uint64_t sign = (uint64_t)1 << (w * 8u - 1u);
        if (raw & sign) { v->kind = MP_NINT; }
        else { v->kind = MP_UINT; v->u = raw; }
        return FW_PYCAN_OK;
    }
    case 0xd9: v->kind = MP_STR; width = 1; break;
    case 0xda: v->kind = MP_STR; width = 2; break;
    case 0xdb: v->kind = MP_STR; width = 4; break;
    case 0xdc: case 0xdd:
        v->kind = MP_ARRAY;
        return rd_be(r, t == 0xdc ? 2u : 4u, &v->u) ? FW_PYCAN_OK : FW_PYCAN_E_TRUNCATED;
    case 0xde: case 0xdf:
        v->kind = MP_MAP;
        return rd_be(r, t == 0xde ? 2u : 4u, &v->u) ? FW_PYCAN_OK : FW_PYCAN_E_TRUNCATED;
    default: /* 0xc1: never used */
        return FW_PYCAN_E_FORMAT;
    }

    if (!rd_be(r, width, &n)) return FW_PYCAN_E_TRUNCATED;
payload:
    if ((uint64_t)rd_left(r) < n) return FW_PYCAN_E_TRUNCATED;
    v->u = n;
    v->off = r->pos;
    r->pos += (size_t)n;
    /* msgpack-python (raw=False) fails on a str that is not UTF-8. */
    if (v->kind == MP_STR && !utf8_valid(r->buf + v->off, (size_t)n)) return FW_PYCAN_E_FORMAT;
    return FW_PYCAN_OK;
}

/* Skips one complete value of any kind. */
static int rd_skip_value(reader_t *r, int depth)
{
    mp_val_t v;
    int rc = rd_head(r, &v);
    if (rc != FW_PYCAN_OK) return rc;
    if (v.kind != MP_ARRAY && v.kind != MP_MAP) return FW_PYCAN_OK;
    if (depth >= FW_PYCAN_MAX_DEPTH) return FW_PYCAN_E_FORMAT;

    /* Every element takes at least one byte: a count larger than what is
     * left is truncated, and the loop below is bounded by the input size. */
    uint64_t elems = v.u;
    if (v.kind == MP_MAP) {
        if (elems > (uint64_t)rd_left(r) / 2u) return FW_PYCAN_E_TRUNCATED;
        elems *= 2u;
    } else if (elems > (uint64_t)rd_left(r)) {
        return FW_PYCAN_E_TRUNCATED;
    }
    for (uint64_t i = 0; i < elems; i++) {
        if (v.kind == MP_MAP && i % 2u == 0u) {
            /* msgpack-python's strict_map_key: keys are str or bin only. */
            mp_val_t key;
            rc = rd_head(r, &key);
            if (rc != FW_PYCAN_OK) return rc;
            if (key.kind != MP_STR && key.kind != MP_BIN) return FW_PYCAN_E_KEY;
            continue;
        }
        rc = rd_skip_value(r, depth + 1);
        if (rc != FW_PYCAN_OK) return rc;
    }
    return FW_PYCAN_OK;
}

static int match_key(const reader_t *r, const mp_val_t *key)
{
    for (int k = 0; k < K_COUNT; k++) {
        size_t n = strlen(key_names[k]);
        if (key->u == n && memcmp(r->buf + key->off, key_names[k], n) == 0) return k;
    }
    return -1;
}

/* --------------------------------------------------------------- decode */

int fw_pycan_decode(const uint8_t *buf, size_t len, fw_can_frame_t *frame)
{
    if (buf == NULL || frame == NULL) return FW_PYCAN_E_ARG;

    reader_t r = { buf, len, 0 };
    mp_val_t v;
    int rc = rd_head(&r, &v);
    if (rc != FW_PYCAN_OK) return rc;
    if (v.kind != MP_MAP) return FW_PYCAN_E_NOT_MAP;
    uint64_t entries = v.u;
    if (entries > (uint64_t)rd_left(&r) / 2u) return FW_PYCAN_E_TRUNCATED;

    bool seen[K_COUNT] = { false };
    bool flag[K_COUNT] = { false };   /* values of the boolean keys */
    uint64_t arb_id = 0, dlc = 0, data_len = 0;
    size_t data_off = 0;

    for (uint64_t e = 0; e < entries; e++) {
        mp_val_t key;
        rc = rd_head(&r, &key);
        if (rc != FW_PYCAN_OK) return rc;
        if (key.kind != MP_STR) return FW_PYCAN_E_KEY;
        int k = match_key(&r, &key);
        if (k < 0) {                       /* unknown key: skip its value */
            rc = rd_skip_value(&r, 1);
            if (rc != FW_PYCAN_OK) return rc;
            continue;
        }
        if (seen[k]) return FW_PYCAN_E_KEY;
        seen[k] = true;

        rc = rd_head(&r, &v);
        if (rc != FW_PYCAN_OK) return rc;
        switch (k) {
        case K_CHANNEL:                    /* any scalar; not interpreted */
            if (v.kind == MP_ARRAY || v.kind == MP_MAP) return FW_PYCAN_E_TYPE;
            break;
        case K_TIMESTAMP:
            if (v.kind != MP_FLOAT && v.kind != MP_UINT && v.kind != MP_NINT)
                return FW_PYCAN_E_TYPE;
            break;
        case K_ARBITRATION_ID:
        case K_DLC:
            if (v.kind == MP_NINT) return FW_PYCAN_E_RANGE;
            if (v.kind != MP_UINT) return FW_PYCAN_E_TYPE;
            if (k == K_DLC) dlc = v.u; else arb_id = v.u;
            break;
        case K_DATA:
            if (v.kind == MP_NIL) { data_len = 0; break; }
            if (v.kind != MP_BIN) return FW_PYCAN_E_TYPE;
            data_len = v.u;
            data_off = v.off;
            break;
        default:                           /* the boolean keys */
            if (v.kind != MP_BOOL) return FW_PYCAN_E_TYPE;
            flag[k] = v.u != 0;
            break;
        }
    }
    if (r.pos != r.len) return FW_PYCAN_E_TRAILING;

    if (!seen[K_ARBITRATION_ID] || !seen[K_IS_EXTENDED_ID] || !seen[K_DLC] ||
        !seen[K_DATA])
        return FW_PYCAN_E_MISSING;

    bool ext = flag[K_IS_EXTENDED_ID], rtr = flag[K_IS_REMOTE_FRAME];
    bool err = flag[K_IS_ERROR_FRAME], fd = flag[K_IS_FD];
    if (rtr && (err || fd)) return FW_PYCAN_E_FLAGS;
    if (!fd && (flag[K_BITRATE_SWITCH] || flag[K_ERROR_STATE_INDICATOR]))
        return FW_PYCAN_E_FLAGS;
    if (arb_id >= (ext ? CAN_EFF_ID_LIMIT : CAN_SFF_ID_LIMIT)) return FW_PYCAN_E_RANGE;
    if (dlc > (fd ? FW_CAN_MAX_LEN : CAN_CLASSIC_MAX_LEN)) return FW_PYCAN_E_RANGE;
    if (!rtr && data_len != dlc) return FW_PYCAN_E_RANGE;

    memset(frame, 0, sizeof *frame);
    frame->id = (uint32_t)arb_id;
    frame->len = (uint8_t)dlc;
    frame->flags = (uint8_t)((ext ? FW_CAN_FLAG_EXTENDED : 0u) |
                             (rtr ? FW_CAN_FLAG_REMOTE : 0u) |
                             (fd ? FW_CAN_FLAG_FD : 0u) |
                             (err ? FW_CAN_FLAG_ERROR : 0u));
    if (!rtr && dlc > 0u) memcpy(frame->data, buf + data_off, (size_t)dlc);
    return FW_PYCAN_OK;
}

/* --------------------------------------------------------------- encode */

typedef struct {
    uint8_t *buf;
    size_t cap;
    size_t pos;
    bool overflow;
} writer_t;

static void wr_bytes(writer_t *w, const void *p, size_t n)
{
    if (w->overflow || w->cap - w->pos < n) { w->overflow = true; return; }
    if (n > 0u) memcpy(w->buf + w->pos, p, n);
    w->pos += n;
}

static void wr_u8(writer_t *w, uint8_t b) { wr_bytes(w, &b, 1); }

static void wr_be(writer_t *w, uint64_t x, size_t n)
{
    uint8_t tmp[8];
    for (size_t i = 0; i < n; i++) tmp[i] = (uint8_t)(x >> (8u * (n - 1u - i)));
    wr_bytes(w, tmp, n);
}

static void wr_key(writer_t *w, int k)
{
    size_t n = strlen(key_names[k]);   /* all < 32: fixstr */
    wr_u8(w, (uint8_t)(0xa0u | n));
    wr_bytes(w, key_names[k], n);
}

/* msgpack-python's choice: the smallest unsigned format. */
static void wr_uint(writer_t *w, uint32_t x)
{
    if (x <= 0x7fu) { wr_u8(w, (uint8_t)x); }
    else if (x <= 0xffu) { wr_u8(w, 0xcc); wr_be(w, x, 1); }
    else if (x <= 0xffffu) { wr_u8(w, 0xcd); wr_be(w, x, 2); }
    else { wr_u8(w, 0xce); wr_be(w, x, 4); }
}

static void wr_bool(writer_t *w, bool b) { wr_u8(w, b ? 0xc3 : 0xc2); }

int fw_pycan_encode(const fw_can_frame_t *frame, double timestamp_s,
                    uint8_t *out, size_t out_len)
{
    if (frame == NULL || out == NULL) return FW_PYCAN_E_ARG;
    /* Finite and >= 0 (python-can's check); NaN fails both comparisons. */
    if (!(timestamp_s >= 0.0 && timestamp_s <= 1e300)) return FW_PYCAN_E_ARG;

    const unsigned known = FW_CAN_FLAG_EXTENDED | FW_CAN_FLAG_REMOTE |
                           FW_CAN_FLAG_FD | FW_CAN_FLAG_ERROR;
    if (frame->flags & ~known) return FW_PYCAN_E_FLAGS;
    bool ext = (frame->flags & FW_CAN_FLAG_EXTENDED) != 0u;
    bool rtr = (frame->flags & FW_CAN_FLAG_REMOTE) != 0u;
    bool fd = (frame->flags & FW_CAN_FLAG_FD) != 0u;
    bool err = (frame->flags & FW_CAN_FLAG_ERROR) != 0u;
    if (rtr && (err || fd)) return FW_PYCAN_E_FLAGS;
    if (frame->id >= (ext ? CAN_EFF_ID_LIMIT : CAN_SFF_ID_LIMIT)) return FW_PYCAN_E_RANGE;
    if (frame->len > (fd ? FW_CAN_MAX_LEN : CAN_CLASSIC_MAX_LEN)) return FW_PYCAN_E_RANGE;

    writer_t w = { out, out_len, 0, false };
    uint64_t bits;
    memcpy(&bits, &timestamp_s, sizeof bits);
    size_t data_len = rtr ? 0u : frame->len;

    wr_u8(&w, (uint8_t)(0x80u | K_COUNT));          /* fixmap, 11 entries */
    wr_key(&w, K_TIMESTAMP);        wr_u8(&w, 0xcb); wr_be(&w, bits, 8);
    wr_key(&w, K_ARBITRATION_ID);   wr_uint(&w, frame->id);
    wr_key(&w, K_IS_EXTENDED_ID);   wr_bool(&w, ext);
    wr_key(&w, K_IS_REMOTE_FRAME);  wr_bool(&w, rtr);
    wr_key(&w, K_IS_ERROR_FRAME);   wr_bool(&w, err);
    wr_key(&w, K_CHANNEL);          wr_u8(&w, 0xc0);
    wr_key(&w, K_DLC);              wr_uint(&w, frame->len);
    wr_key(&w, K_DATA);             wr_u8(&w, 0xc4); wr_u8(&w, (uint8_t)data_len);
    wr_bytes(&w, frame->data, data_len);
    wr_key(&w, K_IS_FD);            wr_bool(&w, fd);
    wr_key(&w, K_BITRATE_SWITCH);   wr_bool(&w, false);
    wr_key(&w, K_ERROR_STATE_INDICATOR); wr_bool(&w, false);

    if (w.overflow) return FW_PYCAN_E_NOSPACE;
    return (int)w.pos;
}

const char *fw_pycan_strerror(int result)
{
    switch (result) {
    case FW_PYCAN_OK: return "ok";
    case FW_PYCAN_E_ARG: return "bad argument";
    case FW_PYCAN_E_TRUNCATED: return "truncated msgpack";
    case FW_PYCAN_E_NOT_MAP: return "not a msgpack map";
    case FW_PYCAN_E_KEY: return "key not a str or repeated";
    case FW_PYCAN_E_TYPE: return "value of the wrong type";
    case FW_PYCAN_E_MISSING: return "required key missing";
    case FW_PYCAN_E_RANGE: return "id, dlc or data length out of range";
    case FW_PYCAN_E_FLAGS: return "contradictory frame flags";
    case FW_PYCAN_E_TRAILING: return "bytes after the map";
    case FW_PYCAN_E_FORMAT: return "invalid msgpack";
    case FW_PYCAN_E_NOSPACE: return "output buffer too small";
    default: return "unknown error";
    }
}
