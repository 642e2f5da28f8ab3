/* bench_tick.c: ns per firmware control step and per Cartesian goal, timed in
 * C on the host build of the core (build/libfwcore.a, no ctypes, no port).
 * Prints one JSON object:
 *   step_ns      one real-time control tick with its encoder frame: the frame
 *                decoded (cantools C), then fw_ctrl_tick(): trajectory, three
 *                PIDs, gravity feed-forward, TORQUE_SETPOINT packed (and
 *                SETPOINT_TRACE every second tick); ENABLED, gravity
 *                compensation on, a joint-space move under way
 *   lockstep_ns  the same step as lockstep runs it: one ENCODER_FEEDBACK frame
 *                in, its answer out (fw_ctrl_on_frame)
 *   goal_ns      one CART_GOAL frame: IK (four solutions, limits), selection,
 *                workspace check and trajectory plan, answered by GOAL_STATUS
 * The arm "follows" perfectly: each encoder frame carries the last set point,
 * so no watchdog trips. Means over all timed calls, best of REPEATS runs.
 * Usage: bench_tick [steps per run] */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "arm.h"
#include "fw/ctrl.h"
#include "fw/ctrl_cfg.h"

#define REPEATS 5

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static fw_can_frame_t encoder_frame(const fw_ctrl_t *c, uint8_t tick, uint8_t node)
{
    struct arm_encoder_feedback_t m = {.enc_tick = (uint8_t)(tick & 0x7Fu)};
    /* Q28 rad set point -> the wire's Q16 */
    m.enc_q0 = c->q_sp_rad_q28[0] / 4096;
    m.enc_q1 = c->q_sp_rad_q28[1] / 4096;
    m.enc_q2 = c->q_sp_rad_q28[2] / 4096;
    fw_can_frame_t f = {.id = ARM_ENCODER_FEEDBACK_FRAME_ID | node, .len = 8};
    arm_encoder_feedback_pack(f.data, &m, sizeof f.data);
    return f;
}

static fw_can_frame_t goal_frame(double x, double y, double z, uint8_t id, uint8_t node)
{
    struct arm_cart_goal_t m = {.goal_x = (int16_t)(x * 1e4), .goal_y = (int16_t)(y * 1e4),
                                .goal_z = (int16_t)(z * 1e4), .goal_id = id};
    fw_can_frame_t f = {.id = ARM_CART_GOAL_FRAME_ID | node, .len = 8};
    arm_cart_goal_pack(f.data, &m, sizeof f.data);
    return f;
}

static const double GOALS[][3] = {{1.2, 0.5, 1.4}, {0.8, -0.9, 0.7}, {1.5, 0.2, 1.9},
                                  {-0.6, 1.1, 1.2}};
#define NGOALS (sizeof GOALS / sizeof GOALS[0])

static void boot(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, uint8_t node)
{
    fw_outbox_t out = {.count = 0};
    fw_ctrl_init(cfg, c);
    c->q_sp_rad_q28[1] = 1 << 27;   /* start at q = (0, 0.5, 0): a pose the goals reach */
    fw_can_frame_t e = encoder_frame(c, 0, node);
    fw_ctrl_on_frame(cfg, c, &e, &out);
    struct arm_command_t cmd = {.cmd_code = 1, .cmd_seq = 1};   /* ENABLE */
    fw_can_frame_t f = {.id = ARM_COMMAND_FRAME_ID | node, .len = 2};
    arm_command_pack(f.data, &cmd, sizeof f.data);
    fw_ctrl_on_frame(cfg, c, &f, &out);
}

/* Encoder frames are packed ahead of each timed batch (packing is not the
 * firmware's cost), all at the set point of the batch's start. The batch is
 * short enough that the pose a new batch reports is a plausible step from the
 * last one for the encoder-jump watchdog (on, as armfw boots): ENC_BATCH ticks
 * at the motion's joint speed limit stay well under its threshold (both in
 * configs/rates.toml; tests/bench/test_bench_drivers.py runs this). */
#define ENC_BATCH 16

static double time_steps(bool lockstep, long steps, uint8_t node)
{
    static fw_ctrl_t c;
    fw_ctrl_cfg_t cfg;
    fw_ctrl_cfg_default(&cfg);   /* the configuration of configs/, as armfw boots */
    cfg.lockstep = lockstep;
    cfg.node_id = node;
    cfg.params.grav_comp = true;
    boot(&cfg, &c, node);
    if (c.state != FW_STATE_ENABLED) {
        fprintf(stderr, "bench_tick: the firmware did not enable (state %d)\n", (int)c.state);
        exit(1);
    }
    fw_outbox_t out = {.count = 0};
    double total = 0;
    long timed = 0;
    unsigned long g = 0;
    uint8_t tick = 1;
    while (timed < steps) {
        if (!c.goal_active) {   /* keep a move under way (not timed) */
            fw_can_frame_t gf = goal_frame(GOALS[g % NGOALS][0], GOALS[g % NGOALS][1],
                                           GOALS[g % NGOALS][2], (uint8_t)(g + 1), node);
            g++;
            fw_ctrl_on_frame(&cfg, &c, &gf, &out);
            out.count = 0;
        }
        fw_can_frame_t batch[ENC_BATCH];
        for (int k = 0; k < ENC_BATCH; k++) {
            batch[k] = encoder_frame(&c, tick, node);   /* set point of the step before */
            tick = (uint8_t)((tick + 1u) & 0x7Fu);
        }
        const double t0 = now_ns();
        for (int k = 0; k < ENC_BATCH; k++) {
            fw_ctrl_on_frame(&cfg, &c, &batch[k], &out);
            if (!lockstep) fw_ctrl_tick(&cfg, &c, &out);
            out.count = 0;
        }
        total += now_ns() - t0;
        timed += ENC_BATCH;
        if (c.state != FW_STATE_ENABLED) {
            fprintf(stderr, "bench_tick: fault %d during the run\n", (int)c.fault);
            exit(1);
        }
    }
    return total / (double)timed;
}

static double time_goals(long goals, uint8_t node)
{
    static fw_ctrl_t c;
    fw_ctrl_cfg_t cfg;
    fw_ctrl_cfg_default(&cfg);
    cfg.lockstep = true;
    cfg.node_id = node;
    boot(&cfg, &c, node);
    fw_can_frame_t gf[NGOALS];
    for (unsigned k = 0; k < NGOALS; k++)
        gf[k] = goal_frame(GOALS[k][0], GOALS[k][1], GOALS[k][2], (uint8_t)(k + 1), node);
    fw_outbox_t out = {.count = 0};
    const double t0 = now_ns();
    for (long k = 0; k < goals; k++) {
        fw_ctrl_on_frame(&cfg, &c, &gf[(unsigned long)k % NGOALS], &out);
        out.count = 0;
    }
    const double t = (now_ns() - t0) / (double)goals;
    if (c.cnt.frames_rejected != 0u) {
        fprintf(stderr, "bench_tick: %u goal frames rejected\n", c.cnt.frames_rejected);
        exit(1);
    }
    return t;
}

int main(int argc, char **argv)
{
    const long steps = argc > 1 ? atol(argv[1]) : 200000;
    double best[3] = {1e300, 1e300, 1e300};
    for (int r = 0; r < REPEATS; r++) {
        double v[3] = {time_steps(false, steps, 1), time_steps(true, steps, 1),
                       time_goals(steps / 10, 1)};
        for (int k = 0; k < 3; k++) best[k] = v[k] < best[k] ? v[k] : best[k];
    }
    printf("{\"step_ns\": %.1f, \"lockstep_ns\": %.1f, \"goal_ns\": %.1f, \"steps\": %ld}\n",
           best[0], best[1], best[2], steps);
    return 0;
}
