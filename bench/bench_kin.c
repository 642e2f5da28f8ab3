/* bench_kin.c: ns per call of the kinematics, measured in C (no ctypes):
 * the fixed-point core (build/libfwcore.a) and the double-precision libm
 * build of the same algorithm (bench/kin_double.c, its own translation unit
 * so neither side is inlined into the loop). Prints one JSON object.
 * Usage: bench_kin [calls per measurement] */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fw/fixed.h"
#include "fw/kin.h"
#include "kin_double.h"

#define NPTS 1024
#define REPEATS 7

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static volatile int64_t sink;

/* inputs */
static int32_t qf[NPTS][3], pf[NPTS][3];
static double qd[NPTS][3], pd[NPTS][3];

#define BENCH(name, ...)                                           \
    do {                                                           \
        double best = 1e300;                                       \
        for (int rep = 0; rep < REPEATS; rep++) {                  \
            int64_t acc = 0;                                       \
            const double t0 = now_ns();                            \
            for (long it = 0; it < calls; it++) {                  \
                const int k = (int)(it & (NPTS - 1));              \
                __VA_ARGS__;                                           \
            }                                                      \
            const double t = (now_ns() - t0) / (double)calls;      \
            sink += acc;                                           \
            if (t < best) best = t;                                \
        }                                                          \
        printf("%s\"%s\": %.2f", first ? "" : ", ", name, best);   \
        first = 0;                                                 \
    } while (0)

int main(int argc, char **argv)
{
    const long calls = argc > 1 ? atol(argv[1]) : 1000000;
    fw_kin_cfg_t cfg;
    kd_cfg_t dcfg = { { 1, 1, 1 }, { -3.1415, -3.1415, -3.1415 }, { 3.1415, 3.1415, 3.1415 }, -10 };
    int first = 1;

    for (int i = 0; i < 3; i++) {
        cfg.l_m_q24[i] = FW_Q24_ONE;
        cfg.q_min_rad_q28[i] = (int32_t)lround(-3.1415 * FW_Q28_ONE);
        cfg.q_max_rad_q28[i] = (int32_t)lround(3.1415 * FW_Q28_ONE);
    }
    cfg.z_min_m_q24 = -10 * FW_Q24_ONE;
    srand(12345);
    for (int k = 0; k < NPTS; k++) {
        for (int j = 0; j < 3; j++) {
            qd[k][j] = ((double)rand() / RAND_MAX * 2 - 1) * 3.0;
            qf[k][j] = (int32_t)lround(qd[k][j] * FW_Q28_ONE);
        }
        kd_fk(&dcfg, qd[k], pd[k]); /* reachable targets */
        for (int j = 0; j < 3; j++) {
            pf[k][j] = (int32_t)lround(pd[k][j] * FW_Q24_ONE);
        }
    }

    printf("{");
    BENCH("fixed_fk", {
        int32_t p[3];
        fw_kin_fk(&cfg, qf[k], p);
        acc += p[0] ^ p[2];
    });
    BENCH("double_fk", {
        double p[3];
        kd_fk(&dcfg, qd[k], p);
        acc += (int64_t)(p[0] * 1e6) ^ (int64_t)(p[2] * 1e6);
    });
    BENCH("fixed_ik", {
        fw_kin_solutions_t s;
        acc += (int64_t)fw_kin_ik(&cfg, pf[k], 0, &s) + s.q_rad_q28[0][1] + s.q_rad_q28[3][2];
    });
    BENCH("double_ik", {
        double q[4][3];
        int w[4];
        acc += kd_ik(&dcfg, pd[k], 0.0, q, w) + (int64_t)(q[0][1] * 1e6) + (int64_t)(q[3][2] * 1e6);
    });
    BENCH("fixed_ik_select", {
        int32_t q[3];
        acc += (int64_t)fw_kin_ik_select(&cfg, pf[k], FW_KIN_BRANCH_NEAREST, qf[k], q) + q[1];
    });
    BENCH("fixed_jacobian", {
        int32_t J[3][3];
        fw_kin_jacobian(&cfg, qf[k], J);
        acc += J[0][0] ^ J[2][2];
    });
    BENCH("fixed_sincos", {
        int32_t s, c;
        fw_sincos_q30(qf[k][0], &s, &c);
        acc += s ^ c;
    });
    BENCH("double_sincos", {
        acc += (int64_t)(sin(qd[k][0]) * 1e9) ^ (int64_t)(cos(qd[k][0]) * 1e9);
    });
    BENCH("fixed_atan2", { acc += fw_atan2_q28(pf[k][1], pf[k][0]); });
    BENCH("double_atan2", { acc += (int64_t)(atan2(pd[k][1], pd[k][0]) * 1e9); });
    BENCH("fixed_sqrt", { acc += fw_sqrt_u64((uint64_t)(uint32_t)pf[k][0] * (uint32_t)pf[k][1]); });
    printf("}\n");
    return 0;
}
