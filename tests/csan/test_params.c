/*
 * tests/csan/test_params.c: the tunable parameters (fw/params.h) through
 * PARAM_SET and PARAM_GET frames: every parameter of every joint (and
 * beyond) with values around each limit, the loop run on whatever gains are
 * then in force; and fw_ctrl_set_param / fw_ctrl_get_param at the extremes.
 */
#include <stdint.h>

#include "fw/params.h"
#include "suite.h"

void test_ctrl_params(void)
{
    static const uint32_t values[] = {
        0u, 1u, 654u, 655u, 65535u, 65536u, 65537u, (uint32_t)200 << 16, ((uint32_t)200 << 16) + 1u,
        (uint32_t)20 << 16, ((uint32_t)20 << 16) + 1u, (uint32_t)500 << 16, (uint32_t)501 << 16,
        (uint32_t)FW_GAIN_MAX_Q16, (uint32_t)FW_GAIN_MAX_Q16 + 1u, 0x7FFFFFFFu, 0x80000000u,
        0xFFFFFFFFu,
    };
    th_t r;
    th_up(&r, false);
    for (unsigned joint = 0; joint < 256u; joint += (joint < 4u ? 1u : 63u)) {
        for (unsigned param = 0; param < 256u; param += (param < 11u ? 1u : 61u)) {
            for (unsigned k = 0; k < sizeof values / sizeof values[0]; k++) {
                const fw_can_frame_t set = th_param_set_frame(&r, (uint8_t)k, (uint8_t)joint,
                                                               (uint8_t)param, values[k]);
                th_feed(&r, &set);
                TH_CHECK(th_sent(&r, ARM_PARAM_ACK_FRAME_ID) != NULL);
                const fw_can_frame_t get = th_param_get_frame(&r, 1, (uint8_t)joint,
                                                               (uint8_t)param);
                th_feed(&r, &get);
                TH_CHECK(th_sent(&r, ARM_PARAM_ACK_FRAME_ID) != NULL);
                for (int j = 0; j < 3; j++) {
                    const fw_pid_cfg_t *p = &r.c.prm.pid[j];
                    TH_CHECK(p->effort_nm_q16 > 0 &&
                              p->effort_nm_q16 <= r.cfg.effort_max_nm_q16[j],
                              "joint %d effort %d, ceiling %d", j, p->effort_nm_q16,
                              r.cfg.effort_max_nm_q16[j]);
                    TH_CHECK(p->i_clamp_nm_q16 >= 0 && p->i_clamp_nm_q16 <= p->effort_nm_q16,
                              "joint %d i_clamp %d effort %d", j, p->i_clamp_nm_q16,
                              p->effort_nm_q16);
                    TH_CHECK(p->p_q16 <= FW_GAIN_MAX_Q16 && p->i_q16 <= FW_GAIN_MAX_Q16 &&
                              p->d_q16 <= FW_GAIN_MAX_Q16,
                              "joint %d gains %d %d %d", j, p->p_q16, p->i_q16, p->d_q16);
                }
            }
        }
        /* run the loop with whatever gains are now in force */
        TH_CHECK(th_command(&r, FW_CMD_ENABLE) == 0);
        for (int k = 0; k < 50; k++) {
            th_encoder(&r, th_enc_tick(r.c.enc_tick + 1u),
                        (k & 1) ? TH_ENC_MAX_RAD_Q16 : TH_ENC_MIN_RAD_Q16, 0, k * 5000);
            th_tick(&r, 1);
            th_check_torque_frames(&r);
        }
        /* full-scale jumps between ticks trip ENCODER_JUMP: clear or disable */
        TH_CHECK(th_command(&r, r.c.state == FW_STATE_FAULT ? FW_CMD_CLEAR_FAULT
                                                              : FW_CMD_DISABLE) == 0);
    }
    /* the direct API with the extremes */
    uint32_t active = 0;
    TH_CHECK(fw_ctrl_set_param(&r.cfg, &r.c, 255, 255, 0xFFFFFFFFu, &active) == FW_PARAM_UNKNOWN);
    TH_CHECK(active == 0u, "active %u", active);
    TH_CHECK(fw_ctrl_set_param(&r.cfg, &r.c, 3, FW_PARAM_P, 1, &active) == FW_PARAM_BAD_JOINT);
    TH_CHECK(fw_ctrl_get_param(&r.cfg, &r.c, 0, FW_PARAM_COUNT, &active) == FW_PARAM_UNKNOWN);
}

/* No parameter moves another: an effort_limit below the joint's i_clamp is
 * refused and changes nothing; with i_clamp lowered first it is taken, and
 * raising it again leaves i_clamp where it was set. */
void test_effort_limit_and_i_clamp(void)
{
    th_t r;
    th_up(&r, false);
    uint32_t active = 0, clamp = 0;
    const uint32_t q100 = (uint32_t)100 << 16, q3000 = (uint32_t)3000 << 16;
    TH_CHECK(fw_ctrl_get_param(&r.cfg, &r.c, 1, FW_PARAM_I_CLAMP, &clamp) == FW_PARAM_OK);
    TH_CHECK(clamp > q100, "default i_clamp %u", clamp);
    TH_CHECK(fw_ctrl_set_param(&r.cfg, &r.c, 1, FW_PARAM_EFFORT_LIMIT, q100, &active) ==
             FW_PARAM_OUT_OF_RANGE);
    TH_CHECK(fw_ctrl_get_param(&r.cfg, &r.c, 1, FW_PARAM_I_CLAMP, &active) == FW_PARAM_OK &&
             active == clamp, "i_clamp %u, was %u", active, clamp);
    TH_CHECK(fw_ctrl_set_param(&r.cfg, &r.c, 1, FW_PARAM_I_CLAMP, q100, &active) == FW_PARAM_OK);
    TH_CHECK(fw_ctrl_set_param(&r.cfg, &r.c, 1, FW_PARAM_EFFORT_LIMIT, q100, &active) == FW_PARAM_OK &&
             active == q100, "effort %u", active);
    TH_CHECK(fw_ctrl_set_param(&r.cfg, &r.c, 1, FW_PARAM_EFFORT_LIMIT, q3000, &active) == FW_PARAM_OK);
    TH_CHECK(fw_ctrl_get_param(&r.cfg, &r.c, 1, FW_PARAM_I_CLAMP, &active) == FW_PARAM_OK &&
             active == q100, "i_clamp %u after raising effort_limit", active);
    TH_CHECK(fw_ctrl_set_param(&r.cfg, &r.c, 1, FW_PARAM_I_CLAMP, q3000 + 65536u, &active) ==
             FW_PARAM_OUT_OF_RANGE);
}
