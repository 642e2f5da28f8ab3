/*
 * fw/grav.h: model-based gravity torque of the arm, for feed-forward.
 *
 * Point-mass model of the coursework arm (../shared/MODEL.md): link 1 and
 * link 2 with their mass at mid-length, the joint-2 casing at the end of link
 * 1, the end-effector mass (payload) at the tip. Joint 0 is about the vertical
 * axis and carries no gravity torque. With c1 = cos q1, c12 = cos(q1+q2):
 *
 *   tau2 = g (m2 l2/2 + m_ee l2) c12
 *   tau1 = g ((m1 l1/2 + (m2 + m_cas + m_ee) l1) c1) + tau2
 *
 * The torque that holds the arm against gravity (positive q1 raises it).
 * Units: masses kg Q16, g m/s^2 Q16, torques N*m Q16; angles, lengths as
 * fw/kin.h. No floating point, no statics.
 */
#ifndef FW_GRAV_H
#define FW_GRAV_H

#include <stdint.h>

#include "fw/kin.h"

typedef struct {
    int32_t g_m_s2_q16;
    int32_t m_link_kg_q16[3];   /* link 0 (column) is unused: on the axis */
    int32_t m_casing_kg_q16;    /* joint-2 casing at the end of link 1 */
    int32_t m_ee_kg_q16;        /* payload at the tip */
} fw_grav_cfg_t;

void fw_grav_torque(const fw_grav_cfg_t *g, const fw_kin_cfg_t *kin,
                    const int32_t q_rad_q28[3], int32_t tau_nm_q16[3]);

#endif /* FW_GRAV_H */
