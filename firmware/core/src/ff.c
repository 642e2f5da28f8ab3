#include "fw/ff.h"

#include "fw/fixed.h"

/* Q16 x Q16 -> Q16 (arithmetic shift of a signed product, as elsewhere in the core) */
static int64_t mul16(int64_t a, int64_t b) { return (a * b) >> 16; }

/* The reference is clamped to +-64 rad/s and +-4096 rad/s^2 (far beyond any
 * move of this arm): with masses up to 200 kg and links up to 10 m every
 * product below then stays inside int64, whatever a caller passes. */
#define FF_QD_MAX_Q16  ((int64_t)64 << 16)
#define FF_QDD_MAX_Q16 ((int64_t)4096 << 16)
static int64_t clamp_qd(int32_t v)
{
    return v > FF_QD_MAX_Q16 ? FF_QD_MAX_Q16 : (v < -FF_QD_MAX_Q16 ? -FF_QD_MAX_Q16 : v);
}
static int64_t clamp_qdd(int32_t v)
{
    return v > FF_QDD_MAX_Q16 ? FF_QDD_MAX_Q16 : (v < -FF_QDD_MAX_Q16 ? -FF_QDD_MAX_Q16 : v);
}

/* The quintic's shape derivatives are kept in Q24 (not Q30) so that a full
 * joint range times the acceleration shape (peak 5.77) stays inside int64. */
void fw_ff_reference_traj(const fw_traj_t *t, uint32_t rate_hz,
                          int32_t qd_rad_s_q16[3], int32_t qdd_rad_s2_q16[3])
{
    for (int j = 0; j < 3; j++) {
        qd_rad_s_q16[j] = 0;
        qdd_rad_s2_q16[j] = 0;
    }
    if (t->ticks == 0 || t->elapsed >= t->ticks || rate_hz == 0) {
        return;     /* no move, or its end: zero velocity and acceleration there */
    }
    const int64_t one = (int64_t)1 << 30;
    const int64_t tau = ((int64_t)t->elapsed << 30) / t->ticks;          /* Q30 */
    const int64_t tu = (tau * (one - tau)) >> 30;                        /* tau (1 - tau) */
    const int64_t ds_q24 = (30 * ((tu * tu) >> 30)) >> 6;                /* ds/dtau */
    const int64_t dds_q24 = (60 * ((tu * (one - 2 * tau)) >> 30)) >> 6;  /* d2s/dtau2 */
    const int64_t rate = rate_hz, ticks = t->ticks;
    for (int j = 0; j < 3; j++) {
        const int64_t dq = (int64_t)t->q_end_rad_q28[j] - t->q_start_rad_q28[j];   /* Q28 */
        /* qd = dq s'(tau) / T and qdd = dq s''(tau) / T^2, T = ticks / rate */
        const int64_t v_q28 = ((dq * ds_q24) >> 24) * rate / ticks;
        const int64_t a_q28 = ((dq * dds_q24) >> 24) * rate / ticks * rate / ticks;
        qd_rad_s_q16[j] = fw_sat_i32(v_q28 >> 12);
        qdd_rad_s2_q16[j] = fw_sat_i32(a_q28 >> 12);
    }
}

void fw_ff_diff_reset(fw_ff_diff_t *st)
{
    st->valid = 0;
}

void fw_ff_reference_diff(fw_ff_diff_t *st, const int32_t q_rad_q28[3], uint32_t rate_hz,
                          int32_t qd_rad_s_q16[3], int32_t qdd_rad_s2_q16[3])
{
    const int64_t rate = rate_hz;
    for (int j = 0; j < 3; j++) {
        const int64_t d1 = st->valid >= 1 ? (int64_t)q_rad_q28[j] - st->q_prev_rad_q28[0][j] : 0;
        const int64_t d2 = st->valid >= 2
            ? (int64_t)q_rad_q28[j] - 2 * (int64_t)st->q_prev_rad_q28[0][j] + st->q_prev_rad_q28[1][j] : 0;
        qd_rad_s_q16[j] = fw_sat_i32((d1 * rate) >> 12);
        qdd_rad_s2_q16[j] = fw_sat_i32((d2 * rate * rate) >> 12);
        st->q_prev_rad_q28[1][j] = st->q_prev_rad_q28[0][j];
        st->q_prev_rad_q28[0][j] = q_rad_q28[j];
    }
    if (st->valid < 2) {
        st->valid++;
    }
}

void fw_ff_torque(const fw_grav_cfg_t *g, const fw_ff_cfg_t *ff, const fw_kin_cfg_t *kin,
                  const int32_t q_rad_q28[3], const int32_t qd_rad_s_q16[3],
                  const int32_t qdd_rad_s2_q16[3], int32_t tau_nm_q16[3])
{
    /* lengths Q16 m; sines and cosines Q16 */
    const int64_t l1 = kin->l_m_q24[1] >> 8, l2 = kin->l_m_q24[2] >> 8;
    const int64_t h1 = l1 / 2, h2 = l2 / 2;
    int32_t s1, c1, s12, c12, s2, c2;
    fw_sincos_q30(q_rad_q28[1], &s1, &c1);
    fw_sincos_q30(fw_wrap_pi_q28((int64_t)q_rad_q28[1] + q_rad_q28[2]), &s12, &c12);
    fw_sincos_q30(q_rad_q28[2], &s2, &c2);
    const int64_t S1 = s1 >> 14, C1 = c1 >> 14, S12 = s12 >> 14, C12 = c12 >> 14;
    const int64_t S2 = s2 >> 14, C2 = c2 >> 14;
    const int64_t m1 = g->m_link_kg_q16[1], m2 = g->m_link_kg_q16[2];
    const int64_t mc = g->m_casing_kg_q16, me = g->m_ee_kg_q16;
    const int64_t i0 = ff->i_link_kgm2_q16[0], i1 = ff->i_link_kgm2_q16[1], i2 = ff->i_link_kgm2_q16[2];

    /* joint 0: distances of the masses from the vertical axis, and their
     * derivatives by q1 (_1) and q2 (_2) */
    const int64_t r1 = mul16(h1, C1), rc = mul16(l1, C1);
    const int64_t r2 = rc + mul16(h2, C12), re = rc + mul16(l2, C12);
    const int64_t r1_1 = -mul16(h1, S1), rc_1 = -mul16(l1, S1);
    const int64_t r2_1 = rc_1 - mul16(h2, S12), re_1 = rc_1 - mul16(l2, S12);
    const int64_t r2_2 = -mul16(h2, S12), re_2 = -mul16(l2, S12);
    const int64_t m00 = i0 + i1 + i2 + mul16(m1, mul16(r1, r1)) + mul16(mc, mul16(rc, rc))
                      + mul16(m2, mul16(r2, r2)) + mul16(me, mul16(re, re));
    const int64_t m00_1 = 2 * (mul16(m1, mul16(r1, r1_1)) + mul16(mc, mul16(rc, rc_1))
                               + mul16(m2, mul16(r2, r2_1)) + mul16(me, mul16(re, re_1)));
    const int64_t m00_2 = 2 * (mul16(m2, mul16(r2, r2_2)) + mul16(me, mul16(re, re_2)));

    /* joints 1 and 2: the planar two-link block */
    const int64_t beta = mul16(mul16(m2, h2) + mul16(me, l2), l1);
    const int64_t m22 = i2 + mul16(m2, mul16(h2, h2)) + mul16(me, mul16(l2, l2));
    const int64_t m12 = m22 + mul16(beta, C2);
    const int64_t m11 = i1 + mul16(m1, mul16(h1, h1)) + mul16(mc + m2 + me, mul16(l1, l1))
                      + m22 + 2 * mul16(beta, C2);
    const int64_t bs2 = mul16(beta, S2);

    const int64_t qd0 = clamp_qd(qd_rad_s_q16[0]), qd1 = clamp_qd(qd_rad_s_q16[1]);
    const int64_t qd2 = clamp_qd(qd_rad_s_q16[2]);
    const int64_t a0 = clamp_qdd(qdd_rad_s2_q16[0]), a1 = clamp_qdd(qdd_rad_s2_q16[1]);
    const int64_t a2 = clamp_qdd(qdd_rad_s2_q16[2]);
    const int64_t w00 = mul16(qd0, qd0);
    const int64_t t0 = mul16(m00, a0) + mul16(mul16(m00_1, qd1) + mul16(m00_2, qd2), qd0);
    const int64_t t1 = mul16(m11, a1) + mul16(m12, a2)
                     - mul16(bs2, 2 * mul16(qd1, qd2) + mul16(qd2, qd2)) - mul16(m00_1, w00) / 2;
    const int64_t t2 = mul16(m12, a1) + mul16(m22, a2) + mul16(bs2, mul16(qd1, qd1))
                     - mul16(m00_2, w00) / 2;
    tau_nm_q16[0] = fw_sat_i32(t0);
    tau_nm_q16[1] = fw_sat_i32(t1);
    tau_nm_q16[2] = fw_sat_i32(t2);
}
