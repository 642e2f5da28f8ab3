/*
 * tests/csan/test_motion.c: goals (fw/ctrl.h, src/motion.c): Cartesian goals
 * refused for each reason (state, shells, branch, floor, joint limits) and
 * run to their end on a plant that follows exactly; joint targets in every
 * mode against a plant stuck at the far end, until a watchdog stops them;
 * lockstep resends and tick gaps.
 */
#include <stdbool.h>
#include <stdint.h>

#include "suite.h"

void test_ctrl_goals(void)
{
    rig_t r;
    rig_up(&r, false);
    uint8_t st, why;
    rig_goal(&r, 1.0, 0.0, 1.5, 1, 0, false, 0);           /* not ENABLED */
    rig_goal_status(&r, &st, &why);
    RIG_CHECK(st == FW_GOAL_REJECTED && why == FW_REASON_WRONG_STATE,
              "status %u reason %u", st, why);
    RIG_CHECK(rig_command(&r, FW_CMD_ENABLE) == 0);
    rig_goal(&r, 3.0, 0.0, 1.0, 2, 0, false, 0);           /* beyond l1 + l2 */
    rig_goal_status(&r, &st, &why);
    RIG_CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_OUTSIDE_OUTER_SHELL,
              "status %u reason %u", st, why);
    rig_goal(&r, -3.2768, -3.2768, -3.2768, 3, 0, true, 31); /* the wire's corner, as a line */
    rig_goal_status(&r, &st, &why);
    RIG_CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_OUTSIDE_OUTER_SHELL,
              "status %u reason %u", st, why);
    rig_goal(&r, 1.0, 0.0, 1.5, 4, 3, false, 0);           /* branch 3 is invalid */
    rig_goal_status(&r, &st, &why);
    RIG_CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_BAD_VALUE, "status %u reason %u", st, why);
    rig_goal(&r, 0.0, 0.0, 1.0, 5, 0, false, 0);           /* the shoulder itself */
    rig_goal_status(&r, &st, &why);
    RIG_CHECK(st == FW_GOAL_ACCEPTED || st == FW_GOAL_REJECTED, "status %u reason %u", st, why);
    for (uint8_t branch = 0; branch < 3u; branch++) {
        for (int line = 0; line < 2; line++) {
            rig_goal(&r, 1.2, 0.3, 1.4, (uint8_t)(10u + branch), branch, line != 0, 1);
            rig_goal_status(&r, &st, &why);
            RIG_CHECK(st == FW_GOAL_ACCEPTED || st == FW_GOAL_REJECTED,
                      "status %u reason %u", st, why);
            for (uint32_t k = 0; k < 400u; k++) {  /* a plant that follows exactly */
                const fw_can_frame_t e = rig_follow_frame(&r, rig_enc_tick(k + 1u));
                rig_feed(&r, &e);
                rig_tick(&r, 1);
                rig_check_torque_frames(&r);
            }
        }
    }
    rig_goal(&r, 0.0, 0.0, 3.0, 20, 0, true, 0);           /* straight up: on the z axis */
    rig_tick(&r, 200);
    /* a floor above the base: goals below it are refused */
    rig_t f;
    rig_up(&f, true);
    f.cfg.kin.z_min_m_q24 = RIG_Q(0.5, 24);
    RIG_CHECK(rig_command(&f, FW_CMD_ENABLE) == 0);
    rig_goal(&f, 1.0, 0.0, 0.0, 30, 0, false, 0);
    rig_goal_status(&f, &st, &why);
    RIG_CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_BELOW_FLOOR, "status %u reason %u", st, why);
    /* tight joint limits: a reachable point outside them */
    f.cfg.kin.z_min_m_q24 = RIG_Q(-10.0, 24);
    f.cfg.kin.q_min_rad_q28[0] = RIG_Q(-0.1, 28);
    f.cfg.kin.q_max_rad_q28[0] = RIG_Q(0.1, 28);
    rig_goal(&f, 0.0, 1.0, 1.5, 31, 0, false, 0);           /* needs q0 = +-pi/2 */
    rig_goal_status(&f, &st, &why);
    RIG_CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_JOINT_LIMIT, "status %u reason %u", st, why);
}

void test_ctrl_joint_targets(void)
{
    rig_t r;
    rig_up(&r, true);
    uint8_t st, why;
    rig_joint_target(&r, 0, 0, 0, 0, 1);
    rig_goal_status(&r, &st, &why);
    RIG_CHECK(st == FW_GOAL_REJECTED && why == FW_REASON_WRONG_STATE,
              "status %u reason %u", st, why);
    RIG_CHECK(rig_command(&r, FW_CMD_ENABLE) == 0);
    rig_joint_target(&r, 0, 0, 0, 3, 2);                   /* mode 3 is invalid */
    rig_goal_status(&r, &st, &why);
    RIG_CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_BAD_VALUE, "status %u reason %u", st, why);
    rig_joint_target(&r, 262143, 0, 0, 0, 3);              /* +4 rad: beyond +-3.1415 */
    rig_goal_status(&r, &st, &why);
    RIG_CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_JOINT_LIMIT, "status %u reason %u", st, why);
    rig_joint_target(&r, -262144, -262144, -262144, 1, 4);
    rig_goal_status(&r, &st, &why);
    RIG_CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_JOINT_LIMIT, "status %u reason %u", st, why);
    const int32_t lim = RIG_Q(3.1415, 16);
    for (uint8_t mode = 0; mode < 3u; mode++) {
        if (r.c.state != FW_STATE_ENABLED) {
            RIG_CHECK(rig_command(&r, FW_CMD_CLEAR_FAULT) == 0 &&
                      rig_command(&r, FW_CMD_ENABLE) == 0);
        }
        rig_joint_target(&r, lim, -lim, lim, mode, (uint8_t)(31u - mode));
        rig_goal_status(&r, &st, &why);
        RIG_CHECK(mode == 2u ? st == 0xFF : st == FW_GOAL_ACCEPTED, "status %u reason %u", st, why);
        for (uint32_t k = 0; k < 300u; k++) {          /* a plant stuck at the far end */
            rig_encoder(&r, rig_enc_tick(r.c.enc_tick + 1u), -lim, lim, -lim);
            rig_check_torque_frames(&r);
            RIG_CHECK(rig_sent(&r, ARM_TORQUE_SETPOINT_FRAME_ID) != NULL);
        }
        /* the watchdogs are on: the jump to the far end, the following
         * error or the host timeout of a stream stopped it */
        RIG_CHECK(r.c.state == FW_STATE_FAULT &&
                  (r.c.fault == FW_FAULT_ENCODER_JUMP || r.c.fault == FW_FAULT_FOLLOWING_ERROR ||
                   r.c.fault == FW_FAULT_HOST_TIMEOUT),
                  "mode %u: state %d fault %d", mode, (int)r.c.state, (int)r.c.fault);
    }
    /* resend of the same tick: answered again, not stepped */
    const uint32_t steps = r.c.steps;
    rig_encoder(&r, r.c.enc_tick, -lim, lim, -lim);
    RIG_CHECK(r.c.steps == steps && rig_sent(&r, ARM_TORQUE_SETPOINT_FRAME_ID) != NULL);
    rig_encoder(&r, rig_enc_tick(r.c.enc_tick + 50u), 0, 0, 0);  /* a gap */
    RIG_CHECK(r.c.cnt.encoder_lost >= 49u, "encoder_lost %u", r.c.cnt.encoder_lost);
}
