#include "fw/grav.h"

#include "fw/fixed.h"

/* m (kg Q16) * l (m Q24) -> kg*m Q16 */
static int64_t mass_len_q16(int32_t m_kg_q16, int32_t l_m_q24)
{
    return ((int64_t)m_kg_q16 * l_m_q24) >> 24;
}

void fw_grav_torque(const fw_grav_cfg_t *g, const fw_kin_cfg_t *kin,
                    const int32_t q_rad_q28[3], int32_t tau_nm_q16[3])
{
    const int32_t l1 = kin->l_m_q24[1];
    const int32_t l2 = kin->l_m_q24[2];
    const int32_t c1 = fw_cos_q30(q_rad_q28[1]);
    const int32_t c12 = fw_cos_q30(fw_wrap_pi_q28((int64_t)q_rad_q28[1] + q_rad_q28[2]));

    /* first moments about joint 2 and joint 1, kg*m Q16 */
    const int64_t m2_moment = mass_len_q16(g->m_link_kg_q16[2], l2 / 2)
                            + mass_len_q16(g->m_ee_kg_q16, l2);
    const int64_t m1_moment = mass_len_q16(g->m_link_kg_q16[1], l1 / 2)
                            + mass_len_q16(g->m_link_kg_q16[2] + g->m_casing_kg_q16 + g->m_ee_kg_q16, l1);

    /* * g (Q16) -> N*m Q16, * cos (Q30) -> N*m Q16 */
    const int64_t w2 = (m2_moment * g->g_m_s2_q16) >> 16;
    const int64_t w1 = (m1_moment * g->g_m_s2_q16) >> 16;
    const int64_t tau2 = (w2 * c12) >> 30;
    const int64_t tau1 = ((w1 * c1) >> 30) + tau2;
    tau_nm_q16[0] = 0;
    tau_nm_q16[1] = fw_sat_i32(tau1);
    tau_nm_q16[2] = fw_sat_i32(tau2);
}
