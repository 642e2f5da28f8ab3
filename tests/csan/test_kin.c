/*
 * tests/csan/test_kin.c: the kinematics (fw/kin.h) on int32 edges: FK, pose,
 * Jacobian, velocities, manipulability, workspace and IK with every branch;
 * points on the shells and the axis; models refused as unsupported; the
 * largest supported model; the D-H chain.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "fw/fixed.h"
#include "fw/kin.h"
#include "suite.h"

static void kin_cfg(fw_kin_cfg_t *k)
{
    fw_ctrl_cfg_t c;
    th_cfg_default(&c, false, 1);
    *k = c.kin;
}

void test_kin_edges(void)
{
    fw_kin_cfg_t k;
    kin_cfg(&k);
    for (int a = 0; a < CSAN_N_EDGE; a++) {
        for (int b = 0; b < CSAN_N_EDGE; b++) {
            const int32_t q[3] = {csan_edge_i32[a], csan_edge_i32[b],
                                  csan_edge_i32[(a + b) % CSAN_N_EDGE]};
            int32_t p[3], J[3][3], R[3][3], xd[3];
            fw_kin_fk(&k, q, p);
            fw_kin_fk_pose(&k, q, R, p);
            fw_kin_jacobian(&k, q, J);
            const int32_t qd[3] = {csan_edge_i32[b], csan_edge_i32[a], INT32_MAX};
            fw_kin_xdot(&k, q, qd, xd);
            fw_kin_manip_t m;
            fw_kin_manipulability(&k, q, &m);
            TH_CHECK(m.measure_q30 >= 0 && m.elbow_sin_q30 >= 0 && m.axis_dist_m_q24 >= 0);

            const int32_t pos[3] = {csan_edge_i32[a], csan_edge_i32[b],
                                    csan_edge_i32[(a * 7 + b) % CSAN_N_EDGE]};
            const fw_kin_reason_t w = fw_kin_workspace(&k, pos);
            TH_CHECK(w <= FW_KIN_BAD_VALUE);
            fw_kin_solutions_t s;
            const fw_kin_reason_t r = fw_kin_ik(&k, pos, csan_edge_i32[b], &s);
            TH_CHECK(r <= FW_KIN_BAD_VALUE && s.count <= FW_KIN_MAX_SOLUTIONS);
            for (int br = 0; br < 4; br++) {
                int32_t qo[3];
                const fw_kin_reason_t rs = fw_kin_ik_select(&k, pos, (fw_kin_branch_t)br, q, qo);
                TH_CHECK(rs <= FW_KIN_BAD_VALUE);
                TH_CHECK(br != 3 || rs == FW_KIN_BAD_VALUE);
                if (rs == FW_KIN_OK) {
                    for (int j = 0; j < 3; j++) {
                        TH_CHECK(qo[j] >= k.q_min_rad_q28[j] && qo[j] <= k.q_max_rad_q28[j]);
                    }
                }
            }
        }
    }
    /* points on the shells and on the axis */
    const int32_t special[][3] = {
        {0, 0, FW_Q24_ONE}, {0, 0, 3 * FW_Q24_ONE}, {0, 0, -FW_Q24_ONE}, {2 * FW_Q24_ONE, 0, FW_Q24_ONE},
        {FW_KIN_AXIS_EPS_M_Q24, 0, 2 * FW_Q24_ONE}, {FW_KIN_AXIS_EPS_M_Q24 + 1, 0, 2 * FW_Q24_ONE},
        {0, 2 * FW_Q24_ONE + 1, FW_Q24_ONE},
    };
    for (unsigned i = 0; i < sizeof special / sizeof special[0]; i++) {
        fw_kin_solutions_t s;
        (void)fw_kin_ik(&k, special[i], 0, &s);
        int32_t qo[3];
        const int32_t now[3] = {0, 0, 0};
        (void)fw_kin_ik_select(&k, special[i], FW_KIN_BRANCH_NEAREST, now, qo);
    }
    TH_CHECK(fw_kin_ik_select(&k, special[3], (fw_kin_branch_t)-1, special[0],
                               (int32_t[3]){0, 0, 0}) == FW_KIN_BAD_VALUE);
    /* unsupported models are refused, not computed */
    const int32_t bad_l[][3] = {{0, 0, FW_Q24_ONE}, {0, FW_Q24_ONE, 0}, {0, -FW_Q24_ONE, FW_Q24_ONE},
                                {INT32_MAX, FW_Q24_ONE, FW_Q24_ONE}, {0, INT32_MAX, INT32_MAX}};
    for (unsigned i = 0; i < sizeof bad_l / sizeof bad_l[0]; i++) {
        fw_kin_cfg_t b = k;
        memcpy(b.l_m_q24, bad_l[i], sizeof b.l_m_q24);
        TH_CHECK(fw_kin_cfg_check(&b) == FW_KIN_BAD_VALUE);
        fw_kin_solutions_t s;
        TH_CHECK(fw_kin_ik(&b, special[3], 0, &s) == FW_KIN_BAD_VALUE);
        TH_CHECK(fw_kin_workspace(&b, special[3]) == FW_KIN_BAD_VALUE);
    }
    fw_kin_cfg_t inverted = k;
    inverted.q_min_rad_q28[1] = FW_PI_Q28;
    inverted.q_max_rad_q28[1] = -FW_PI_Q28;
    TH_CHECK(fw_kin_cfg_check(&inverted) == FW_KIN_BAD_VALUE);
    /* the largest supported model */
    fw_kin_cfg_t big = k;
    big.l_m_q24[0] = -8 * FW_Q24_ONE;
    big.l_m_q24[1] = 8 * FW_Q24_ONE;
    big.l_m_q24[2] = 8 * FW_Q24_ONE;
    for (int a = 0; a < CSAN_N_EDGE; a++) {
        const int32_t pos[3] = {csan_edge_i32[a], csan_edge_i32[CSAN_N_EDGE - 1 - a],
                                csan_edge_i32[a]};
        fw_kin_solutions_t s;
        (void)fw_kin_ik(&big, pos, csan_edge_i32[a], &s);
        int32_t p[3];
        fw_kin_fk(&big, pos, p);
    }
    fw_kin_dh_row_t dh[FW_KIN_DH_ROWS];
    fw_kin_dh_table(&k, dh);
    int32_t R[3][3], p[3];
    const int32_t q[3] = {INT32_MAX, INT32_MIN, INT32_MAX};
    for (unsigned n = 0; n <= FW_KIN_NJ; n++) {
        fw_kin_dh_chain(dh, n, q, R, p);
        fw_kin_dh_chain(dh, n, q, NULL, p);
    }
}
