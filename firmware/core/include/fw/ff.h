/*
 * fw/ff.h: velocity and acceleration feed-forward from the set-point
 * trajectory: the inverse dynamics of the configured masses.
 *
 *   tau_ff = M(q) qdd + C(q, qd) qd          (no viscous term: the plant has none;
 *                                             gravity is fw/grav.h's job)
 *
 * Mass model (../shared/MODEL.md, configs/robot.toml): link i of mass m_i at
 * mid-length with an isotropic inertia I_i about its centre (the coursework's
 * diag(1, 1, 1)); link 0, the column, turns with joint 0 on its own axis;
 * the joint-2 casing a point mass at the end of link 1; the payload a point
 * mass at the tip. Joint 0 is vertical, joints 1 and 2 horizontal and
 * parallel, so M is block diagonal: M00 alone, and the planar 2x2 block of
 * joints 1 and 2. With r the horizontal distance of each mass from axis 0,
 *   M00 = I0 + I1 + I2 + sum m r^2
 *   M11 = I1 + I2 + m1 (l1/2)^2 + (m_cas + m2 + m_ee) l1^2 + m2 (l2/2)^2 + m_ee l2^2
 *         + 2 beta cos q2,           beta = (m2 l2/2 + m_ee l2) l1
 *   M12 = I2 + m2 (l2/2)^2 + m_ee l2^2 + beta cos q2
 *   M22 = I2 + m2 (l2/2)^2 + m_ee l2^2
 * and the velocity terms (Christoffel symbols of this M):
 *   tau0 += (dM00/dq1 qd1 + dM00/dq2 qd2) qd0
 *   tau1 += -beta sin q2 (2 qd1 qd2 + qd2^2) - 1/2 dM00/dq1 qd0^2
 *   tau2 +=  beta sin q2 qd1^2            - 1/2 dM00/dq2 qd0^2
 *
 * The reference comes from the trajectory the controller samples:
 * fw_ff_reference_traj() differentiates the quintic of fw/traj.h exactly
 * (joint moves, Cartesian goals in joint space); fw_ff_reference_diff() takes
 * backward differences of the set points (Cartesian lines, whose joint path
 * is the IK of a straight line). A set-point step or a streamed set point has
 * no trajectory and gets no feed-forward.
 *
 * Units and Q formats: masses kg Q16, inertias kg*m^2 Q16 (as fw/grav.h);
 * lengths, angles as fw/kin.h; qd rad/s Q16, qdd rad/s^2 Q16; torques N*m
 * Q16. fw_ff_torque clamps qd to +-64 rad/s and qdd to +-4096 rad/s^2 (no
 * product overflows for masses up to 200 kg and links up to 10 m); results
 * saturate to int32. No floating point, no statics; reentrant.
 */
#ifndef FW_FF_H
#define FW_FF_H

#include <stdbool.h>
#include <stdint.h>

#include "fw/grav.h"
#include "fw/kin.h"
#include "fw/traj.h"

typedef struct {
    int32_t i_link_kgm2_q16[3];   /* isotropic inertia of each link about its centre */
} fw_ff_cfg_t;

/* Backward-difference state: the last two set points. */
typedef struct {
    int32_t  q_prev_rad_q28[2][3];   /* [0]: one tick ago, [1]: two ticks ago */
    uint8_t  valid;                  /* how many of them are valid (0..2) */
} fw_ff_diff_t;

/* Velocity (rad/s Q16) and acceleration (rad/s^2 Q16) of the quintic t at
 * its current sample (after fw_traj_sample); zero when it is not moving.
 * rate_hz > 0. */
void fw_ff_reference_traj(const fw_traj_t *t, uint32_t rate_hz,
                          int32_t qd_rad_s_q16[3], int32_t qdd_rad_s2_q16[3]);

/* Backward differences of the set point q (this tick's) against the last
 * two; records q. Until two earlier set points exist the result is zero. */
void fw_ff_reference_diff(fw_ff_diff_t *st, const int32_t q_rad_q28[3], uint32_t rate_hz,
                          int32_t qd_rad_s_q16[3], int32_t qdd_rad_s2_q16[3]);

/* Forgets the set points (a new move, a jump). */
void fw_ff_diff_reset(fw_ff_diff_t *st);

/* tau = M(q) qdd + C(q, qd) qd for the masses of g (its gravity is not used)
 * and the inertias of ff. */
void fw_ff_torque(const fw_grav_cfg_t *g, const fw_ff_cfg_t *ff, const fw_kin_cfg_t *kin,
                  const int32_t q_rad_q28[3], const int32_t qd_rad_s_q16[3],
                  const int32_t qdd_rad_s2_q16[3], int32_t tau_nm_q16[3]);

#endif /* FW_FF_H */
