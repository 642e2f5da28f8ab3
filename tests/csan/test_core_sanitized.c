/*
 * tests/csan/test_core_sanitized.c: host unit tests of firmware/core under
 * -fsanitize=address,undefined -fno-sanitize-recover=all (mk/fuzz.mk,
 * `make sanitize-test`; run by tests/fuzz/test_sanitized.py).
 *
 * The point is the sanitizers: every public entry point of the core is
 * driven through its edge cases (extreme angles, positions, gains, errors,
 * rates; frames of every kind in every state), so that any undefined
 * behaviour or out-of-bounds access aborts the run with a report. The
 * assertions check what the headers promise on those edges (bounds, reasons,
 * state changes), not the numerics the Python tests cover.
 *
 * The configuration is fw_ctrl_cfg_default() (configs/, every watchdog on),
 * the one the stack runs; this program also provides fw_assert_failed(), so
 * that it sees FW_ASSERT (fw/assert.h) fire on misuse instead of trapping.
 *
 * Output: one line per test, "ok NAME" or "not ok NAME", failed checks
 * above it, then "1..N" and "# failed K". Exit status: 0 when all passed,
 * 1 otherwise (a sanitizer abort exits earlier, without the "1..N" line).
 */
#include <limits.h>
#include <setjmp.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "arm.h"
#include "fw/assert.h"
#include "fw/ctrl.h"
#include "fw/ctrl_cfg.h"
#include "fw/fixed.h"
#include "fw/grav.h"
#include "fw/kin.h"
#include "fw/pid.h"
#include "fw/traj.h"

/* v (a compile-time double) in Q(bits), rounded to nearest */
#define FZ_Q(v, bits) ((int32_t)((v) * (double)(1LL << (bits)) + ((v) >= 0 ? 0.5 : -0.5)))

/* FW_ASSERT lands here (this definition replaces the core's trap): back to
 * the test that expected it, or a failed run if none did. */
static jmp_buf g_assert_jump;
static bool g_assert_armed;
static const char *g_assert_what;

_Noreturn void fw_assert_failed(const char *file, int line, const char *what)
{
    g_assert_what = what;
    if (g_assert_armed) {
        g_assert_armed = false;
        longjmp(g_assert_jump, 1);
    }
    printf("# FW_ASSERT at %s:%d: %s\n", file, line, what);
    fflush(stdout);
    abort();
}

/* The default configuration, in one mode and for one node. */
static void cfg_default(fw_ctrl_cfg_t *cfg, bool lockstep, uint8_t node)
{
    fw_ctrl_cfg_default(cfg);
    cfg->lockstep = lockstep;
    cfg->node_id = node;
}

/* ---- a tiny runner ------------------------------------------------------ */

static int g_failed_checks;

#define CHECK(cond)                                                            \
    do {                                                                       \
        if (!(cond)) {                                                         \
            printf("#   %s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
            g_failed_checks++;                                                 \
        }                                                                      \
    } while (0)

static int g_tests, g_failed_tests;

static void run(const char *name, void (*fn)(void))
{
    const int before = g_failed_checks;
    fn();
    g_tests++;
    if (g_failed_checks != before) {
        g_failed_tests++;
        printf("not ok %d %s\n", g_tests, name);
    } else {
        printf("ok %d %s\n", g_tests, name);
    }
    fflush(stdout);
}

#define RUN(fn) run(#fn, fn)

static const int32_t edge_i32[] = {
    INT32_MIN, INT32_MIN + 1, (int32_t)-FW_TWO_PI_Q28,
    -FW_PI_Q28 - 1, -FW_PI_Q28, -FW_HALF_PI_Q28, -(1 << 28), -65536, -4096, -1, 0, 1, 4096,
    65536, 1 << 28, FW_HALF_PI_Q28, FW_PI_Q28, FW_PI_Q28 + 1, INT32_MAX - 1, INT32_MAX,
};
#define N_EDGE ((int)(sizeof edge_i32 / sizeof edge_i32[0]))

/* ---- fw_ctrl helpers ---------------------------------------------------- */

typedef struct {
    fw_ctrl_cfg_t cfg;
    fw_ctrl_t c;
    fw_outbox_t out;
} rig_t;

static uint32_t node_id(const rig_t *r) { return r->cfg.node_id & FW_NODE_MASK; }

static void frame(rig_t *r, uint32_t base, const uint8_t *data, uint8_t len)
{
    fw_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = base | node_id(r);
    f.len = len;
    if (len > 0u) {
        memcpy(f.data, data, len);
    }
    memset(&r->out, 0, sizeof r->out);
    fw_ctrl_on_frame(&r->cfg, &r->c, &f, &r->out);
    CHECK(r->out.count <= FW_OUTBOX_MAX);
}

static void tick(rig_t *r, uint32_t n)
{
    for (uint32_t k = 0; k < n; k++) {
        memset(&r->out, 0, sizeof r->out);
        fw_ctrl_tick(&r->cfg, &r->c, &r->out);
        CHECK(r->out.count <= FW_OUTBOX_MAX);
    }
}

/* The frame of a base id in the last outbox, or NULL. */
static const fw_can_frame_t *sent(const rig_t *r, uint32_t base)
{
    for (unsigned k = 0; k < r->out.count; k++) {
        if ((r->out.frame[k].id & ~FW_NODE_MASK) == base) {
            return &r->out.frame[k];
        }
    }
    return NULL;
}

static void encoder(rig_t *r, uint8_t tick_no, int32_t q0, int32_t q1, int32_t q2)
{
    const struct arm_encoder_feedback_t m = {.enc_tick = tick_no, .enc_q0 = q0, .enc_q1 = q1,
                                             .enc_q2 = q2};
    uint8_t d[8];
    CHECK(arm_encoder_feedback_pack(d, &m, sizeof d) == 8);
    frame(r, ARM_ENCODER_FEEDBACK_FRAME_ID, d, 8);
}

static uint8_t command(rig_t *r, uint8_t code)
{
    const uint8_t d[2] = {code, 7};
    frame(r, ARM_COMMAND_FRAME_ID, d, 2);
    const fw_can_frame_t *a = sent(r, ARM_COMMAND_ACK_FRAME_ID);
    CHECK(a != NULL);
    struct arm_command_ack_t m;
    memset(&m, 0, sizeof m);
    if (a != NULL) {
        CHECK(arm_command_ack_unpack(&m, a->data, a->len) == 0);
    }
    CHECK(m.ca_state == (uint8_t)r->c.state);
    return m.ca_result;
}

/* The status and reason of the last GOAL_STATUS sent. */
static void goal_status(const rig_t *r, uint8_t *status, uint8_t *reason)
{
    *status = 0xFF;
    *reason = 0xFF;
    for (unsigned k = 0; k < r->out.count; k++) {
        if ((r->out.frame[k].id & ~FW_NODE_MASK) == ARM_GOAL_STATUS_FRAME_ID) {
            struct arm_goal_status_t m;
            CHECK(arm_goal_status_unpack(&m, r->out.frame[k].data, r->out.frame[k].len) == 0);
            *status = m.gs_status;
            *reason = m.gs_reason;
        }
    }
}

static void goal(rig_t *r, double x, double y, double z, uint8_t id, uint8_t branch,
                 bool line, uint8_t move_time)
{
    const struct arm_cart_goal_t m = {
        .goal_x = (int16_t)(x * 10000.0), .goal_y = (int16_t)(y * 10000.0),
        .goal_z = (int16_t)(z * 10000.0), .goal_id = id, .goal_branch = branch,
        .goal_line = line ? 1u : 0u, .goal_move_time = move_time,
    };
    uint8_t d[8];
    CHECK(arm_cart_goal_pack(d, &m, sizeof d) == 8);
    frame(r, ARM_CART_GOAL_FRAME_ID, d, 8);
}

static void joint_target(rig_t *r, int32_t q0, int32_t q1, int32_t q2, uint8_t mode, uint8_t seq)
{
    const struct arm_joint_target_t m = {.jt_q0 = q0, .jt_q1 = q1, .jt_q2 = q2, .jt_mode = mode,
                                         .jt_seq = seq};
    uint8_t d[8];
    CHECK(arm_joint_target_pack(d, &m, sizeof d) == 8);
    frame(r, ARM_JOINT_TARGET_FRAME_ID, d, 8);
}

/* Torque frames always within the ceiling; zero with the brake outside ENABLED. */
static void check_torque_frames(const rig_t *r)
{
    for (unsigned k = 0; k < r->out.count; k++) {
        const fw_can_frame_t *f = &r->out.frame[k];
        if ((f->id & ~FW_NODE_MASK) != ARM_TORQUE_SETPOINT_FRAME_ID) {
            continue;
        }
        struct arm_torque_setpoint_t t;
        CHECK(arm_torque_setpoint_unpack(&t, f->data, f->len) == 0);
        const int32_t tau[3] = {t.tq_tau0, t.tq_tau1, t.tq_tau2};
        for (int j = 0; j < 3; j++) {
            const int64_t lim = ((int64_t)r->cfg.effort_max_nm_q16[j] * 10 + 32768) / 65536;
            CHECK(tau[j] >= -lim && tau[j] <= lim);
            if (r->c.state != FW_STATE_ENABLED) {
                CHECK(tau[j] == 0);
            }
        }
        CHECK(r->c.state == FW_STATE_ENABLED || t.tq_brake == 1u);
    }
}

static void rig_up(rig_t *r, bool lockstep)
{
    memset(r, 0, sizeof *r);
    cfg_default(&r->cfg, lockstep, 1);
    fw_ctrl_init(&r->cfg, &r->c);
    CHECK(r->c.state == FW_STATE_BOOT);
    encoder(r, 0, 0, 39322, -78643); /* home pose 0, 0.6, -1.2 rad in Q16 */
    CHECK(r->c.state == FW_STATE_IDLE);
}

/* ---- fw_ctrl ------------------------------------------------------------ */

static void ctrl_state_machine(bool lockstep)
{
    rig_t r;
    rig_up(&r, lockstep);
    CHECK(command(&r, FW_CMD_DISABLE) == 0);       /* already IDLE */
    CHECK(command(&r, FW_CMD_CLEAR_FAULT) == 0);
    CHECK(command(&r, 0) == 2 && command(&r, 200) == 2);
    CHECK(command(&r, FW_CMD_ENABLE) == 0 && r.c.state == FW_STATE_ENABLED);
    CHECK(command(&r, FW_CMD_ENABLE) == 0);        /* idempotent */
    CHECK(command(&r, FW_CMD_CLEAR_FAULT) == 1);   /* nothing to clear in ENABLED */
    uint8_t t = 1;
    for (int k = 0; k < 20; k++, t = (uint8_t)((t + 1u) & 127u)) {
        encoder(&r, t, 0, 39322, -78643);
        tick(&r, 1);
        check_torque_frames(&r);
    }
    const uint8_t estop[1] = {1};
    frame(&r, ARM_ESTOP_FRAME_ID, estop, 1);
    CHECK(r.c.state == FW_STATE_ESTOP);
    encoder(&r, t, 0, 39322, -78643);
    tick(&r, 1);
    check_torque_frames(&r);
    CHECK(command(&r, FW_CMD_ENABLE) == 1 && r.c.state == FW_STATE_ESTOP);
    CHECK(command(&r, FW_CMD_DISABLE) == 1);
    CHECK(command(&r, FW_CMD_CLEAR_FAULT) == 0 && r.c.state == FW_STATE_IDLE);
    CHECK(command(&r, FW_CMD_ENABLE) == 0 && command(&r, FW_CMD_DISABLE) == 0);
    CHECK(r.c.state == FW_STATE_IDLE);
    const uint8_t estop0[1] = {0};
    const uint32_t rej = r.c.cnt.frames_rejected;
    frame(&r, ARM_ESTOP_FRAME_ID, estop0, 1);
    CHECK(r.c.state == FW_STATE_IDLE && r.c.cnt.frames_rejected == rej + 1u);
    /* broadcast e-stop (node 0) */
    fw_can_frame_t b;
    memset(&b, 0, sizeof b);
    b.id = ARM_ESTOP_FRAME_ID;
    b.len = 1;
    b.data[0] = 1;
    memset(&r.out, 0, sizeof r.out);
    fw_ctrl_on_frame(&r.cfg, &r.c, &b, &r.out);
    CHECK(r.c.state == FW_STATE_ESTOP);
    if (!lockstep) { /* encoder timeout in real time */
        CHECK(command(&r, FW_CMD_CLEAR_FAULT) == 0 && command(&r, FW_CMD_ENABLE) == 0);
        tick(&r, r.c.tk.encoder_timeout + 2u);
        CHECK(r.c.state == FW_STATE_FAULT && r.c.fault == FW_FAULT_ENCODER_TIMEOUT);
        check_torque_frames(&r);
        CHECK(command(&r, FW_CMD_ENABLE) == 1);
        CHECK(command(&r, FW_CMD_CLEAR_FAULT) == 0 && r.c.fault == FW_FAULT_NONE);
    }
}

static void test_ctrl_state_machine_realtime(void) { ctrl_state_machine(false); }
static void test_ctrl_state_machine_lockstep(void) { ctrl_state_machine(true); }

static void test_ctrl_malformed_frames(void)
{
    rig_t r;
    rig_up(&r, false);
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
                fw_can_frame_t f;
                memset(&f, 0, sizeof f);
                f.id = bases[k] | node_id(&r);
                f.flags = (uint8_t)flags;
                f.len = (uint8_t)len;
                memcpy(f.data, junk, len);
                const fw_ctrl_t before = r.c;
                memset(&r.out, 0, sizeof r.out);
                fw_ctrl_on_frame(&r.cfg, &r.c, &f, &r.out);
                CHECK(r.c.cnt.frames_rx == before.cnt.frames_rx + 1u);
                CHECK(r.c.cnt.frames_rejected <= before.cnt.frames_rejected + 1u);
                CHECK(r.out.count <= FW_OUTBOX_MAX);
                if (r.c.state != FW_STATE_IDLE) { /* ESTOP 0xFF / ENABLE: legitimate */
                    CHECK(bases[k] == ARM_ESTOP_FRAME_ID && flags == 0u && len == 1u);
                    CHECK(command(&r, FW_CMD_CLEAR_FAULT) == 0);
                }
            }
        }
    }
}

static void test_ctrl_goals(void)
{
    rig_t r;
    rig_up(&r, false);
    uint8_t st, why;
    goal(&r, 1.0, 0.0, 1.5, 1, 0, false, 0);           /* not ENABLED */
    goal_status(&r, &st, &why);
    CHECK(st == FW_GOAL_REJECTED && why == FW_REASON_WRONG_STATE);
    CHECK(command(&r, FW_CMD_ENABLE) == 0);
    goal(&r, 3.0, 0.0, 1.0, 2, 0, false, 0);           /* beyond l1 + l2 */
    goal_status(&r, &st, &why);
    CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_OUTSIDE_OUTER_SHELL);
    goal(&r, -3.2768, -3.2768, -3.2768, 3, 0, true, 31); /* the wire's corner, as a line */
    goal_status(&r, &st, &why);
    CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_OUTSIDE_OUTER_SHELL);
    goal(&r, 1.0, 0.0, 1.5, 4, 3, false, 0);           /* branch 3 is invalid */
    goal_status(&r, &st, &why);
    CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_BAD_VALUE);
    goal(&r, 0.0, 0.0, 1.0, 5, 0, false, 0);           /* the shoulder itself */
    goal_status(&r, &st, &why);
    CHECK(st == FW_GOAL_ACCEPTED || st == FW_GOAL_REJECTED);
    for (uint8_t branch = 0; branch < 3u; branch++) {
        for (int line = 0; line < 2; line++) {
            goal(&r, 1.2, 0.3, 1.4, (uint8_t)(10u + branch), branch, line != 0, 1);
            goal_status(&r, &st, &why);
            CHECK(st == FW_GOAL_ACCEPTED || st == FW_GOAL_REJECTED);
            for (uint32_t k = 0; k < 400u; k++) {  /* a plant that follows exactly */
                encoder(&r, (uint8_t)((k + 1u) & 127u), (r.c.q_sp_rad_q28[0] + 2048) >> 12,
                        (r.c.q_sp_rad_q28[1] + 2048) >> 12, (r.c.q_sp_rad_q28[2] + 2048) >> 12);
                tick(&r, 1);
                check_torque_frames(&r);
            }
        }
    }
    goal(&r, 0.0, 0.0, 3.0, 20, 0, true, 0);           /* straight up: on the z axis */
    tick(&r, 200);
    /* a floor above the base: goals below it are refused */
    rig_t f;
    rig_up(&f, true);
    f.cfg.kin.z_min_m_q24 = FZ_Q(0.5, 24);
    CHECK(command(&f, FW_CMD_ENABLE) == 0);
    goal(&f, 1.0, 0.0, 0.0, 30, 0, false, 0);
    goal_status(&f, &st, &why);
    CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_BELOW_FLOOR);
    /* tight joint limits: a reachable point outside them */
    f.cfg.kin.z_min_m_q24 = FZ_Q(-10.0, 24);
    f.cfg.kin.q_min_rad_q28[0] = FZ_Q(-0.1, 28);
    f.cfg.kin.q_max_rad_q28[0] = FZ_Q(0.1, 28);
    goal(&f, 0.0, 1.0, 1.5, 31, 0, false, 0);           /* needs q0 = +-pi/2 */
    goal_status(&f, &st, &why);
    CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_JOINT_LIMIT);
}

static void test_ctrl_joint_targets(void)
{
    rig_t r;
    rig_up(&r, true);
    uint8_t st, why;
    joint_target(&r, 0, 0, 0, 0, 1);
    goal_status(&r, &st, &why);
    CHECK(st == FW_GOAL_REJECTED && why == FW_REASON_WRONG_STATE);
    CHECK(command(&r, FW_CMD_ENABLE) == 0);
    joint_target(&r, 0, 0, 0, 3, 2);                   /* mode 3 is invalid */
    goal_status(&r, &st, &why);
    CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_BAD_VALUE);
    joint_target(&r, 262143, 0, 0, 0, 3);              /* +4 rad: beyond +-3.1415 */
    goal_status(&r, &st, &why);
    CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_JOINT_LIMIT);
    joint_target(&r, -262144, -262144, -262144, 1, 4);
    goal_status(&r, &st, &why);
    CHECK(st == FW_GOAL_REJECTED && why == FW_KIN_JOINT_LIMIT);
    const int32_t lim = FZ_Q(3.1415, 16);
    for (uint8_t mode = 0; mode < 3u; mode++) {
        if (r.c.state != FW_STATE_ENABLED) {
            CHECK(command(&r, FW_CMD_CLEAR_FAULT) == 0 && command(&r, FW_CMD_ENABLE) == 0);
        }
        joint_target(&r, lim, -lim, lim, mode, (uint8_t)(31u - mode));
        goal_status(&r, &st, &why);
        CHECK(mode == 2u ? st == 0xFF : st == FW_GOAL_ACCEPTED);
        for (uint32_t k = 0; k < 300u; k++) {          /* a plant stuck at the far end */
            encoder(&r, (uint8_t)((r.c.enc_tick + 1u) & 127u), -lim, lim, -lim);
            check_torque_frames(&r);
            CHECK(sent(&r, ARM_TORQUE_SETPOINT_FRAME_ID) != NULL);
        }
        /* the watchdogs are on: the jump to the far end, the following
         * error or the host timeout of a stream stopped it */
        CHECK(r.c.state == FW_STATE_FAULT &&
              (r.c.fault == FW_FAULT_ENCODER_JUMP || r.c.fault == FW_FAULT_FOLLOWING_ERROR ||
               r.c.fault == FW_FAULT_HOST_TIMEOUT));
    }
    /* resend of the same tick: answered again, not stepped */
    const uint32_t steps = r.c.steps;
    encoder(&r, r.c.enc_tick, -lim, lim, -lim);
    CHECK(r.c.steps == steps && sent(&r, ARM_TORQUE_SETPOINT_FRAME_ID) != NULL);
    encoder(&r, (uint8_t)((r.c.enc_tick + 50u) & 127u), 0, 0, 0);  /* a gap */
    CHECK(r.c.cnt.encoder_lost >= 49u);
}

static void test_ctrl_params(void)
{
    static const uint32_t values[] = {
        0u, 1u, 654u, 655u, 65535u, 65536u, 65537u, (uint32_t)200 << 16, ((uint32_t)200 << 16) + 1u,
        (uint32_t)20 << 16, ((uint32_t)20 << 16) + 1u, (uint32_t)500 << 16, (uint32_t)501 << 16,
        (uint32_t)FW_GAIN_MAX_Q16, (uint32_t)FW_GAIN_MAX_Q16 + 1u, 0x7FFFFFFFu, 0x80000000u,
        0xFFFFFFFFu,
    };
    rig_t r;
    rig_up(&r, false);
    for (unsigned joint = 0; joint < 256u; joint += (joint < 4u ? 1u : 63u)) {
        for (unsigned param = 0; param < 256u; param += (param < 11u ? 1u : 61u)) {
            for (unsigned k = 0; k < sizeof values / sizeof values[0]; k++) {
                const struct arm_param_set_t m = {.ps_seq = (uint8_t)k, .ps_joint = (uint8_t)joint,
                                                  .ps_param = (uint8_t)param,
                                                  .ps_value = values[k]};
                uint8_t d[8];
                CHECK(arm_param_set_pack(d, &m, sizeof d) == 8);
                frame(&r, ARM_PARAM_SET_FRAME_ID, d, 8);
                CHECK(sent(&r, ARM_PARAM_ACK_FRAME_ID) != NULL);
                const struct arm_param_get_t g = {.pg_seq = 1, .pg_joint = (uint8_t)joint,
                                                  .pg_param = (uint8_t)param};
                CHECK(arm_param_get_pack(d, &g, sizeof d) == 3);
                frame(&r, ARM_PARAM_GET_FRAME_ID, d, 3);
                CHECK(sent(&r, ARM_PARAM_ACK_FRAME_ID) != NULL);
                for (int j = 0; j < 3; j++) {
                    const fw_pid_cfg_t *p = &r.c.prm.pid[j];
                    CHECK(p->effort_nm_q16 > 0 && p->effort_nm_q16 <= r.cfg.effort_max_nm_q16[j]);
                    CHECK(p->i_clamp_nm_q16 >= 0 && p->i_clamp_nm_q16 <= p->effort_nm_q16);
                    CHECK(p->p_q16 <= FW_GAIN_MAX_Q16 && p->i_q16 <= FW_GAIN_MAX_Q16 &&
                          p->d_q16 <= FW_GAIN_MAX_Q16);
                }
            }
        }
        /* run the loop with whatever gains are now in force */
        CHECK(command(&r, FW_CMD_ENABLE) == 0);
        for (int k = 0; k < 50; k++) {
            encoder(&r, (uint8_t)((r.c.enc_tick + 1u) & 127u), (k & 1) ? 262143 : -262144, 0,
                    k * 5000);
            tick(&r, 1);
            check_torque_frames(&r);
        }
        /* full-scale jumps between ticks trip ENCODER_JUMP: clear or disable */
        CHECK(command(&r, r.c.state == FW_STATE_FAULT ? FW_CMD_CLEAR_FAULT : FW_CMD_DISABLE) == 0);
    }
    /* the direct API with the extremes */
    uint32_t active = 0;
    CHECK(fw_ctrl_set_param(&r.cfg, &r.c, 255, 255, 0xFFFFFFFFu, &active) == FW_PARAM_UNKNOWN);
    CHECK(active == 0u);
    CHECK(fw_ctrl_set_param(&r.cfg, &r.c, 3, FW_PARAM_P, 1, &active) == FW_PARAM_BAD_JOINT);
    CHECK(fw_ctrl_get_param(&r.cfg, &r.c, 0, FW_PARAM_COUNT, &active) == FW_PARAM_UNKNOWN);
}

/* ---- fw_kin_* ----------------------------------------------------------- */

static void kin_cfg(fw_kin_cfg_t *k)
{
    fw_ctrl_cfg_t c;
    cfg_default(&c, false, 1);
    *k = c.kin;
}

static void test_kin_edges(void)
{
    fw_kin_cfg_t k;
    kin_cfg(&k);
    for (int a = 0; a < N_EDGE; a++) {
        for (int b = 0; b < N_EDGE; b++) {
            const int32_t q[3] = {edge_i32[a], edge_i32[b], edge_i32[(a + b) % N_EDGE]};
            int32_t p[3], J[3][3], R[3][3], xd[3];
            fw_kin_fk(&k, q, p);
            fw_kin_fk_pose(&k, q, R, p);
            fw_kin_jacobian(&k, q, J);
            const int32_t qd[3] = {edge_i32[b], edge_i32[a], INT32_MAX};
            fw_kin_xdot(&k, q, qd, xd);
            fw_kin_manip_t m;
            fw_kin_manipulability(&k, q, &m);
            CHECK(m.measure_q30 >= 0 && m.elbow_sin_q30 >= 0 && m.axis_dist_m_q24 >= 0);

            const int32_t pos[3] = {edge_i32[a], edge_i32[b], edge_i32[(a * 7 + b) % N_EDGE]};
            const fw_kin_reason_t w = fw_kin_workspace(&k, pos);
            CHECK(w <= FW_KIN_BAD_VALUE);
            fw_kin_solutions_t s;
            const fw_kin_reason_t r = fw_kin_ik(&k, pos, edge_i32[b], &s);
            CHECK(r <= FW_KIN_BAD_VALUE && s.count <= FW_KIN_MAX_SOLUTIONS);
            for (int br = 0; br < 4; br++) {
                int32_t qo[3];
                const fw_kin_reason_t rs = fw_kin_ik_select(&k, pos, (fw_kin_branch_t)br, q, qo);
                CHECK(rs <= FW_KIN_BAD_VALUE);
                CHECK(br != 3 || rs == FW_KIN_BAD_VALUE);
                if (rs == FW_KIN_OK) {
                    for (int j = 0; j < 3; j++) {
                        CHECK(qo[j] >= k.q_min_rad_q28[j] && qo[j] <= k.q_max_rad_q28[j]);
                    }
                }
            }
        }
    }
    /* points on the shells and on the axis */
    const int32_t special[][3] = {
        {0, 0, FW_Q24_ONE}, {0, 0, 3 * FW_Q24_ONE}, {0, 0, -FW_Q24_ONE}, {2 * FW_Q24_ONE, 0, FW_Q24_ONE},
        {FW_KIN_AXIS_EPS_M_Q24, 0, 2 * FW_Q24_ONE}, {FW_KIN_AXIS_EPS_M_Q24 + 1, 0, 2 * FW_Q24_ONE},
        {0, 2 * FW_Q24_ONE + 1, FW_Q24_ONE},
    };
    for (unsigned i = 0; i < sizeof special / sizeof special[0]; i++) {
        fw_kin_solutions_t s;
        (void)fw_kin_ik(&k, special[i], 0, &s);
        int32_t qo[3];
        const int32_t now[3] = {0, 0, 0};
        (void)fw_kin_ik_select(&k, special[i], FW_KIN_BRANCH_NEAREST, now, qo);
    }
    CHECK(fw_kin_ik_select(&k, special[3], (fw_kin_branch_t)-1, special[0], (int32_t[3]){0, 0, 0}) ==
          FW_KIN_BAD_VALUE);
    /* unsupported models are refused, not computed */
    const int32_t bad_l[][3] = {{0, 0, FW_Q24_ONE}, {0, FW_Q24_ONE, 0}, {0, -FW_Q24_ONE, FW_Q24_ONE},
                                {INT32_MAX, FW_Q24_ONE, FW_Q24_ONE}, {0, INT32_MAX, INT32_MAX}};
    for (unsigned i = 0; i < sizeof bad_l / sizeof bad_l[0]; i++) {
        fw_kin_cfg_t b = k;
        memcpy(b.l_m_q24, bad_l[i], sizeof b.l_m_q24);
        CHECK(fw_kin_cfg_check(&b) == FW_KIN_BAD_VALUE);
        fw_kin_solutions_t s;
        CHECK(fw_kin_ik(&b, special[3], 0, &s) == FW_KIN_BAD_VALUE);
        CHECK(fw_kin_workspace(&b, special[3]) == FW_KIN_BAD_VALUE);
    }
    fw_kin_cfg_t inverted = k;
    inverted.q_min_rad_q28[1] = FW_PI_Q28;
    inverted.q_max_rad_q28[1] = -FW_PI_Q28;
    CHECK(fw_kin_cfg_check(&inverted) == FW_KIN_BAD_VALUE);
    /* the largest supported model */
    fw_kin_cfg_t big = k;
    big.l_m_q24[0] = -8 * FW_Q24_ONE;
    big.l_m_q24[1] = 8 * FW_Q24_ONE;
    big.l_m_q24[2] = 8 * FW_Q24_ONE;
    for (int a = 0; a < N_EDGE; a++) {
        const int32_t pos[3] = {edge_i32[a], edge_i32[N_EDGE - 1 - a], edge_i32[a]};
        fw_kin_solutions_t s;
        (void)fw_kin_ik(&big, pos, edge_i32[a], &s);
        int32_t p[3];
        fw_kin_fk(&big, pos, p);
    }
    fw_kin_dh_row_t dh[FW_KIN_DH_ROWS];
    fw_kin_dh_table(&k, dh);
    int32_t R[3][3], p[3];
    const int32_t q[3] = {INT32_MAX, INT32_MIN, INT32_MAX};
    for (unsigned n = 0; n <= FW_KIN_NJ; n++) {
        fw_kin_dh_chain(dh, n, q, R, p);
        fw_kin_dh_chain(dh, n, q, NULL, p);
    }
}

/* ---- fixed point -------------------------------------------------------- */

static void test_fixed_edges(void)
{
    for (int a = 0; a < N_EDGE; a++) {
        int32_t s, c;
        fw_sincos_q30(edge_i32[a], &s, &c);
        CHECK(s >= -FW_Q30_ONE && s <= FW_Q30_ONE && c >= -FW_Q30_ONE && c <= FW_Q30_ONE);
        (void)fw_sin_q30(edge_i32[a]);
        (void)fw_cos_q30(edge_i32[a]);
        const int32_t w = fw_wrap_pi_q28((int64_t)edge_i32[a] * 3);
        CHECK(w > -FW_PI_Q28 && w <= FW_PI_Q28);
        CHECK(fw_wrap_pi_q28(INT64_MAX / 4) <= FW_PI_Q28 && fw_wrap_pi_q28(INT64_MIN / 4) > -FW_PI_Q28);
        const int32_t ac = fw_acos_q28(edge_i32[a]);
        CHECK(ac >= 0 && ac <= FW_PI_Q28 + 4);
        for (int b = 0; b < N_EDGE; b++) {
            const int32_t t = fw_atan2_q28(edge_i32[a], edge_i32[b]);
            CHECK(t >= -FW_PI_Q28 - 4 && t <= FW_PI_Q28 + 4);
            (void)fw_atan2_i64_q28((int64_t)edge_i32[a] * ((int64_t)1 << 31) + 1, (int64_t)edge_i32[b] * 3);
            (void)fw_atan2_i64_q28(INT64_MIN, (int64_t)edge_i32[b]);
            (void)fw_atan2_i64_q28(INT64_MIN + 1, INT64_MAX);
            (void)fw_atan2_i64_q28(INT64_MAX, INT64_MIN + 1);
            (void)fw_sat_i32((int64_t)edge_i32[a] * edge_i32[b]);
            (void)fw_add_sat_i32(edge_i32[a], edge_i32[b]);
            (void)fw_sub_sat_i32(edge_i32[a], edge_i32[b]);
            for (unsigned fb = 1; fb <= 62u; fb += 15u) {
                (void)fw_mul_sat_q(edge_i32[a], edge_i32[b], fb);
                (void)fw_rshift_round_i64((int64_t)edge_i32[a] * edge_i32[b], fb);
            }
            if (edge_i32[b] > 0) {
                CHECK(fw_div_q30_i64((int64_t)edge_i32[a] * 4, edge_i32[b]) <= (int64_t)4 << 30);
                CHECK(fw_div_q30_i64(INT64_MIN, edge_i32[b]) >= -((int64_t)4 << 30));
            }
        }
    }
    CHECK(fw_sqrt_u64(0) == 0u && fw_sqrt_u64(1) == 1u && fw_sqrt_u64(UINT64_MAX) == UINT32_MAX);
    CHECK(fw_div_q30_i64(1, 0) == 0 && fw_div_q30_i64(INT64_MAX, -1) == 0);
    for (unsigned s = 0; s < 64u; s++) {
        const uint64_t x = (uint64_t)1 << s;
        const uint64_t r = fw_sqrt_u64(x);
        CHECK(r * r <= x + r && (r + 1u) * (r + 1u) > x - r); /* round to nearest */
        (void)fw_sqrt_u64(x - 1u);
    }
}

/* ---- fw_pid_step -------------------------------------------------------- */

static void test_pid_extremes(void)
{
    static const int32_t gains[] = {0, 1, 65536, FW_GAIN_MAX_Q16 / 2, FW_GAIN_MAX_Q16};
    static const int32_t efforts[] = {1, 65536, FZ_Q(3000.0, 16), FZ_Q(30000.0, 16), INT32_MAX};
    static const uint32_t rates[] = {1, 10, 1000, 20000, 1000000};
    static const int32_t alphas[] = {1, 655, 65535, 65536};
    for (unsigned g = 0; g < sizeof gains / sizeof gains[0]; g++) {
        for (unsigned e = 0; e < sizeof efforts / sizeof efforts[0]; e++) {
            for (unsigned rr = 0; rr < sizeof rates / sizeof rates[0]; rr++) {
                for (unsigned al = 0; al < sizeof alphas / sizeof alphas[0]; al++) {
                    for (int dm = 0; dm < 2; dm++) {
                        const fw_pid_cfg_t cfg = {
                            .p_q16 = gains[g], .i_q16 = gains[(g + 1u) % 5u],
                            .d_q16 = gains[(g + 2u) % 5u], .i_clamp_nm_q16 = efforts[e],
                            .effort_nm_q16 = efforts[e], .d_alpha_q16 = alphas[al],
                            .d_on_measurement = dm != 0,
                        };
                        fw_pid_state_t st;
                        fw_pid_reset(&st);
                        for (int k = 0; k < 2 * N_EDGE; k++) {
                            const int32_t sp = edge_i32[k % N_EDGE];
                            const int32_t pos = edge_i32[(k * 7 + 3) % N_EDGE];
                            const int32_t ff = edge_i32[(k * 3 + 1) % N_EDGE];
                            const int32_t tau = fw_pid_step(&cfg, &st, sp, pos, ff, rates[rr]);
                            CHECK(tau >= -cfg.effort_nm_q16 && tau <= cfg.effort_nm_q16);
                        }
                    }
                }
            }
        }
    }
    CHECK(fw_pid_alpha_q16(0, 1000) == 65536 && fw_pid_alpha_q16(5, 0) == 65536);
    CHECK(fw_pid_alpha_q16(UINT32_MAX, 1) > 0 && fw_pid_alpha_q16(1, UINT32_MAX) >= 0);
}

/* ---- fw_traj_* and fw_grav_torque ---------------------------------------- */

static void test_traj_and_grav_extremes(void)
{
    static const uint32_t ticks[] = {0, 1, 2, 3, 1000, 0x7FFFFFFFu, UINT32_MAX};
    for (int a = 0; a < N_EDGE; a++) {
        const int32_t q0[3] = {edge_i32[a], edge_i32[N_EDGE - 1 - a], 0};
        const int32_t q1[3] = {edge_i32[N_EDGE - 1 - a], edge_i32[a], INT32_MIN};
        for (unsigned v = 0; v < 5u; v++) {
            static const int32_t vmax[5] = {INT32_MIN, 0, 1, 65536, INT32_MAX};
            const uint32_t n = fw_traj_ticks_for(q0, q1, vmax[v], vmax[v], 7, 1000000);
            CHECK(n >= 7u);
            (void)fw_traj_ticks_for(q0, q1, vmax[v], 1, UINT32_MAX, 1);
        }
        for (unsigned t = 0; t < sizeof ticks / sizeof ticks[0]; t++) {
            fw_traj_t tr;
            fw_traj_start(&tr, q0, q1, ticks[t]);
            int32_t q[3];
            for (int k = 0; k < 5; k++) {
                const bool moving = fw_traj_sample(&tr, q);
                for (int j = 0; j < 3; j++) {
                    const int32_t lo = q0[j] < q1[j] ? q0[j] : q1[j];
                    const int32_t hi = q0[j] < q1[j] ? q1[j] : q0[j];
                    CHECK(q[j] >= lo && q[j] <= hi);
                }
                CHECK(moving || (q[0] == q1[0] && q[1] == q1[1] && q[2] == q1[2]));
            }
            tr.elapsed = ticks[t] > 0u ? ticks[t] - 1u : 0u;  /* the last sample */
            (void)fw_traj_sample(&tr, q);
        }
        fw_ctrl_cfg_t c;
        cfg_default(&c, false, 1);
        fw_grav_cfg_t g = c.params.grav;
        int32_t tau[3];
        fw_grav_torque(&g, &c.kin, q0, tau);
        g.m_ee_kg_q16 = (int32_t)200 << 16;              /* the largest payload */
        for (int j = 0; j < 3; j++) {
            g.m_link_kg_q16[j] = (int32_t)100 << 16;
        }
        g.m_casing_kg_q16 = (int32_t)100 << 16;
        c.kin.l_m_q24[1] = c.kin.l_m_q24[2] = 8 * FW_Q24_ONE;
        fw_grav_torque(&g, &c.kin, q1, tau);
        CHECK(tau[0] == 0);
    }
}

/* ---- configuration, misuse, the outbox ---------------------------------- */

static bool has_problem(const fw_cfg_problem_t *p, unsigned n, const char *field, int joint)
{
    for (unsigned k = 0; k < n; k++) {
        if (strcmp(p[k].field, field) == 0 && p[k].joint == joint && p[k].reason[0] != '\0') {
            return true;
        }
    }
    return false;
}

static void test_cfg_default_and_check(void)
{
    fw_ctrl_cfg_t cfg;
    fw_ctrl_cfg_default(&cfg);
    fw_cfg_problem_t p[8];
    CHECK(fw_ctrl_cfg_check(&cfg, p, 8) == 0u);
    /* the stack's configuration: every watchdog on */
    CHECK(cfg.encoder_jump_rad_q28 > 0 && cfg.following_error_ms > 0 && cfg.saturation_ms > 0 &&
          cfg.host_timeout_ms > 0 && cfg.joint_limit_margin_rad_q28 > 0);
    fw_ctrl_cfg_t bad = cfg;
    bad.rate_hz = 0;                                   /* would divide by zero */
    unsigned n = fw_ctrl_cfg_check(&bad, p, 8);
    CHECK(n >= 1u && has_problem(p, n < 8u ? n : 8u, "rate_hz", -1));
    bad = cfg;
    bad.status_hz = 0;
    n = fw_ctrl_cfg_check(&bad, p, 8);
    CHECK(n == 1u && has_problem(p, 1, "status_hz", -1));
    bad = cfg;
    bad.rate_hz = 100;
    bad.status_hz = 101;
    CHECK(fw_ctrl_cfg_check(&bad, p, 8) == 1u && has_problem(p, 1, "status_hz", -1) &&
          strcmp(p[0].reason, "above rate_hz") == 0);
    bad = cfg;
    bad.params.pid[1].p_q16 = FW_GAIN_MAX_Q16 + 1;     /* a boot gain: PARAM_SET's range */
    CHECK(fw_ctrl_cfg_check(&bad, p, 8) == 1u && has_problem(p, 1, "p", 1));
    bad = cfg;
    bad.params.pid[2].i_clamp_nm_q16 = bad.params.pid[2].effort_nm_q16 + 1;
    CHECK(fw_ctrl_cfg_check(&bad, p, 8) == 1u && has_problem(p, 1, "i_clamp", 2));
    bad = cfg;
    bad.kin.q_min_rad_q28[2] = bad.kin.q_max_rad_q28[2] + 1;
    CHECK(fw_ctrl_cfg_check(&bad, p, 8) == 1u && has_problem(p, 1, "joint_min", 2));
    bad = cfg;
    bad.kin.l_m_q24[1] = 0;
    CHECK(fw_ctrl_cfg_check(&bad, p, 8) == 1u && has_problem(p, 1, "links", 1));
    /* a reason for each rejected field, all counted even beyond max */
    bad = cfg;
    bad.rate_hz = 0;
    bad.settle_ticks = 0;
    bad.encoder_stale_limit = 0;
    n = fw_ctrl_cfg_check(&bad, p, 1);
    CHECK(n == 4u);   /* rate_hz, settle_ticks, encoder_stale; status_hz above rate_hz */
    /* the nano-SI setter refuses out of range and leaves the field alone */
    bad = cfg;
    CHECK(!fw_cfg_field_set(&bad, FW_CFG_F_RATE_HZ, 0, 0) && bad.rate_hz == cfg.rate_hz);
    CHECK(fw_cfg_field_set(&bad, FW_CFG_F_RATE_HZ, 0, 500000000000LL) && bad.rate_hz == 500u);
    CHECK(!fw_cfg_field_set(&bad, FW_CFG_F_COUNT, 0, 0) && !fw_cfg_field_set(&bad, FW_CFG_F_LINKS, 3, 0));
    CHECK(fw_cfg_field_get(&cfg, FW_CFG_F_STATUS_HZ, 0) == 10000000000LL);
    CHECK(fw_nano_to_q(INT64_MAX, 30, 9) == INT64_MAX && fw_nano_to_q(INT64_MIN, 30, 9) == INT64_MIN);
    CHECK(fw_q_to_nano(INT64_MIN, 0, 0) == INT64_MIN && fw_nano_to_q(-1500000000LL, 1, 0) == -3);

    /* misuse is FW_ASSERT: a controller on a refused configuration */
    static fw_ctrl_t c;
    bad = cfg;
    bad.rate_hz = 0;
    g_assert_what = NULL;
    g_assert_armed = true;
    if (setjmp(g_assert_jump) == 0) {
        fw_ctrl_init(&bad, &c);
        CHECK(!"fw_ctrl_init accepted rate_hz 0");
    }
    CHECK(!g_assert_armed && g_assert_what != NULL);
    fw_ctrl_init(&cfg, &c);
    fw_outbox_t out;
    memset(&out, 0, sizeof out);
    g_assert_what = NULL;
    g_assert_armed = true;
    if (setjmp(g_assert_jump) == 0) {
        fw_ctrl_on_frame(&cfg, &c, NULL, &out);
        CHECK(!"fw_ctrl_on_frame accepted a NULL frame");
    }
    CHECK(!g_assert_armed && g_assert_what != NULL);
    g_assert_armed = false;
}

static void test_outbox_overflow_counted(void)
{
    rig_t r;
    rig_up(&r, true);
    CHECK(command(&r, FW_CMD_ENABLE) == 0);
    /* a port that did not drain its outbox: the torque answer (and the
     * trace of this step) do not fit */
    const struct arm_encoder_feedback_t m = {.enc_tick = 1, .enc_q0 = 0, .enc_q1 = 39322,
                                             .enc_q2 = -78643};
    fw_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = ARM_ENCODER_FEEDBACK_FRAME_ID | node_id(&r);
    f.len = 8;
    CHECK(arm_encoder_feedback_pack(f.data, &m, sizeof f.data) == 8);
    memset(&r.out, 0, sizeof r.out);
    r.out.count = FW_OUTBOX_MAX;
    const uint32_t before = r.c.cnt.outbox_overflow, steps = r.c.steps;
    fw_ctrl_on_frame(&r.cfg, &r.c, &f, &r.out);
    CHECK(r.out.count == FW_OUTBOX_MAX && r.c.cnt.outbox_overflow >= before + 1u);
    CHECK(r.c.steps == steps + 1u);  /* the step ran: only its frames were lost */
    /* the port's reports */
    fw_ctrl_count_send_error(&r.c);
    fw_ctrl_count_deadline_miss(&r.c);
    CHECK(r.c.cnt.send_errors == 1u && r.c.cnt.deadline_misses == 1u);
}

int main(void)
{
    RUN(test_cfg_default_and_check);
    RUN(test_outbox_overflow_counted);
    RUN(test_ctrl_state_machine_realtime);
    RUN(test_ctrl_state_machine_lockstep);
    RUN(test_ctrl_malformed_frames);
    RUN(test_ctrl_goals);
    RUN(test_ctrl_joint_targets);
    RUN(test_ctrl_params);
    RUN(test_kin_edges);
    RUN(test_fixed_edges);
    RUN(test_pid_extremes);
    RUN(test_traj_and_grav_extremes);
    printf("1..%d\n# failed %d\n", g_tests, g_failed_tests);
    return g_failed_tests == 0 ? 0 : 1;
}
