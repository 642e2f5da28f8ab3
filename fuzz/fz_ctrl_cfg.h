/*
 * fuzz/fz_ctrl_cfg.h: the firmware's boot configuration for tests and
 * harnesses (test-only; never linked into armfw).
 *
 * fz_cfg_default() is armfw's default command line (firmware/port/linux/main.c:
 * links 1,1,1 m, limits +-3.1415 rad, effort 3000 N*m, the default gain
 * table, 1 kHz, trace every 2 steps, status at 10 Hz, encoder timeout 20 ms),
 * so what the fuzzer and the sanitised tests exercise is what the stack runs.
 * Q values are rounded to nearest as main.c's to_q() does.
 *
 * Header-only (static inline): each test binary gets its own copy, and the
 * header needs nothing but the core's public headers.
 */
#ifndef FZ_CTRL_CFG_H
#define FZ_CTRL_CFG_H

#include <stdbool.h>
#include <stdint.h>
#include <string.h>

#include "fw/ctrl.h"

/* v (a compile-time double) in Q(bits), rounded to nearest. */
#define FZ_Q(v, bits) ((int32_t)((v) * (double)(1LL << (bits)) + ((v) >= 0 ? 0.5 : -0.5)))

static inline void fz_cfg_default(fw_ctrl_cfg_t *cfg, bool lockstep, uint8_t node_id)
{
    static const int32_t gains_q16[3][4] = {
        /* p, i, d, i_clamp (configs/gains/default.toml) */
        {FZ_Q(2500.0, 16), FZ_Q(500.0, 16), FZ_Q(800.0, 16), FZ_Q(200.0, 16)},
        {FZ_Q(6000.0, 16), FZ_Q(2000.0, 16), FZ_Q(1000.0, 16), FZ_Q(200.0, 16)},
        {FZ_Q(3000.0, 16), FZ_Q(1000.0, 16), FZ_Q(800.0, 16), FZ_Q(200.0, 16)},
    };
    memset(cfg, 0, sizeof *cfg);
    for (int j = 0; j < 3; j++) {
        cfg->kin.l_m_q24[j] = FZ_Q(1.0, 24);
        cfg->kin.q_min_rad_q28[j] = FZ_Q(-3.1415, 28);
        cfg->kin.q_max_rad_q28[j] = FZ_Q(3.1415, 28);
        fw_pid_cfg_t *pid = &cfg->params.pid[j];
        pid->p_q16 = gains_q16[j][0];
        pid->i_q16 = gains_q16[j][1];
        pid->d_q16 = gains_q16[j][2];
        pid->i_clamp_nm_q16 = gains_q16[j][3];
        pid->effort_nm_q16 = FZ_Q(3000.0, 16);
        pid->d_alpha_q16 = 65536;             /* fw_pid_alpha_q16(0, rate) */
        pid->d_on_measurement = false;
        cfg->effort_max_nm_q16[j] = pid->effort_nm_q16;
        cfg->params.d_filter_hz[j] = 0;
        cfg->params.grav.m_link_kg_q16[j] = FZ_Q(0.5, 16);
    }
    cfg->params.grav.g_m_s2_q16 = FZ_Q(9.81, 16);
    cfg->params.grav.m_casing_kg_q16 = FZ_Q(0.001, 16);
    cfg->params.grav.m_ee_kg_q16 = FZ_Q(0.01, 16);
    cfg->params.grav_comp = false;
    cfg->params.max_speed_rad_s_q16 = FZ_Q(1.5, 16);
    cfg->kin.z_min_m_q24 = FZ_Q(-10.0, 24);
    cfg->rate_hz = 1000;
    cfg->node_id = node_id;
    cfg->lockstep = lockstep;
    cfg->min_move_ticks = 500;
    cfg->reach_tol_m_q24 = FZ_Q(0.002, 24);
    cfg->settle_ticks = 50;
    cfg->goal_timeout_ticks = 10000;
    cfg->trace_divider = 2;
    cfg->status_divider = 100;
    cfg->encoder_timeout_ticks = 20;
}

#endif /* FZ_CTRL_CFG_H */
