#include "fw/pid.h"

static int64_t clamp64(int64_t v, int64_t lo, int64_t hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

void fw_pid_reset(fw_pid_state_t *st)
{
    st->i_term_nm_q44 = 0;
    st->prev_error_rad_q28 = 0;
    st->prev_position_rad_q28 = 0;
    st->d_filt_rad_q44 = 0;
    st->primed = false;
    st->saturated = false;
}

int32_t fw_pid_alpha_q16(uint32_t cutoff_hz, uint32_t rate_hz)
{
    if (cutoff_hz == 0 || rate_hz == 0) {
        return 65536;
    }
    /* w = 2*pi*fc/rate in Q16; 2*pi in Q16 = 411775. A cut-off above the
     * rate filters nothing anyway: clamped there, so w << 16 stays in range. */
    const int64_t fc = cutoff_hz > rate_hz ? rate_hz : cutoff_hz;
    const int64_t w = (int64_t)411775 * fc / rate_hz;
    return (int32_t)((w << 16) / (65536 + w));
}

int32_t fw_pid_step(const fw_pid_cfg_t *cfg, fw_pid_state_t *st,
                    int32_t set_point_rad_q28, int32_t position_rad_q28,
                    int32_t ff_nm_q16, uint32_t rate_hz)
{
    /* Errors beyond 4 rad saturate any sane gain anyway; the clamp keeps the
     * Q16 x Q28 products below inside int64 for every Q16 gain. */
    const int64_t error = clamp64((int64_t)set_point_rad_q28 - position_rad_q28,
                                  -((int64_t)1 << 30), (int64_t)1 << 30); /* Q28 */
    const int64_t effort = cfg->effort_nm_q16;

    /* p*error: Q16*Q28 = Q44 */
    const int64_t p_term = (int64_t)cfg->p_q16 * error;

    /* Per-tick change of the error (or of -position), low-pass filtered.
     * The raw change is clamped to 1 rad per tick so that the filter's
     * products stay inside int64. */
    int64_t de = 0;
    if (st->primed) {
        de = cfg->d_on_measurement
            ? -((int64_t)position_rad_q28 - st->prev_position_rad_q28)
            : error - st->prev_error_rad_q28;
        de = clamp64(de, -((int64_t)1 << 28), (int64_t)1 << 28);
    }
    const int64_t alpha = cfg->d_alpha_q16 > 0 ? cfg->d_alpha_q16 : 65536;
    st->d_filt_rad_q44 += (alpha * (de * 65536 - st->d_filt_rad_q44)) >> 16;
    /* d * (de/dt) = d * rate * (filtered change per tick). The filter state is
     * Q36 per tick (after >> 8); the product is split into its Q28 part and
     * the 8 bits below, so that it is exact and stays inside int64. The clamp
     * on the change only acts past 2^18 N*m, far beyond any effort limit. */
    const int64_t lim44 = effort << 28;
    const int64_t d_rate = (int64_t)cfg->d_q16 * (int64_t)rate_hz;  /* Q16 N*m/rad per tick */
    const int64_t df36 = st->d_filt_rad_q44 >> 8;
    const int64_t max_df28 = d_rate > 0 ? ((int64_t)1 << 62) / d_rate : 0;
    const int64_t df28 = df36 >> 8;
    int64_t d_term;
    if (df28 > max_df28 || df28 < -max_df28) {
        d_term = df28 > 0 ? lim44 * 4 : -lim44 * 4;
    } else {
        d_term = df28 * d_rate + (((df36 & 0xFF) * d_rate) >> 8);        /* Q44 */
        d_term = clamp64(d_term, -lim44 * 4, lim44 * 4);
    }

    /* Integrate unless the last output saturated in the direction of the
     * error (conditional integration: the anti-windup real drives use). */
    const int64_t di = (int64_t)cfg->i_q16 * error / (int64_t)rate_hz; /* Q44 */
    const bool winding = st->saturated && ((di > 0) == (st->i_term_nm_q44 + p_term > 0));
    if (!winding) {
        const int64_t lim = (int64_t)cfg->i_clamp_nm_q16 << 28;
        st->i_term_nm_q44 = clamp64(st->i_term_nm_q44 + di, -lim, lim);
    }

    const int64_t sum = clamp64(p_term, -lim44 * 4, lim44 * 4)
                      + d_term
                      + st->i_term_nm_q44 + (int64_t)ff_nm_q16 * ((int64_t)1 << 28);
    const int64_t out = clamp64(sum, -lim44, lim44);
    st->saturated = out != sum;
    st->prev_error_rad_q28 = (int32_t)error;
    st->prev_position_rad_q28 = position_rad_q28;
    st->primed = true;
    /* Q44 -> Q16 with rounding */
    return (int32_t)((out + ((int64_t)1 << 27)) >> 28);
}
