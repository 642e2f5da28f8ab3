/* bootrec.c: the boot configuration as exact-integer records (bootrec.h). */
#include "bootrec.h"

#include <string.h>

/* Record `index` as (is_param, id, element). */
typedef struct {
    bool     param;
    unsigned id;
    unsigned elem;
} slot_t;

static unsigned elems_of_field(unsigned id)
{
    fw_cfg_field_info_t fi;
    return fw_cfg_field_info(id, &fi) ? fi.count : 0u;
}

static unsigned elems_of_param(unsigned id)
{
    fw_param_info_t pi;
    return fw_param_info(id, &pi) ? (pi.per_joint ? 3u : 1u) : 0u;
}

static bool slot_of(unsigned index, slot_t *s)
{
    for (unsigned id = 0; id < FW_CFG_F_COUNT; id++) {
        const unsigned n = elems_of_field(id);
        if (index < n) {
            *s = (slot_t){false, id, index};
            return true;
        }
        index -= n;
    }
    for (unsigned id = 0; id < FW_PARAM_COUNT; id++) {
        const unsigned n = elems_of_param(id);
        if (index < n) {
            *s = (slot_t){true, id, index};
            return true;
        }
        index -= n;
    }
    return false;
}

unsigned fw_bootrec_count(void)
{
    unsigned n = 0;
    for (unsigned id = 0; id < FW_CFG_F_COUNT; id++) {
        n += elems_of_field(id);
    }
    for (unsigned id = 0; id < FW_PARAM_COUNT; id++) {
        n += elems_of_param(id);
    }
    return n;
}

/* ---- numbers ------------------------------------------------------------- */

size_t fw_bootrec_format_i64(int64_t v, char *out)
{
    char tmp[20];
    size_t n = 0, k = 0;
    /* magnitude as uint64: INT64_MIN included */
    uint64_t m = v < 0 ? (uint64_t)0 - (uint64_t)v : (uint64_t)v;
    do {
        tmp[k++] = (char)('0' + (int)(m % 10u));
        m /= 10u;
    } while (m != 0u);
    if (v < 0) {
        out[n++] = '-';
    }
    while (k > 0u) {
        out[n++] = tmp[--k];
    }
    out[n] = '\0';
    return n;
}

/* A decimal int64 ([-]digits, no leading '+', at most 19 digits) filling
 * s[0..n) exactly. */
static bool parse_i64(const char *s, size_t n, int64_t *v)
{
    size_t k = 0;
    const bool neg = n > 0u && s[0] == '-';
    k += neg ? 1u : 0u;
    if (k == n || n - k > 19u) {
        return false;
    }
    uint64_t m = 0;
    for (; k < n; k++) {
        if (s[k] < '0' || s[k] > '9') {
            return false;
        }
        m = m * 10u + (uint64_t)(s[k] - '0');   /* 19 digits fit in uint64 */
    }
    if (m > (uint64_t)INT64_MAX + (neg ? 1u : 0u)) {
        return false;
    }
    *v = neg ? (int64_t)((uint64_t)0 - m) : (int64_t)m;
    return true;
}

/* ---- taking records ------------------------------------------------------ */

void fw_bootrec_begin(fw_bootrec_t *b)
{
    memset(b, 0, sizeof *b);
    fw_ctrl_cfg_default(&b->cfg);
}

/* Splits "K NAME N V" into its four words (single spaces). */
typedef struct {
    const char *w[4];
    size_t n[4];
} words_t;

static bool split4(const char *line, size_t len, words_t *ws)
{
    size_t at = 0;
    for (unsigned k = 0; k < 4u; k++) {
        const size_t start = at;
        while (at < len && line[at] != ' ') {
            at++;
        }
        if (at == start || (k < 3u && at == len) || (k == 3u && at != len)) {
            return false;
        }
        ws->w[k] = line + start;
        ws->n[k] = at - start;
        at++;   /* the space */
    }
    return true;
}

static unsigned param_find(const char *name)
{
    unsigned id = 0;
    fw_param_info_t pi;
    while (id < FW_PARAM_COUNT && (!fw_param_info(id, &pi) || strcmp(pi.name, name) != 0)) {
        id++;
    }
    return id;
}

static bool defer(fw_bootrec_t *b, uint8_t param, uint8_t joint, uint32_t value_q16)
{
    if (b->deferred >= FW_BOOTREC_RETRY_MAX) {
        return false;
    }
    b->retry[b->deferred].param = param;
    b->retry[b->deferred].joint = joint;
    b->retry[b->deferred].value_q16 = value_q16;
    b->deferred++;
    return true;
}

static fw_bootrec_result_t take(fw_bootrec_t *b, const char *line, size_t len)
{
    words_t ws;
    char name[32];
    int64_t index, value;
    if (!split4(line, len, &ws) || ws.n[0] != 1u || ws.n[1] >= sizeof name ||
        !parse_i64(ws.w[2], ws.n[2], &index) || !parse_i64(ws.w[3], ws.n[3], &value)) {
        return FW_BOOTREC_SYNTAX;
    }
    memcpy(name, ws.w[1], ws.n[1]);
    name[ws.n[1]] = '\0';
    if (ws.w[0][0] == 'F') {
        const unsigned id = fw_cfg_field_find(name);
        if (id >= FW_CFG_F_COUNT) {
            return FW_BOOTREC_UNKNOWN;
        }
        if (index < 0 || index >= (int64_t)elems_of_field(id)) {
            return FW_BOOTREC_BAD_INDEX;
        }
        return fw_cfg_field_set(&b->cfg, id, (unsigned)index, value) ? FW_BOOTREC_OK
                                                                     : FW_BOOTREC_OUT_OF_RANGE;
    }
    if (ws.w[0][0] != 'P') {
        return FW_BOOTREC_SYNTAX;
    }
    const unsigned id = param_find(name);
    if (id >= FW_PARAM_COUNT) {
        return FW_BOOTREC_UNKNOWN;
    }
    if (index < 0 || index >= (int64_t)elems_of_param(id)) {
        return FW_BOOTREC_BAD_INDEX;
    }
    if (value < 0 || value > (int64_t)UINT32_MAX) {
        return FW_BOOTREC_OUT_OF_RANGE;
    }
    const fw_param_result_t r = fw_param_set(&b->cfg, &b->cfg.params, (uint8_t)index, (uint8_t)id,
                                             (uint32_t)value);
    if (r == FW_PARAM_OK) {
        return FW_BOOTREC_OK;
    }
    if (r == FW_PARAM_OUT_OF_RANGE && defer(b, (uint8_t)id, (uint8_t)index, (uint32_t)value)) {
        return FW_BOOTREC_DEFERRED;
    }
    return FW_BOOTREC_OUT_OF_RANGE;
}

fw_bootrec_result_t fw_bootrec_take(fw_bootrec_t *b, const char *line, size_t len)
{
    const fw_bootrec_result_t r = take(b, line, len);
    if (r == FW_BOOTREC_OK) {
        b->taken++;
    } else if (r != FW_BOOTREC_DEFERRED) {
        b->refused++;
    }
    return r;
}

unsigned fw_bootrec_finish(fw_bootrec_t *b, fw_cfg_problem_t *out, unsigned max)
{
    /* pass after pass, while any deferred parameter is taken */
    bool progress = true;
    while (progress && b->deferred > 0u) {
        progress = false;
        uint8_t kept = 0;
        for (uint8_t k = 0; k < b->deferred; k++) {
            if (fw_param_set(&b->cfg, &b->cfg.params, b->retry[k].joint, b->retry[k].param,
                             b->retry[k].value_q16) == FW_PARAM_OK) {
                b->taken++;
                progress = true;
            } else {
                b->retry[kept++] = b->retry[k];
            }
        }
        b->deferred = kept;
    }
    unsigned n = 0;
    for (uint8_t k = 0; k < b->deferred; k++, n++) {
        if (n < max) {
            fw_param_info_t pi;
            (void)fw_param_info(b->retry[k].param, &pi);
            out[n] = (fw_cfg_problem_t){pi.name, pi.per_joint ? (int8_t)b->retry[k].joint : (int8_t)-1,
                                        "refused by its row"};
        }
    }
    const unsigned room = n < max ? max - n : 0u;
    return n + fw_ctrl_cfg_check(&b->cfg, room > 0u ? out + n : NULL, room);
}

/* ---- writing records ----------------------------------------------------- */

static size_t put(char *out, size_t at, const char *s)
{
    const size_t n = strlen(s);
    memcpy(out + at, s, n);
    return at + n;
}

size_t fw_bootrec_render(const fw_ctrl_cfg_t *cfg, unsigned index, char out[FW_BOOTREC_LINE_MAX])
{
    slot_t s;
    if (!slot_of(index, &s)) {
        out[0] = '\0';
        return 0;
    }
    const char *name;
    int64_t value;
    if (!s.param) {
        fw_cfg_field_info_t fi;
        (void)fw_cfg_field_info(s.id, &fi);
        name = fi.name;
        value = fw_cfg_field_get(cfg, s.id, s.elem);
        if (!fi.is_flag) {
            value = value < fi.min_nano ? fi.min_nano : (value > fi.max_nano ? fi.max_nano : value);
        }
    } else {
        fw_param_info_t pi;
        (void)fw_param_info(s.id, &pi);
        name = pi.name;
        uint32_t v = 0;
        (void)fw_param_get(&cfg->params, (uint8_t)s.elem, (uint8_t)s.id, &v);
        value = v;
    }
    char num[24];
    size_t n = 0;
    n = put(out, n, s.param ? "P " : "F ");
    n = put(out, n, name);
    out[n++] = ' ';
    (void)fw_bootrec_format_i64((int64_t)s.elem, num);
    n = put(out, n, num);
    out[n++] = ' ';
    (void)fw_bootrec_format_i64(value, num);
    n = put(out, n, num);
    out[n] = '\0';
    return n;
}

uint32_t fw_crc32_update(uint32_t crc, const void *data, size_t n)
{
    const uint8_t *p = data;
    crc = ~crc;
    for (size_t k = 0; k < n; k++) {
        crc ^= p[k];
        for (int bit = 0; bit < 8; bit++) {
            crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
        }
    }
    return ~crc;
}

uint32_t fw_bootrec_crc32(const fw_ctrl_cfg_t *cfg)
{
    uint32_t crc = 0;
    char line[FW_BOOTREC_LINE_MAX];
    const unsigned count = fw_bootrec_count();
    for (unsigned k = 0; k < count; k++) {
        const size_t n = fw_bootrec_render(cfg, k, line);
        crc = fw_crc32_update(crc, line, n);
        crc = fw_crc32_update(crc, "\n", 1u);
    }
    return crc;
}
