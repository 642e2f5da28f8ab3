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
 * The frames are the test harness's (tests/harness), built before the timed calls,
 * which go to the core directly. A run that faults or refuses a goal fails
 * a TH_CHECK (the program aborts, nothing is printed on stdout).
 * Usage: bench_tick [steps per run] */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "arm.h"
#include "fw/ctrl.h"
#include "fw/ctrl_cfg.h"
#include "harness/check.h"
#include "harness/harness.h"

#define REPEATS 5

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static const double GOALS[][3] = {{1.2, 0.5, 1.4}, {0.8, -0.9, 0.7}, {1.5, 0.2, 1.9},
                                  {-0.6, 1.1, 1.2}};
#define NGOALS (sizeof GOALS / sizeof GOALS[0])

/* ENABLED at q = (0, 0.5, 0) rad: a pose the goals reach. */
static void boot(th_t *r, const fw_ctrl_cfg_t *cfg)
{
    th_boot(r, cfg, 0, 32768, 0);
    TH_CHECK(th_command(r, FW_CMD_ENABLE) == 0 && r->c.state == FW_STATE_ENABLED,
              "the firmware did not enable (state %d)", (int)r->c.state);
}

/* Encoder frames are packed ahead of each timed batch (packing is not the
 * firmware's cost), all at the set point of the batch's start. The batch is
 * short enough that the pose a new batch reports is a plausible step from the
 * last one for the encoder-jump watchdog (on, as armfw boots): ENC_BATCH ticks
 * at the motion's joint speed limit stay well under its threshold (both in
 * configs/rates.toml; tests/core/test_bench_drivers.py runs this). */
#define ENC_BATCH 16

static fw_can_frame_t goal_frame(const th_t *r, unsigned long g)
{
    const double *p = GOALS[g % NGOALS];
    return th_goal_frame(r, p[0], p[1], p[2], (uint8_t)(g + 1u), 0, false, 0);
}

static double time_steps(bool lockstep, long steps, uint8_t node)
{
    static th_t r;
    fw_ctrl_cfg_t cfg;
    th_cfg_default(&cfg, lockstep, node);   /* the configuration of configs/, as armfw boots */
    cfg.params.grav_comp = true;
    boot(&r, &cfg);
    double total = 0;
    long timed = 0;
    unsigned long g = 0;
    uint8_t tick = 1;
    while (timed < steps) {
        if (!r.c.goal_active) {   /* keep a move under way (not timed) */
            const fw_can_frame_t gf = goal_frame(&r, g++);
            th_feed(&r, &gf);
        }
        fw_can_frame_t batch[ENC_BATCH];
        for (int k = 0; k < ENC_BATCH; k++) {
            batch[k] = th_follow_frame(&r, tick);   /* set point of the step before */
            tick = th_enc_tick(tick + 1u);
        }
        const double t0 = now_ns();
        for (int k = 0; k < ENC_BATCH; k++) {
            r.out.count = 0;
            fw_ctrl_on_frame(&r.cfg, &r.c, &batch[k], &r.out);
            if (!lockstep) fw_ctrl_tick(&r.cfg, &r.c, &r.out);
        }
        total += now_ns() - t0;
        timed += ENC_BATCH;
        TH_CHECK(r.c.state == FW_STATE_ENABLED, "fault %d during the run", (int)r.c.fault);
    }
    return total / (double)timed;
}

static double time_goals(long goals, uint8_t node)
{
    static th_t r;
    fw_ctrl_cfg_t cfg;
    th_cfg_default(&cfg, true, node);
    boot(&r, &cfg);
    fw_can_frame_t gf[NGOALS];
    for (unsigned k = 0; k < NGOALS; k++) {
        gf[k] = goal_frame(&r, k);
    }
    const double t0 = now_ns();
    for (long k = 0; k < goals; k++) {
        r.out.count = 0;
        fw_ctrl_on_frame(&r.cfg, &r.c, &gf[(unsigned long)k % NGOALS], &r.out);
    }
    const double t = (now_ns() - t0) / (double)goals;
    TH_CHECK(r.c.cnt.frames_rejected == 0u, "%u goal frames rejected", r.c.cnt.frames_rejected);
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
