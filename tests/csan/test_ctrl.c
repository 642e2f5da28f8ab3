/*
 * tests/csan/test_ctrl.c: the controller's state machine and frame handling
 * (fw/ctrl.h): every command in every state, e-stops (to the node and
 * broadcast), the encoder timeout; frames of every id, length and flags;
 * a full outbox.
 */
#include <stdbool.h>
#include <stdint.h>
#include <string.h>

#include "suite.h"

static void ctrl_state_machine(bool lockstep)
{
    th_t r;
    th_up(&r, lockstep);
    TH_CHECK(th_command(&r, FW_CMD_DISABLE) == 0);       /* already IDLE */
    TH_CHECK(th_command(&r, FW_CMD_CLEAR_FAULT) == 0);
    TH_CHECK(th_command(&r, 0) == 2 && th_command(&r, 200) == 2);
    TH_CHECK(th_command(&r, FW_CMD_ENABLE) == 0 && r.c.state == FW_STATE_ENABLED);
    TH_CHECK(th_command(&r, FW_CMD_ENABLE) == 0);        /* idempotent */
    TH_CHECK(th_command(&r, FW_CMD_CLEAR_FAULT) == 1);   /* nothing to clear in ENABLED */
    uint8_t t = 1;
    for (int k = 0; k < 20; k++, t = th_enc_tick(t + 1u)) {
        th_encoder(&r, t, TH_HOME_Q0_RAD_Q16, TH_HOME_Q1_RAD_Q16, TH_HOME_Q2_RAD_Q16);
        th_tick(&r, 1);
        th_check_torque_frames(&r);
    }
    const fw_can_frame_t estop = th_estop_frame(&r, 1);
    th_feed(&r, &estop);
    TH_CHECK(r.c.state == FW_STATE_ESTOP, "state %d", (int)r.c.state);
    th_encoder(&r, t, TH_HOME_Q0_RAD_Q16, TH_HOME_Q1_RAD_Q16, TH_HOME_Q2_RAD_Q16);
    th_tick(&r, 1);
    th_check_torque_frames(&r);
    TH_CHECK(th_command(&r, FW_CMD_ENABLE) == 1 && r.c.state == FW_STATE_ESTOP);
    TH_CHECK(th_command(&r, FW_CMD_DISABLE) == 1);
    TH_CHECK(th_command(&r, FW_CMD_CLEAR_FAULT) == 0 && r.c.state == FW_STATE_IDLE);
    TH_CHECK(th_command(&r, FW_CMD_ENABLE) == 0 && th_command(&r, FW_CMD_DISABLE) == 0);
    TH_CHECK(r.c.state == FW_STATE_IDLE, "state %d", (int)r.c.state);
    const fw_can_frame_t estop0 = th_estop_frame(&r, 0);
    const uint32_t rej = r.c.cnt.frames_rejected;
    th_feed(&r, &estop0);
    TH_CHECK(r.c.state == FW_STATE_IDLE && r.c.cnt.frames_rejected == rej + 1u,
              "state %d, frames_rejected %u -> %u", (int)r.c.state, rej, r.c.cnt.frames_rejected);
    fw_can_frame_t b = th_estop_frame(&r, 1);
    b.id = ARM_ESTOP_FRAME_ID;   /* node 0: every arm */
    th_feed(&r, &b);
    TH_CHECK(r.c.state == FW_STATE_ESTOP, "state %d", (int)r.c.state);
    if (!lockstep) { /* encoder timeout in real time */
        TH_CHECK(th_command(&r, FW_CMD_CLEAR_FAULT) == 0 && th_command(&r, FW_CMD_ENABLE) == 0);
        th_tick(&r, r.c.tk.encoder_timeout + 2u);
        TH_CHECK(r.c.state == FW_STATE_FAULT && r.c.fault == FW_FAULT_ENCODER_TIMEOUT,
                  "state %d fault %d", (int)r.c.state, (int)r.c.fault);
        th_check_torque_frames(&r);
        TH_CHECK(th_command(&r, FW_CMD_ENABLE) == 1);
        TH_CHECK(th_command(&r, FW_CMD_CLEAR_FAULT) == 0 && r.c.fault == FW_FAULT_NONE);
    }
}

void test_ctrl_state_machine_realtime(void) { ctrl_state_machine(false); }
void test_ctrl_state_machine_lockstep(void) { ctrl_state_machine(true); }

void test_ctrl_malformed_frames(void)
{
    th_t r;
    th_up(&r, false);
    static const uint32_t bases[] = {
        ARM_ESTOP_FRAME_ID, ARM_ENCODER_FEEDBACK_FRAME_ID, ARM_JOINT_TARGET_FRAME_ID,
        ARM_CART_GOAL_FRAME_ID, ARM_COMMAND_FRAME_ID, ARM_PARAM_SET_FRAME_ID,
        ARM_PARAM_GET_FRAME_ID, 0x0F0u, 0x7F0u, 0x100u,
    };
    uint8_t junk[64];
    memset(junk, 0xFF, sizeof junk);
    for (unsigned k = 0; k < sizeof bases / sizeof bases[0]; k++) {
        for (unsigned len = 0; len <= 64u; len++) {
            for (unsigned flags = 0; flags < 16u; flags++) {
                fw_can_frame_t f = th_frame(&r, bases[k]);
                f.flags = (uint8_t)flags;
                f.len = (uint8_t)len;
                memcpy(f.data, junk, len);
                const fw_ctrl_t before = r.c;
                th_feed(&r, &f);
                TH_CHECK(r.c.cnt.frames_rx == before.cnt.frames_rx + 1u);
                TH_CHECK(r.c.cnt.frames_rejected <= before.cnt.frames_rejected + 1u);
                if (r.c.state != FW_STATE_IDLE) { /* ESTOP 0xFF / ENABLE: legitimate */
                    TH_CHECK(bases[k] == ARM_ESTOP_FRAME_ID && flags == 0u && len == 1u,
                              "id 0x%x flags %u len %u: state %d", f.id, flags, len,
                              (int)r.c.state);
                    TH_CHECK(th_command(&r, FW_CMD_CLEAR_FAULT) == 0);
                }
            }
        }
    }
}

void test_outbox_overflow_counted(void)
{
    th_t r;
    th_up(&r, true);
    TH_CHECK(th_command(&r, FW_CMD_ENABLE) == 0);
    /* a port that did not drain its outbox: the torque answer (and the
     * trace of this step) do not fit */
    const fw_can_frame_t f = th_encoder_frame(&r, 1, TH_HOME_Q0_RAD_Q16, TH_HOME_Q1_RAD_Q16,
                                               TH_HOME_Q2_RAD_Q16);
    memset(&r.out, 0, sizeof r.out);
    r.out.count = FW_OUTBOX_MAX;
    const uint32_t before = r.c.cnt.outbox_overflow, steps = r.c.steps;
    fw_ctrl_on_frame(&r.cfg, &r.c, &f, &r.out);
    TH_CHECK(r.out.count == FW_OUTBOX_MAX && r.c.cnt.outbox_overflow >= before + 1u,
              "count %u, outbox_overflow %u -> %u", r.out.count, before, r.c.cnt.outbox_overflow);
    TH_CHECK(r.c.steps == steps + 1u);  /* the step ran: only its frames were lost */
    /* the port's reports */
    fw_ctrl_count_send_error(&r.c);
    fw_ctrl_count_deadline_miss(&r.c);
    TH_CHECK(r.c.cnt.send_errors == 1u && r.c.cnt.deadline_misses == 1u);
}
