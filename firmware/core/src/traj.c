#include "fw/traj.h"

#include <stdint.h>

#include "fw/fixed.h"

#define Q30 ((int64_t)1 << 30)

static int64_t abs64(int64_t v) { return v < 0 ? -v : v; }

uint32_t fw_traj_ticks_for(const int32_t q_start_rad_q28[3],
                           const int32_t q_end_rad_q28[3],
                           int32_t v_max_rad_s_q16, int32_t a_max_rad_s2_q16,
                           uint32_t min_ticks, uint32_t rate_hz)
{
    int64_t dq_max = 0;
    for (int j = 0; j < 3; j++) {
        const int64_t dq = abs64((int64_t)q_end_rad_q28[j] - q_start_rad_q28[j]);
        if (dq > dq_max) {
            dq_max = dq;
        }
    }
    /* T = 1.875 dq / v  [s]; ticks = T * rate. dq Q28, v Q16 -> dq/v is Q12. */
    const int64_t v = v_max_rad_s_q16 > 0 ? v_max_rad_s_q16 : 1;
    int64_t ticks = (dq_max * 15 * (int64_t)rate_hz / 8 / v + ((int64_t)1 << 11)) >> 12;
    if (a_max_rad_s2_q16 > 0) {
        /* T^2 = 5.7735 dq / a in Q32 s^2 (dq Q28 << 20 / a Q16), T in Q16 s */
        const int64_t ratio = (dq_max << 20) / a_max_rad_s2_q16;
        const int64_t t2_q32 = ratio > INT64_MAX / 5913 ? INT64_MAX : ratio * 5913 / 1024;
        const int64_t t_ticks = ((int64_t)fw_sqrt_u64((uint64_t)t2_q32) * (int64_t)rate_hz
                                 + ((int64_t)1 << 15)) >> 16;
        if (t_ticks > ticks) {
            ticks = t_ticks;
        }
    }
    return ticks > (int64_t)min_ticks ? (uint32_t)(ticks > 0x7fffffff ? 0x7fffffff : ticks)
                                      : min_ticks;
}

void fw_traj_start(fw_traj_t *t, const int32_t q_start_rad_q28[3],
                   const int32_t q_end_rad_q28[3], uint32_t ticks)
{
    for (int j = 0; j < 3; j++) {
        t->q_start_rad_q28[j] = q_start_rad_q28[j];
        t->q_end_rad_q28[j] = q_end_rad_q28[j];
    }
    t->ticks = ticks;
    t->elapsed = 0;
}

bool fw_traj_sample(fw_traj_t *t, int32_t q_out_rad_q28[3])
{
    if (t->elapsed < t->ticks) {
        t->elapsed++;
    }
    if (t->ticks == 0 || t->elapsed >= t->ticks) {
        for (int j = 0; j < 3; j++) {
            q_out_rad_q28[j] = t->q_end_rad_q28[j];
        }
        return false;
    }
    const int64_t tau = ((int64_t)t->elapsed << 30) / t->ticks;  /* Q30, 0..1 */
    const int64_t tau2 = (tau * tau) >> 30;
    const int64_t tau3 = (tau2 * tau) >> 30;
    /* s = tau^3 (10 - 15 tau + 6 tau^2) */
    const int64_t poly = 10 * Q30 - 15 * tau + 6 * tau2;
    const int64_t s = (tau3 * poly) >> 30;                       /* Q30 */
    for (int j = 0; j < 3; j++) {
        const int64_t dq = (int64_t)t->q_end_rad_q28[j] - t->q_start_rad_q28[j];
        q_out_rad_q28[j] = (int32_t)(t->q_start_rad_q28[j] + ((dq * s) >> 30));
    }
    return true;
}
