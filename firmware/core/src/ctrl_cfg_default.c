/* ctrl_cfg_default.c: fw_ctrl_cfg_default(), the configuration of
 * the TOML files in configs/. The values are generated at build time into
 * build/gen/fw_cfg_default.h by scripts/gen_fw_config.py (from configs/ and
 * the option table firmware/options.toml), in nano-SI, one row per field
 * and per parameter; this file only stores them (fw/ctrl_cfg.h). */
#include <stdint.h>
#include <string.h>

#include "ctrl_internal.h"
#include "fw/assert.h"
#include "fw/ctrl_cfg.h"
#include "fw/params.h"

typedef struct {
    unsigned id;          /* fw_cfg_field_t or fw_param_t */
    unsigned count;       /* 1 (the same for every joint) or 3 */
    int64_t  nano[3];
} default_row_t;

#include "fw_cfg_default.h" /* generated: FW_CFG_DEFAULT_FIELD_ROWS, _PARAM_ROWS */

static const default_row_t FIELD_ROWS[] = {FW_CFG_DEFAULT_FIELD_ROWS};
static const default_row_t PARAM_ROWS[] = {FW_CFG_DEFAULT_PARAM_ROWS};

/* every field and every parameter has its default (the generator writes
 * each once) */
_Static_assert(sizeof FIELD_ROWS / sizeof FIELD_ROWS[0] == FW_CFG_F_COUNT,
               "a field of fw_ctrl_cfg_t has no default row");
_Static_assert(sizeof PARAM_ROWS / sizeof PARAM_ROWS[0] == FW_PARAM_COUNT,
               "a parameter has no default row");

void fw_ctrl_cfg_default(fw_ctrl_cfg_t *cfg)
{
    FW_ASSERT(cfg != NULL);
    memset(cfg, 0, sizeof *cfg);
    for (unsigned k = 0; k < sizeof FIELD_ROWS / sizeof FIELD_ROWS[0]; k++) {
        const default_row_t *r = &FIELD_ROWS[k];
        fw_cfg_field_info_t info;
        FW_ASSERT(fw_cfg_field_info(r->id, &info));
        for (unsigned e = 0; e < info.count; e++) {
            fw_cfg_field_put(cfg, r->id, e, r->nano[r->count == 1u ? 0u : e]);
        }
    }
    for (unsigned k = 0; k < sizeof PARAM_ROWS / sizeof PARAM_ROWS[0]; k++) {
        const default_row_t *r = &PARAM_ROWS[k];
        fw_param_info_t info;
        FW_ASSERT(fw_param_info(r->id, &info));
        for (unsigned j = 0; j < (info.per_joint ? 3u : 1u); j++) {
            const int64_t q16 = fw_nano_to_q(r->nano[r->count == 1u ? 0u : j], 16, 0);
            (void)fw_param_put(&cfg->params, (uint8_t)j, (uint8_t)r->id,
                               q16 < 0 ? 0u : (q16 > (int64_t)UINT32_MAX ? UINT32_MAX : (uint32_t)q16));
        }
    }
}
