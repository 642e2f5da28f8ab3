#include "fw/pid.h"

static int64_t clamp64(int64_t v, int64_t lo, int64_t hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

void fw_pid_reset(fw_pid_state_t *st)
{
    st->i_term_nm_q44 = 0;
    st->prev_error_rad_q28 = 0;
    st->primed = false;
    st->saturated = false;
}

int32_t fw_pid_step(const fw_pid_cfg_t *cfg, fw_pid_state_t *st,
                    int32_t set_point_rad_q28, int32_t position_rad_q28,
                    uint32_t rate_hz)
{
    const int64_t error = (int64_t)set_point_rad_q28 - position_rad_q28; /* Q28 */
    const int64_t effort = cfg->effort_nm_q16;

    /* p*error: Q16*Q28 = Q44 */
    const int64_t p_term = (int64_t)cfg->p_q16 * error;

    /* d*(de/dt): de in Q28 times rate is Q28 rad/s; times d (Q16) is Q44 */
    /* de is clamped to 2^22 (15.6 rad/s at 1 kHz, far past saturation) so the
     * product stays inside int64 for any Q16 gain. */
    const int64_t de = st->primed ? clamp64(error - st->prev_error_rad_q28,
                                            -((int64_t)1 << 22), (int64_t)1 << 22) : 0;
    const int64_t d_term = (int64_t)cfg->d_q16 * (int64_t)rate_hz * de;

    /* Integrate unless the last output saturated in the direction of the
     * error (conditional integration: the anti-windup real drives use). */
    const int64_t di = (int64_t)cfg->i_q16 * error / (int64_t)rate_hz; /* Q44 */
    const bool winding = st->saturated && ((di > 0) == (st->i_term_nm_q44 + p_term > 0));
    if (!winding) {
        const int64_t lim = (int64_t)cfg->i_clamp_nm_q16 << 28;
        st->i_term_nm_q44 = clamp64(st->i_term_nm_q44 + di, -lim, lim);
    }

    const int64_t lim44 = effort << 28;
    const int64_t sum = clamp64(p_term, -lim44 * 4, lim44 * 4)
                      + clamp64(d_term, -lim44 * 4, lim44 * 4)
                      + st->i_term_nm_q44;
    const int64_t out = clamp64(sum, -lim44, lim44);
    st->saturated = out != sum;
    st->prev_error_rad_q28 = (int32_t)error;
    st->primed = true;
    /* Q44 -> Q16 with rounding */
    return (int32_t)((out + ((int64_t)1 << 27)) >> 28);
}
