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
    int32_t z_min_m_q24;         /* workspace floor: z >= z_min */
} fw_kin_cfg_t;

/* IK branch request (GOAL_BRANCH in the DBC). */
typedef enum {
    FW_KIN_BRANCH_NEAREST = 0, /* valid solution nearest to the current joints */
    FW_KIN_BRANCH_ELBOW_A = 1, /* seed Task F q_a: q2 = -acos(c), q1 = alpha + beta */
    FW_KIN_BRANCH_ELBOW_B = 2  /* seed Task F q_b: q2 = +acos(c), q1 = alpha - beta */
} fw_kin_branch_t;

#define FW_KIN_MAX_SOLUTIONS 4

typedef struct {
    int32_t q_rad_q28[FW_KIN_MAX_SOLUTIONS][3];
    bool    within_limits[FW_KIN_MAX_SOLUTIONS];
    /* index 0: elbow A, 1: elbow B, 2: elbow A with shoulder turned by pi,
     * 3: elbow B with shoulder turned by pi */
    uint8_t count;               /* solutions computed (0..4) */
} fw_kin_solutions_t;

/* Forward kinematics: end-effector position. */
void fw_kin_fk(const fw_kin_cfg_t *cfg, const int32_t q_rad_q28[3],
               int32_t p_m_q24[3]);

/* Workspace check of a position: FW_KIN_OK or the first failed constraint. */
fw_kin_reason_t fw_kin_workspace(const fw_kin_cfg_t *cfg, const int32_t p_m_q24[3]);

/* All IK solutions of a position. q0_hint_rad_q28 is used on the z axis
 * (r ~ 0) where q0 is free. Returns FW_KIN_OK when at least one solution is
 * within limits, else the reason. */
fw_kin_reason_t fw_kin_ik(const fw_kin_cfg_t *cfg, const int32_t p_m_q24[3],
                          int32_t q0_hint_rad_q28, fw_kin_solutions_t *out);

/* IK plus the selection policy: one joint target for the controller.
 * q_now_rad_q28: the current joint state (for NEAREST and the z-axis case). */
fw_kin_reason_t fw_kin_ik_select(const fw_kin_cfg_t *cfg, const int32_t p_m_q24[3],
                                 fw_kin_branch_t branch,
                                 const int32_t q_now_rad_q28[3],
                                 int32_t q_out_rad_q28[3]);

#endif /* FW_KIN_H */
