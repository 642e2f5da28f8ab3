/*
 * fw/kin.h: fixed-point kinematics of the 3-DOF coursework arm.
 *
 * Geometry (seed Tasks A/B, modified D-H): joint 0 about the base z axis,
 * joints 1 and 2 parallel and horizontal; l0 base column, l1 and l2 links.
 *   x = (l1 cos q1 + l2 cos(q1+q2)) cos q0
 *   y = (l1 cos q1 + l2 cos(q1+q2)) sin q0
 *   z = l0 + l1 sin q1 + l2 sin(q1+q2)
 *
 * Units and Q formats (in every name):
 *   angles     int32 Q28 rad   (range +-8 rad, LSB 3.7e-9 rad)
 *   lengths,
 *   positions  int32 Q24 m     (range +-128 m, LSB 6.0e-8 m)
 *
 * No floating point anywhere; no statics; no allocation. All functions are
 * reentrant and may be called from any context.
 */
#ifndef FW_KIN_H
#define FW_KIN_H

#include <stdbool.h>
#include <stdint.h>

#define FW_Q28_ONE ((int32_t)1 << 28)
#define FW_Q24_ONE ((int32_t)1 << 24)

/* Why a target is not reachable. The numbers go on the wire (GS_REASON in
 * dbc/arm.dbc): never renumber. */
typedef enum {
    FW_KIN_OK = 0,
    FW_KIN_OUTSIDE_OUTER_SHELL = 1,
    FW_KIN_INSIDE_INNER_SHELL = 2,
    FW_KIN_JOINT_LIMIT = 3,
    FW_KIN_BELOW_FLOOR = 4,
    FW_KIN_BAD_VALUE = 5
} fw_kin_reason_t;

/* Robot model: constant after configuration. */
typedef struct {
    int32_t l_m_q24[3];          /* l0, l1, l2 */
    int32_t q_min_rad_q28[3];    /* joint limits, inclusive */
    int32_t q_max_rad_q28[3];
    int32_t z_min_m_q24;         /* floor: tip and elbow z >= z_min */
    int32_t shell_tol_m_q24;     /* 0..FW_KIN_SHELL_TOL_MAX_M_Q24: a target this
                                    far outside a shell counts as on it, and IK
                                    reaches the nearest point of the shell */
} fw_kin_cfg_t;

/* The largest shell tolerance a model may have (1 cm). */
#define FW_KIN_SHELL_TOL_MAX_M_Q24 (FW_Q24_ONE / 100)

/* IK branch request (GOAL_BRANCH in the DBC). */
typedef enum {
    FW_KIN_BRANCH_NEAREST = 0, /* valid solution nearest to the current joints */
    FW_KIN_BRANCH_ELBOW_A = 1, /* seed Task F q_a: q2 = -acos(c), q1 = alpha + beta */
    FW_KIN_BRANCH_ELBOW_B = 2  /* seed Task F q_b: q2 = +acos(c), q1 = alpha - beta */
} fw_kin_branch_t;

#define FW_KIN_MAX_SOLUTIONS 4

typedef struct {
    int32_t q_rad_q28[FW_KIN_MAX_SOLUTIONS][3];
    bool    within_limits[FW_KIN_MAX_SOLUTIONS]; /* all three joints within limits */
    /* index 0: elbow A, 1: elbow B, 2: elbow A with shoulder turned by pi,
     * 3: elbow B with shoulder turned by pi */
    uint8_t count;               /* solutions computed (0..4) */
    bool    clears_floor[FW_KIN_MAX_SOLUTIONS];  /* the elbow (joint 2's
                                    position) is at or above the floor */
} fw_kin_solutions_t;
/* A solution is valid when it is within_limits and clears_floor. */

/* Forward kinematics: end-effector position. */
void fw_kin_fk(const fw_kin_cfg_t *cfg, const int32_t q_rad_q28[3],
               int32_t p_m_q24[3]);

/* Workspace check of a position: FW_KIN_OK or the first failed constraint. */
fw_kin_reason_t fw_kin_workspace(const fw_kin_cfg_t *cfg, const int32_t p_m_q24[3]);

/* All IK solutions of a position. q0_hint_rad_q28 is used on the z axis
 * (r ~ 0) where q0 is free. Returns FW_KIN_OK when at least one solution is
 * valid (within the limits, elbow above the floor), else the reason. */
fw_kin_reason_t fw_kin_ik(const fw_kin_cfg_t *cfg, const int32_t p_m_q24[3],
                          int32_t q0_hint_rad_q28, fw_kin_solutions_t *out);

/* IK plus the selection policy: one joint target for the controller.
 * q_now_rad_q28: the current joint state (for NEAREST and the z-axis case). */
fw_kin_reason_t fw_kin_ik_select(const fw_kin_cfg_t *cfg, const int32_t p_m_q24[3],
                                 fw_kin_branch_t branch,
                                 const int32_t q_now_rad_q28[3],
                                 int32_t q_out_rad_q28[3]);

/* ------------------------------------------------------------------------
 * Additions. Everything below extends the interface above without
 * changing it. Supported model (else FW_KIN_BAD_VALUE): 0 < l1, l2 <= 8 m,
 * |l0| <= 8 m, q_min <= q_max per joint. Positions may be any int32 Q24.
 *
 * Return values of fw_kin_ik / fw_kin_ik_select / fw_kin_workspace, and the
 * order the constraints are checked in (the first failure is returned;
 * d = |p - (0,0,l0)|, tol = shell_tol_m_q24):
 *   1. FW_KIN_BAD_VALUE            NULL pointer, unsupported cfg, bad branch
 *   2. FW_KIN_OUTSIDE_OUTER_SHELL  d > l1 + l2 + tol
 *   3. FW_KIN_INSIDE_INNER_SHELL   d < |l1 - l2| - tol
 *   4. FW_KIN_BELOW_FLOOR          p.z < z_min, or every solution (of the
 *                                  requested branch, for ik_select) within the
 *                                  joint limits has its elbow below z_min
 *   5. FW_KIN_JOINT_LIMIT          no IK solution (of the requested branch,
 *                                  for ik_select) within the joint limits
 * Why this order: validity first (nothing else is meaningful otherwise);
 * then the arm's own geometric reach, which no configuration change can fix;
 * then the configured environment (floor), then the configurable limits.
 * The floor is reported for the elbow only when it is what removed the last
 * solution within the joint limits. Points exactly on a shell are reachable
 * (the comparisons are exact in Q48 m^2). A point outside a shell by at most
 * tol gets the solutions of the nearest point on that shell (the arm
 * stretched, or folded, towards p): a goal sent on the shell may land just
 * outside it after the wire's rounding (0.1 mm) and Q24's; tol = the wire's
 * resolution accepts it, and reaching the shell is then the best there is.
 * ------------------------------------------------------------------------ */

/* The z-axis band: for r = sqrt(x^2 + y^2) <= this, q0 is free and IK keeps
 * the hint (clamped into the q0 limits); r is taken as 0 there, so FK(IK(p))
 * is off by at most this radius (0.95 um). */
#define FW_KIN_AXIS_EPS_M_Q24 16

/* Validity of a model: FW_KIN_OK or FW_KIN_BAD_VALUE (also for a shell
 * tolerance outside 0..FW_KIN_SHELL_TOL_MAX_M_Q24). */
fw_kin_reason_t fw_kin_cfg_check(const fw_kin_cfg_t *cfg);

/* One row of a modified (Craig) D-H table; the transform of the row is
 *   [[ct, -st, 0, a], [st ca, ct ca, -sa, -d sa], [st sa, ct sa, ca, d ca]]
 * with t = theta (+ q_i for a revolute joint), and alpha. */
typedef struct {
    int32_t d_m_q24;
    int32_t theta_rad_q28;
    int32_t a_m_q24;
    int32_t alpha_rad_q28;
} fw_kin_dh_row_t;

#define FW_KIN_NJ 3        /* joints */
#define FW_KIN_DH_ROWS 4   /* 3 joints + the fixed end-effector transform */

/* The seed's table (Task A) for a model: rows (d, theta, a, alpha)
 * [l0,0,0,0], [0,0,0,pi/2], [0,0,l1,0], [0,0,l2,0]; the last is the fixed
 * end-effector transform. */
void fw_kin_dh_table(const fw_kin_cfg_t *cfg, fw_kin_dh_row_t dh[FW_KIN_DH_ROWS]);

/* Product of the D-H transforms of rows 0..n_joints (revolute joints
 * 0..n_joints-1 take q_rad_q28[i], row n_joints is fixed): the pose of the
 * last frame. R_q30: rotation, row-major, Q30 (NULL: not wanted);
 * p_m_q24: origin in Q24 m (saturated to int32). */
void fw_kin_dh_chain(const fw_kin_dh_row_t *dh, unsigned n_joints,
                     const int32_t *q_rad_q28, int32_t R_q30[3][3],
                     int32_t p_m_q24[3]);

/* Forward kinematics with orientation: the end-effector frame in the base
 * frame, from the seed's table. fw_kin_fk is this without R. The position
 * equals the closed form at the top of this file. */
void fw_kin_fk_pose(const fw_kin_cfg_t *cfg, const int32_t q_rad_q28[3],
                    int32_t R_q30[3][3], int32_t p_m_q24[3]);

/* Jacobian d p / d q (Task G's matrix; row = x, y, z, column = joint), in
 * Q24 m/rad. With r = l1 c1 + l2 c12, h = l1 s1 + l2 s12:
 *   [[-r s0, -h c0, -l2 s12 c0], [r c0, -h s0, -l2 s12 s0], [0, r, l2 c12]] */
void fw_kin_jacobian(const fw_kin_cfg_t *cfg, const int32_t q_rad_q28[3],
                     int32_t J_m_q24[3][3]);

/* End-effector velocity xdot = J(q) qdot. qdot in Q24 rad/s (+-128 rad/s),
 * xdot in Q24 m/s (saturated). */
void fw_kin_xdot(const fw_kin_cfg_t *cfg, const int32_t q_rad_q28[3],
                 const int32_t qdot_radps_q24[3], int32_t xdot_mps_q24[3]);

/* Distance from the singular sets. det J = -l1 l2 sin(q2) r: it vanishes at
 * the elbow singularity (q2 = 0 or pi: the target on the outer or inner
 * shell) and the shoulder singularity (r = 0: the wrist on the z axis).
 * measure_q30 = |det J| / (l1 l2 (l1 + l2)) = |sin q2| |r| / (l1 + l2), a
 * dimensionless number in [0, 1) that the controller can threshold (e.g.
 * slow down or refuse Cartesian moves below 0.01). */
typedef struct {
    int32_t det_j_m3_q24;     /* det J, m^3 (signed) */
    int32_t elbow_sin_q30;    /* |sin q2|: 0 on the shells */
    int32_t axis_dist_m_q24;  /* |r|: wrist distance from the z axis */
    int32_t measure_q30;      /* |det J| normalised, see above */
} fw_kin_manip_t;

void fw_kin_manipulability(const fw_kin_cfg_t *cfg, const int32_t q_rad_q28[3],
                           fw_kin_manip_t *out);

/* Batch entry points (src/kin_batch.c) for host tests and benchmarks: the
 * same functions over n rows, arrays of n elements. reason may be NULL. */
void fw_kin_fk_batch(const fw_kin_cfg_t *cfg, uint32_t n,
                     const int32_t (*q_rad_q28)[3], int32_t (*p_m_q24)[3]);
void fw_kin_fk_pose_batch(const fw_kin_cfg_t *cfg, uint32_t n,
                          const int32_t (*q_rad_q28)[3],
                          int32_t (*R_q30)[3][3], int32_t (*p_m_q24)[3]);
void fw_kin_ik_batch(const fw_kin_cfg_t *cfg, uint32_t n,
                     const int32_t (*p_m_q24)[3], const int32_t *q0_hint_rad_q28,
                     fw_kin_solutions_t *out, uint8_t *reason);
void fw_kin_ik_select_batch(const fw_kin_cfg_t *cfg, uint32_t n,
                            const int32_t (*p_m_q24)[3], fw_kin_branch_t branch,
                            const int32_t (*q_now_rad_q28)[3],
                            int32_t (*q_out_rad_q28)[3], uint8_t *reason);
void fw_kin_workspace_batch(const fw_kin_cfg_t *cfg, uint32_t n,
                            const int32_t (*p_m_q24)[3], uint8_t *reason);
void fw_kin_jacobian_batch(const fw_kin_cfg_t *cfg, uint32_t n,
                           const int32_t (*q_rad_q28)[3],
                           int32_t (*J_m_q24)[3][3]);
void fw_kin_manipulability_batch(const fw_kin_cfg_t *cfg, uint32_t n,
                                 const int32_t (*q_rad_q28)[3],
                                 fw_kin_manip_t *out);
/* fixed-point primitives (fw/fixed.h) over n inputs, for error measurement */
void fw_fixed_sincos_batch(uint32_t n, const int32_t *a_rad_q28,
                           int32_t *sin_q30, int32_t *cos_q30);
void fw_fixed_atan2_batch(uint32_t n, const int32_t *y, const int32_t *x,
                          int32_t *a_rad_q28);
void fw_fixed_acos_batch(uint32_t n, const int32_t *c_q30, int32_t *a_rad_q28);
void fw_fixed_sqrt_batch(uint32_t n, const uint64_t *x, uint32_t *root);

#endif /* FW_KIN_H */
