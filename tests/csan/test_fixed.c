/*
 * tests/csan/test_fixed.c: the fixed-point arithmetic (fw/fixed.h) on int32
 * and int64 edges: trigonometry in range, wrapping, saturation, shifts,
 * division, square roots rounded to nearest.
 */
#include <stdint.h>

#include "fw/fixed.h"
#include "suite.h"

void test_fixed_edges(void)
{
    for (int a = 0; a < CSAN_N_EDGE; a++) {
        int32_t s, c;
        fw_sincos_q30(csan_edge_i32[a], &s, &c);
        TH_CHECK(s >= -FW_Q30_ONE && s <= FW_Q30_ONE && c >= -FW_Q30_ONE && c <= FW_Q30_ONE);
        (void)fw_sin_q30(csan_edge_i32[a]);
        (void)fw_cos_q30(csan_edge_i32[a]);
        const int32_t w = fw_wrap_pi_q28((int64_t)csan_edge_i32[a] * 3);
        TH_CHECK(w > -FW_PI_Q28 && w <= FW_PI_Q28);
        TH_CHECK(fw_wrap_pi_q28(INT64_MAX / 4) <= FW_PI_Q28 &&
                  fw_wrap_pi_q28(INT64_MIN / 4) > -FW_PI_Q28);
        const int32_t ac = fw_acos_q28(csan_edge_i32[a]);
        TH_CHECK(ac >= 0 && ac <= FW_PI_Q28 + 4);
        for (int b = 0; b < CSAN_N_EDGE; b++) {
            const int32_t t = fw_atan2_q28(csan_edge_i32[a], csan_edge_i32[b]);
            TH_CHECK(t >= -FW_PI_Q28 - 4 && t <= FW_PI_Q28 + 4);
            (void)fw_atan2_i64_q28((int64_t)csan_edge_i32[a] * ((int64_t)1 << 31) + 1,
                                   (int64_t)csan_edge_i32[b] * 3);
            (void)fw_atan2_i64_q28(INT64_MIN, (int64_t)csan_edge_i32[b]);
            (void)fw_atan2_i64_q28(INT64_MIN + 1, INT64_MAX);
            (void)fw_atan2_i64_q28(INT64_MAX, INT64_MIN + 1);
            (void)fw_sat_i32((int64_t)csan_edge_i32[a] * csan_edge_i32[b]);
            (void)fw_add_sat_i32(csan_edge_i32[a], csan_edge_i32[b]);
            (void)fw_sub_sat_i32(csan_edge_i32[a], csan_edge_i32[b]);
            for (unsigned fb = 1; fb <= 62u; fb += 15u) {
                (void)fw_mul_sat_q(csan_edge_i32[a], csan_edge_i32[b], fb);
                (void)fw_rshift_round_i64((int64_t)csan_edge_i32[a] * csan_edge_i32[b], fb);
            }
            if (csan_edge_i32[b] > 0) {
                TH_CHECK(fw_div_q30_i64((int64_t)csan_edge_i32[a] * 4, csan_edge_i32[b]) <=
                          (int64_t)4 << 30);
                TH_CHECK(fw_div_q30_i64(INT64_MIN, csan_edge_i32[b]) >= -((int64_t)4 << 30));
            }
        }
    }
    TH_CHECK(fw_sqrt_u64(0) == 0u && fw_sqrt_u64(1) == 1u &&
              fw_sqrt_u64(UINT64_MAX) == UINT32_MAX);
    TH_CHECK(fw_div_q30_i64(1, 0) == 0 && fw_div_q30_i64(INT64_MAX, -1) == 0);
    for (unsigned s = 0; s < 64u; s++) {
        const uint64_t x = (uint64_t)1 << s;
        const uint64_t r = fw_sqrt_u64(x);
        TH_CHECK(r * r <= x + r && (r + 1u) * (r + 1u) > x - r); /* round to nearest */
        (void)fw_sqrt_u64(x - 1u);
    }
}
