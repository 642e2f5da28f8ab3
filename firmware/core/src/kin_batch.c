/* kin_batch.c: the kinematics and fixed-point primitives over arrays, so that
 * host tests and benchmarks can make 100k evaluations in one ctypes call.
 * Thin loops over the single-shot functions: no behaviour of their own.
 * On the MCU build they are dropped by --gc-sections (-ffunction-sections). */
#include <stddef.h>

#include "fw/fixed.h"
#include "fw/kin.h"

void fw_kin_fk_batch(const fw_kin_cfg_t *cfg, uint32_t n,
                     const int32_t (*q_rad_q28)[3], int32_t (*p_m_q24)[3])
{
    uint32_t i;
    for (i = 0; i < n; i++) {
        fw_kin_fk(cfg, q_rad_q28[i], p_m_q24[i]);
    }
}

void fw_kin_fk_pose_batch(const fw_kin_cfg_t *cfg, uint32_t n,
                          const int32_t (*q_rad_q28)[3],
                          int32_t (*R_q30)[3][3], int32_t (*p_m_q24)[3])
{
    uint32_t i;
    for (i = 0; i < n; i++) {
        fw_kin_fk_pose(cfg, q_rad_q28[i], R_q30[i], p_m_q24[i]);
    }
}

void fw_kin_ik_batch(const fw_kin_cfg_t *cfg, uint32_t n,
                     const int32_t (*p_m_q24)[3], const int32_t *q0_hint_rad_q28,
                     fw_kin_solutions_t *out, uint8_t *reason)
{
    uint32_t i;
    for (i = 0; i < n; i++) {
        const fw_kin_reason_t r =
            fw_kin_ik(cfg, p_m_q24[i], q0_hint_rad_q28 ? q0_hint_rad_q28[i] : 0, &out[i]);
        if (reason != NULL) {
            reason[i] = (uint8_t)r;
        }
    }
}

void fw_kin_ik_select_batch(const fw_kin_cfg_t *cfg, uint32_t n,
                            const int32_t (*p_m_q24)[3], fw_kin_branch_t branch,
                            const int32_t (*q_now_rad_q28)[3],
                            int32_t (*q_out_rad_q28)[3], uint8_t *reason)
{
    uint32_t i;
    for (i = 0; i < n; i++) {
        const fw_kin_reason_t r = fw_kin_ik_select(cfg, p_m_q24[i], branch,
                                                   q_now_rad_q28[i], q_out_rad_q28[i]);
        if (reason != NULL) {
            reason[i] = (uint8_t)r;
        }
    }
}

void fw_kin_workspace_batch(const fw_kin_cfg_t *cfg, uint32_t n,
                            const int32_t (*p_m_q24)[3], uint8_t *reason)
{
    uint32_t i;
    for (i = 0; i < n; i++) {
        reason[i] = (uint8_t)fw_kin_workspace(cfg, p_m_q24[i]);
    }
}

void fw_kin_jacobian_batch(const fw_kin_cfg_t *cfg, uint32_t n,
                           const int32_t (*q_rad_q28)[3],
                           int32_t (*J_m_q24)[3][3])
{
    uint32_t i;
    for (i = 0; i < n; i++) {
        fw_kin_jacobian(cfg, q_rad_q28[i], J_m_q24[i]);
    }
}

void fw_kin_manipulability_batch(const fw_kin_cfg_t *cfg, uint32_t n,
                                 const int32_t (*q_rad_q28)[3],
                                 fw_kin_manip_t *out)
{
    uint32_t i;
    for (i = 0; i < n; i++) {
        fw_kin_manipulability(cfg, q_rad_q28[i], &out[i]);
    }
}

void fw_fixed_sincos_batch(uint32_t n, const int32_t *a_rad_q28,
                           int32_t *sin_q30, int32_t *cos_q30)
{
    uint32_t i;
    for (i = 0; i < n; i++) {
        fw_sincos_q30(a_rad_q28[i], &sin_q30[i], &cos_q30[i]);
    }
}

void fw_fixed_atan2_batch(uint32_t n, const int32_t *y, const int32_t *x,
                          int32_t *a_rad_q28)
{
    uint32_t i;
    for (i = 0; i < n; i++) {
        a_rad_q28[i] = fw_atan2_q28(y[i], x[i]);
    }
}

void fw_fixed_acos_batch(uint32_t n, const int32_t *c_q30, int32_t *a_rad_q28)
{
    uint32_t i;
    for (i = 0; i < n; i++) {
        a_rad_q28[i] = fw_acos_q28(c_q30[i]);
    }
}

void fw_fixed_sqrt_batch(uint32_t n, const uint64_t *x, uint32_t *root)
{
    uint32_t i;
    for (i = 0; i < n; i++) {
        root[i] = fw_sqrt_u64(x[i]);
    }
}
