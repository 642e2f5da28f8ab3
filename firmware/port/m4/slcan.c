/* slcan.c: the SLCAN line protocol, adapter side (slcan.h). */
#include "slcan.h"

#include <string.h>

#define CR '\r'
#define BEL '\a'

/* CAN FD length codes (DLC 9..15 mean 12..64 bytes). */
static const uint8_t FD_LEN[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};

void fw_slcan_reader_init(fw_slcan_reader_t *r)
{
    memset(r, 0, sizeof *r);
}

fw_slcan_feed_t fw_slcan_feed(fw_slcan_reader_t *r, uint8_t byte, const char **line, size_t *len)
{
    if (byte == (uint8_t)CR || byte == (uint8_t)'\n') {
        const bool too_long = r->too_long;
        const size_t n = r->len;
        r->len = 0;
        r->too_long = false;
        if (too_long) {
            return FW_SLCAN_TOO_LONG;
        }
        if (n == 0u) {
            return FW_SLCAN_MORE;
        }
        *line = r->buf;
        *len = n;
        return FW_SLCAN_LINE;
    }
    if (r->len < FW_SLCAN_LINE_MAX) {
        r->buf[r->len++] = (char)byte;
    } else {
        r->too_long = true;
    }
    return FW_SLCAN_MORE;
}

void fw_slcan_state_init(fw_slcan_state_t *st)
{
    st->open = false;
    st->may_open = false;
    st->bitrate = 8u;
}

static int hex_digit(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    return -1;
}

/* n hex digits at s: true and *value. */
static bool hex_value(const char *s, size_t n, uint32_t *value)
{
    uint32_t v = 0;
    for (size_t k = 0; k < n; k++) {
        const int d = hex_digit(s[k]);
        if (d < 0) {
            return false;
        }
        v = (v << 4) | (uint32_t)d;
    }
    *value = v;
    return true;
}

bool fw_slcan_decode_frame(const char *line, size_t len, fw_can_frame_t *frame)
{
    if (len == 0u) {
        return false;
    }
    bool extended, remote = false, fd = false;
    switch (line[0]) {
    case 't': extended = false; break;
    case 'T': extended = true; break;
    case 'r': extended = false; remote = true; break;
    case 'R': extended = true; remote = true; break;
    case 'd': case 'b': extended = false; fd = true; break;
    case 'D': case 'B': extended = true; fd = true; break;
    default: return false;
    }
    const size_t id_digits = extended ? 8u : 3u;
    if (len < 1u + id_digits + 1u) {
        return false;
    }
    uint32_t id, code;
    if (!hex_value(line + 1, id_digits, &id) || id > (extended ? 0x1FFFFFFFu : 0x7FFu) ||
        !hex_value(line + 1 + id_digits, 1u, &code) || (!fd && code > 8u)) {
        return false;
    }
    const uint8_t n = fd ? FD_LEN[code] : (uint8_t)code;
    const size_t data_at = 1u + id_digits + 1u;
    if (len != data_at + (remote ? 0u : 2u * n)) {
        return false;
    }
    fw_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = id;
    f.len = n;
    f.flags = (uint8_t)((extended ? FW_CAN_FLAG_EXTENDED : 0u) | (remote ? FW_CAN_FLAG_REMOTE : 0u) |
                        (fd ? FW_CAN_FLAG_FD : 0u));
    if (!remote) {
        for (uint8_t k = 0; k < n; k++) {
            uint32_t b;
            if (!hex_value(line + data_at + 2u * k, 2u, &b)) {
                return false;
            }
            f.data[k] = (uint8_t)b;
        }
    }
    *frame = f;
    return true;
}

static fw_slcan_line_t answer(fw_slcan_line_t kind, const char *text, char *reply, size_t *reply_len)
{
    const size_t n = strlen(text);
    memcpy(reply, text, n);
    *reply_len = n;
    return kind;
}

fw_slcan_line_t fw_slcan_line(fw_slcan_state_t *st, const char *line, size_t len,
                              fw_can_frame_t *frame, char reply[FW_SLCAN_REPLY_MAX],
                              size_t *reply_len)
{
    static const char OK[] = {CR, '\0'}, ERR[] = {BEL, '\0'};
    *reply_len = 0;
    if (len == 0u) {
        return answer(FW_SLCAN_L_BAD, ERR, reply, reply_len);
    }
    switch (line[0]) {
    case 't': case 'T': case 'r': case 'R': case 'd': case 'D': case 'b': case 'B':
        if (!fw_slcan_decode_frame(line, len, frame)) {
            return answer(FW_SLCAN_L_BAD, ERR, reply, reply_len);
        }
        return st->open ? FW_SLCAN_L_FRAME : answer(FW_SLCAN_L_REFUSED, ERR, reply, reply_len);
    case '!':
        return FW_SLCAN_L_PORT;
    default:
        break;
    }
    const char c = line[0];
    if (len == 1u) {
        switch (c) {
        case 'O':
            if (st->open || !st->may_open) {
                return answer(FW_SLCAN_L_REFUSED, ERR, reply, reply_len);
            }
            st->open = true;
            return answer(FW_SLCAN_L_REPLY, OK, reply, reply_len);
        case 'C':
            st->open = false;
            return answer(FW_SLCAN_L_REPLY, OK, reply, reply_len);
        case 'V': return answer(FW_SLCAN_L_REPLY, "V0101\r", reply, reply_len);
        case 'N': return answer(FW_SLCAN_L_REPLY, "NA386\r", reply, reply_len);
        case 'F': return answer(FW_SLCAN_L_REPLY, "F00\r", reply, reply_len);
        case 'L': return answer(FW_SLCAN_L_REFUSED, ERR, reply, reply_len); /* listen only: a node transmits */
        default: break;
        }
    }
    if (len == 2u && c == 'S' && line[1] >= '0' && line[1] <= '9') {
        if (st->open || line[1] == '9') {
            return answer(FW_SLCAN_L_REFUSED, ERR, reply, reply_len);
        }
        st->bitrate = (uint8_t)(line[1] - '0');
        return answer(FW_SLCAN_L_REPLY, OK, reply, reply_len);
    }
    if (len == 2u && c == 'Z' && (line[1] == '0' || line[1] == '1')) {
        return line[1] == '0' ? answer(FW_SLCAN_L_REPLY, OK, reply, reply_len)
                              : answer(FW_SLCAN_L_REFUSED, ERR, reply, reply_len);
    }
    /* Lawicel and common extensions this adapter does not offer: bit timing
     * registers, acceptance filters, CAN FD data rate, auto-start, ... */
    if (c == 's' || c == 'M' || c == 'm' || c == 'W' || c == 'Y' || c == 'Q' || c == 'X' ||
        c == 'U' || c == 'P' || c == 'A') {
        return answer(FW_SLCAN_L_REFUSED, ERR, reply, reply_len);
    }
    return answer(FW_SLCAN_L_BAD, ERR, reply, reply_len);
}

static char hex_char(uint32_t v)
{
    return "0123456789ABCDEF"[v & 0xFu];
}

size_t fw_slcan_encode(const fw_can_frame_t *frame, char out[FW_SLCAN_ENCODE_MAX])
{
    const bool extended = (frame->flags & FW_CAN_FLAG_EXTENDED) != 0u;
    const bool remote = (frame->flags & FW_CAN_FLAG_REMOTE) != 0u;
    if ((frame->flags & ~(FW_CAN_FLAG_EXTENDED | FW_CAN_FLAG_REMOTE)) != 0u || frame->len > 8u ||
        frame->id > (extended ? 0x1FFFFFFFu : 0x7FFu)) {
        return 0;
    }
    size_t n = 0;
    out[n++] = remote ? (extended ? 'R' : 'r') : (extended ? 'T' : 't');
    for (int shift = extended ? 28 : 8; shift >= 0; shift -= 4) {
        out[n++] = hex_char(frame->id >> shift);
    }
    out[n++] = (char)('0' + frame->len);
    if (!remote) {
        for (uint8_t k = 0; k < frame->len; k++) {
            out[n++] = hex_char((uint32_t)frame->data[k] >> 4);
            out[n++] = hex_char(frame->data[k]);
        }
    }
    out[n++] = CR;
    return n;
}
