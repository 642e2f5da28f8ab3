/*
 * fw/params.h: the parameters a host may tune while the firmware runs
 * (PARAM_SET / PARAM_GET), as one table of rows visited by get and set.
 *
 * Each row (src/params.c) names one parameter once: its wire id (PS_PARAM),
 * name, whether it exists per joint, unit, range, and where its value lives
 * in fw_ctrl_params_t. Get, set, the range check, the boot configuration's
 * check (fw/ctrl_cfg.h), armfw's --help and the host's check (ctypes:
 * fw_param_info) are all driven by that one table, so a limit has one home.
 *
 * Values are what PS_VALUE carries: unsigned Q16 in the row's unit (a flag
 * is 0 or 1.0 = 65536; a whole number of Hz is Hz << 16).
 *
 * Pure functions of their arguments: no statics (const tables only), no
 * allocation; not thread-safe on one fw_ctrl_params_t.
 */
#ifndef FW_PARAMS_H
#define FW_PARAMS_H

#include <stdbool.h>
#include <stdint.h>

#include "fw/ff.h"
#include "fw/grav.h"
#include "fw/pid.h"

/* Tunable parameters (PS_PARAM / PG_PARAM); the numbers go on the wire. */
typedef enum {
    FW_PARAM_P = 0, FW_PARAM_I = 1, FW_PARAM_D = 2, FW_PARAM_I_CLAMP = 3,
    FW_PARAM_EFFORT_LIMIT = 4, FW_PARAM_D_FILTER_HZ = 5, FW_PARAM_D_ON_MEASUREMENT = 6,
    FW_PARAM_GRAVITY_COMP = 7, FW_PARAM_PAYLOAD_KG = 8, FW_PARAM_MAX_SPEED = 9,
    FW_PARAM_FEEDFORWARD = 10,
    FW_PARAM_COUNT = 11
} fw_param_t;

/* PARAM_ACK results (PA_RESULT); the numbers go on the wire.
 * 4 was WRONG_STATE and is retired, never to be reused: no parameter is
 * refused by state. Every one may change in any state because a change is
 * bumpless and takes effect between two control steps (fw/pid.h); a state
 * rule would only force a host to disable the arm, losing its hold on the
 * load, to retune it. */
typedef enum {
    FW_PARAM_OK = 0, FW_PARAM_OUT_OF_RANGE = 1, FW_PARAM_UNKNOWN = 2,
    FW_PARAM_BAD_JOINT = 3
} fw_param_result_t;

/* The largest gain (p, i, d) a host may set: N*m/rad, N*m/(rad*s), N*m*s/rad. */
#define FW_GAIN_MAX_Q16 ((int32_t)30000 << 16)
/* The largest torque the wire can carry (TQ_TAU*: 16 bit x 0.1 N*m, whole
 * N*m below 3276.7): the ceiling of every effort limit. */
#define FW_EFFORT_MAX_NM 3276

/* The tunables in force. A copy lives in fw_ctrl_cfg_t (the values at boot)
 * and one in fw_ctrl_t (what runs); only fw_param_set changes the latter. */
typedef struct {
    fw_pid_cfg_t  pid[3];           /* d_alpha_q16 is derived from d_filter_hz */
    uint32_t      d_filter_hz[3];   /* 0: no filter */
    fw_grav_cfg_t grav;             /* m_ee_kg_q16 is the PAYLOAD_KG parameter */
    bool          grav_comp;
    int32_t       max_speed_rad_s_q16;
    fw_ff_cfg_t   ff;               /* link inertias of the feed-forward (fw/ff.h) */
    bool          feedforward;      /* velocity and acceleration feed-forward of moves */
} fw_ctrl_params_t;

/* Limits that depend on the configuration or on another parameter. */
#define FW_PARAM_F_FLAG        0x01u /* 0 or 1.0 only */
#define FW_PARAM_F_WHOLE       0x02u /* a whole number (no fraction bits) */
#define FW_PARAM_F_MAX_EFFORT  0x04u /* <= the joint's EFFORT_LIMIT in force */
#define FW_PARAM_F_MAX_CEILING 0x08u /* <= the joint's effort_max (fw_ctrl_cfg_t) */
#define FW_PARAM_F_MAX_NYQUIST 0x10u /* <= rate_hz / 2 */
#define FW_PARAM_F_MIN_I_CLAMP 0x20u /* >= the joint's I_CLAMP in force: a change of one
                                        never moves the other (lower I_CLAMP first) */

/* One row of the table, as fw_param_info() reports it. */
typedef struct {
    const char *name;       /* lower case, as the DBC value table (PS_PARAM) */
    const char *unit;       /* SI unit of the value ("" for a flag) */
    bool        per_joint;  /* joint 0..2 selects the copy; else the joint is ignored */
    uint32_t    min_q16;    /* static range, inclusive; FW_PARAM_F_MAX_* may */
    uint32_t    max_q16;    /* lower the maximum further */
    uint8_t     flags;      /* FW_PARAM_F_* */
} fw_param_info_t;

struct fw_ctrl_cfg;  /* fw/ctrl_cfg.h */

/* The row of parameter `id`: true and *info filled, or false for an id
 * beyond the table (FW_PARAM_COUNT). */
bool fw_param_info(unsigned id, fw_param_info_t *info);

/* Would `value_q16` be accepted for parameter `param` of `joint` under this
 * configuration and these parameters? FW_PARAM_OK, or why not (UNKNOWN,
 * BAD_JOINT for a per-joint parameter and joint > 2, OUT_OF_RANGE). */
fw_param_result_t fw_param_check(const struct fw_ctrl_cfg *cfg, const fw_ctrl_params_t *p,
                                 uint8_t joint, uint8_t param, uint32_t value_q16);

/* Checks, then stores: on FW_PARAM_OK the value is in force in *p, and what
 * follows from it too (d_alpha_q16 for D_FILTER_HZ). Otherwise *p is
 * unchanged. No parameter moves another: I_CLAMP <= EFFORT_LIMIT is kept by
 * refusing a value that would break it (FW_PARAM_F_MAX_EFFORT,
 * FW_PARAM_F_MIN_I_CLAMP). This is what PARAM_SET does, and what armfw does
 * with its boot options. */
fw_param_result_t fw_param_set(const struct fw_ctrl_cfg *cfg, fw_ctrl_params_t *p,
                               uint8_t joint, uint8_t param, uint32_t value_q16);

/* The value in force (Q16 as on the wire): FW_PARAM_OK, UNKNOWN or
 * BAD_JOINT (*value_q16 untouched then). */
fw_param_result_t fw_param_get(const fw_ctrl_params_t *p, uint8_t joint, uint8_t param,
                               uint32_t *value_q16);

/* Stores without any check (the boot defaults, fw_ctrl_cfg_default(), which
 * fw_ctrl_cfg_check() then checks like any configuration); a value beyond
 * the field's type saturates. UNKNOWN / BAD_JOINT as fw_param_get. */
fw_param_result_t fw_param_put(fw_ctrl_params_t *p, uint8_t joint, uint8_t param,
                               uint32_t value_q16);

#endif /* FW_PARAMS_H */
