/* params.c: the tunable parameters as one table (fw/params.h): a row per
 * parameter with its name, unit, range and where its value lives in
 * fw_ctrl_params_t; get, set and the checks visit the rows instead of
 * naming each parameter again. */
#include "fw/params.h"

#include <stddef.h>

#include "fw/assert.h"
#include "fw/ctrl_cfg.h"
#include "fw/pid.h"

#define ONE_Q16 65536u
#define Q16(x) ((uint32_t)(x) << 16)

/* How a row's value is stored. */
typedef enum {
    STORE_Q16,  /* int32 Q16 in the unit */
    STORE_HZ,   /* uint32 whole Hz (Q16 on the wire) */
    STORE_FLAG  /* bool */
} store_t;

typedef struct {
    fw_param_info_t info;
    uint16_t offset;   /* of joint 0's value in fw_ctrl_params_t */
    uint16_t stride;   /* bytes from one joint's value to the next (per joint) */
    uint8_t  store;    /* store_t */
} row_t;

#define PID(field) (uint16_t)offsetof(fw_ctrl_params_t, pid[0].field), \
                   (uint16_t)sizeof(fw_pid_cfg_t)
#define ONE(field) (uint16_t)offsetof(fw_ctrl_params_t, field), 0u

static const row_t ROWS[FW_PARAM_COUNT] = {
    [FW_PARAM_P] = {{"p", "N*m/rad", true, 0, (uint32_t)FW_GAIN_MAX_Q16, 0}, PID(p_q16), STORE_Q16},
    [FW_PARAM_I] = {{"i", "N*m/(rad*s)", true, 0, (uint32_t)FW_GAIN_MAX_Q16, 0}, PID(i_q16),
                    STORE_Q16},
    [FW_PARAM_D] = {{"d", "N*m*s/rad", true, 0, (uint32_t)FW_GAIN_MAX_Q16, 0}, PID(d_q16),
                    STORE_Q16},
    [FW_PARAM_I_CLAMP] = {{"i_clamp", "N*m", true, 0, Q16(FW_EFFORT_MAX_NM),
                           FW_PARAM_F_MAX_EFFORT}, PID(i_clamp_nm_q16), STORE_Q16},
    [FW_PARAM_EFFORT_LIMIT] = {{"effort_limit", "N*m", true, 1, Q16(FW_EFFORT_MAX_NM),
                                FW_PARAM_F_MAX_CEILING | FW_PARAM_F_MIN_I_CLAMP},
                               PID(effort_nm_q16), STORE_Q16},
    [FW_PARAM_D_FILTER_HZ] = {{"d_filter_hz", "Hz", true, 0, Q16(10000),
                               FW_PARAM_F_WHOLE | FW_PARAM_F_MAX_NYQUIST},
                              (uint16_t)offsetof(fw_ctrl_params_t, d_filter_hz[0]),
                              (uint16_t)sizeof(uint32_t), STORE_HZ},
    [FW_PARAM_D_ON_MEASUREMENT] = {{"d_on_measurement", "", true, 0, ONE_Q16, FW_PARAM_F_FLAG},
                                   PID(d_on_measurement), STORE_FLAG},
    [FW_PARAM_GRAVITY_COMP] = {{"gravity_comp", "", false, 0, ONE_Q16, FW_PARAM_F_FLAG},
                               ONE(grav_comp), STORE_FLAG},
    [FW_PARAM_PAYLOAD_KG] = {{"payload_kg", "kg", false, 0, Q16(200), 0}, ONE(grav.m_ee_kg_q16),
                             STORE_Q16},
    /* 0.01 .. 20 rad/s */
    [FW_PARAM_MAX_SPEED] = {{"max_speed", "rad/s", false, 655, Q16(20), 0},
                            ONE(max_speed_rad_s_q16), STORE_Q16},
    [FW_PARAM_FEEDFORWARD] = {{"feedforward", "", false, 0, ONE_Q16, FW_PARAM_F_FLAG},
                              ONE(feedforward), STORE_FLAG},
};

bool fw_param_info(unsigned id, fw_param_info_t *info)
{
    FW_ASSERT(info != NULL);
    if (id >= FW_PARAM_COUNT) {
        return false;
    }
    *info = ROWS[id].info;
    return true;
}

/* The row of (param, joint), or NULL with *r set to why not. */
static const row_t *row_of(uint8_t param, uint8_t joint, fw_param_result_t *r)
{
    if (param >= FW_PARAM_COUNT) {
        *r = FW_PARAM_UNKNOWN;
        return NULL;
    }
    const row_t *row = &ROWS[param];
    if (row->info.per_joint && joint > 2u) {
        *r = FW_PARAM_BAD_JOINT;
        return NULL;
    }
    *r = FW_PARAM_OK;
    return row;
}

static void *slot(const row_t *row, const fw_ctrl_params_t *p, uint8_t joint)
{
    const size_t at = row->offset + (row->info.per_joint ? (size_t)joint * row->stride : 0u);
    return (char *)(uintptr_t)p + at;
}

fw_param_result_t fw_param_check(const fw_ctrl_cfg_t *cfg, const fw_ctrl_params_t *p,
                                 uint8_t joint, uint8_t param, uint32_t v)
{
    FW_ASSERT(cfg != NULL && p != NULL);
    fw_param_result_t r;
    const row_t *row = row_of(param, joint, &r);
    if (row == NULL) {
        return r;
    }
    const uint8_t f = row->info.flags;
    const unsigned j = row->info.per_joint ? joint : 0u;
    bool ok = v >= row->info.min_q16 && v <= row->info.max_q16;
    ok = ok && (!(f & FW_PARAM_F_FLAG) || v == 0u || v == ONE_Q16);
    ok = ok && (!(f & FW_PARAM_F_WHOLE) || (v & 0xFFFFu) == 0u);
    ok = ok && (!(f & FW_PARAM_F_MAX_EFFORT) || v <= (uint32_t)p->pid[j].effort_nm_q16);
    ok = ok && (!(f & FW_PARAM_F_MAX_CEILING) || v <= (uint32_t)cfg->effort_max_nm_q16[j]);
    ok = ok && (!(f & FW_PARAM_F_MIN_I_CLAMP) || v >= (uint32_t)p->pid[j].i_clamp_nm_q16);
    ok = ok && (!(f & FW_PARAM_F_MAX_NYQUIST) || (v >> 16) <= cfg->rate_hz / 2u);
    return ok ? FW_PARAM_OK : FW_PARAM_OUT_OF_RANGE;
}

fw_param_result_t fw_param_put(fw_ctrl_params_t *p, uint8_t joint, uint8_t param, uint32_t v)
{
    FW_ASSERT(p != NULL);
    fw_param_result_t r;
    const row_t *row = row_of(param, joint, &r);
    if (row == NULL) {
        return r;
    }
    void *at = slot(row, p, joint);
    switch ((store_t)row->store) {
    case STORE_Q16: *(int32_t *)at = v > (uint32_t)INT32_MAX ? INT32_MAX : (int32_t)v; break;
    case STORE_HZ: *(uint32_t *)at = v >> 16; break;
    case STORE_FLAG: *(bool *)at = v != 0u; break;
    }
    return FW_PARAM_OK;
}

fw_param_result_t fw_param_set(const fw_ctrl_cfg_t *cfg, fw_ctrl_params_t *p, uint8_t joint,
                               uint8_t param, uint32_t v)
{
    const fw_param_result_t r = fw_param_check(cfg, p, joint, param, v);
    if (r != FW_PARAM_OK) {
        return r;
    }
    (void)fw_param_put(p, joint, param, v);
    /* what follows from the new value */
    if (param == FW_PARAM_D_FILTER_HZ) {
        p->pid[joint].d_alpha_q16 = fw_pid_alpha_q16(p->d_filter_hz[joint], cfg->rate_hz);
    }
    return FW_PARAM_OK;
}

fw_param_result_t fw_param_get(const fw_ctrl_params_t *p, uint8_t joint, uint8_t param,
                               uint32_t *value_q16)
{
    FW_ASSERT(p != NULL && value_q16 != NULL);
    fw_param_result_t r;
    const row_t *row = row_of(param, joint, &r);
    if (row == NULL) {
        return r;
    }
    const void *at = slot(row, p, joint);
    switch ((store_t)row->store) {
    case STORE_Q16: *value_q16 = (uint32_t)*(const int32_t *)at; break;
    case STORE_HZ: *value_q16 = *(const uint32_t *)at << 16; break;
    case STORE_FLAG: *value_q16 = *(const bool *)at ? ONE_Q16 : 0u; break;
    }
    return FW_PARAM_OK;
}
