/*
 * tests/csan/test_pid.c: fw_pid_step (fw/pid.h) over every combination of
 * extreme gains, effort limits, rates and filters, on edge set points,
 * positions and feed-forwards: the output stays within the effort limit.
 */
#include <stdint.h>

#include "fw/params.h"
#include "fw/pid.h"
#include "suite.h"

void test_pid_extremes(void)
{
    static const int32_t gains[] = {0, 1, 65536, FW_GAIN_MAX_Q16 / 2, FW_GAIN_MAX_Q16};
    static const int32_t efforts[] = {1, 65536, TH_Q(3000.0, 16), TH_Q(30000.0, 16), INT32_MAX};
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
                        for (int k = 0; k < 2 * CSAN_N_EDGE; k++) {
                            const int32_t sp = csan_edge_i32[k % CSAN_N_EDGE];
                            const int32_t pos = csan_edge_i32[(k * 7 + 3) % CSAN_N_EDGE];
                            const int32_t ff = csan_edge_i32[(k * 3 + 1) % CSAN_N_EDGE];
                            const int32_t tau = fw_pid_step(&cfg, &st, sp, pos, ff, rates[rr]);
                            TH_CHECK(tau >= -cfg.effort_nm_q16 && tau <= cfg.effort_nm_q16);
                        }
                    }
                }
            }
        }
    }
    TH_CHECK(fw_pid_alpha_q16(0, 1000) == 65536 && fw_pid_alpha_q16(5, 0) == 65536);
    TH_CHECK(fw_pid_alpha_q16(UINT32_MAX, 1) > 0 && fw_pid_alpha_q16(1, UINT32_MAX) >= 0);
}
