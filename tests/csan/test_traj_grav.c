/*
 * tests/csan/test_traj_grav.c: trajectories (fw/traj.h) between edge poses
 * at every speed and duration, samples within the move; and the gravity
 * torque (fw/grav.h) with the largest payload and links.
 */
#include <stdbool.h>
#include <stdint.h>

#include "fw/ctrl_cfg.h"
#include "fw/fixed.h"
#include "fw/grav.h"
#include "fw/traj.h"
#include "suite.h"

void test_traj_and_grav_extremes(void)
{
    static const uint32_t ticks[] = {0, 1, 2, 3, 1000, 0x7FFFFFFFu, UINT32_MAX};
    for (int a = 0; a < CSAN_N_EDGE; a++) {
        const int32_t q0[3] = {csan_edge_i32[a], csan_edge_i32[CSAN_N_EDGE - 1 - a], 0};
        const int32_t q1[3] = {csan_edge_i32[CSAN_N_EDGE - 1 - a], csan_edge_i32[a], INT32_MIN};
        for (unsigned v = 0; v < 5u; v++) {
            static const int32_t vmax[5] = {INT32_MIN, 0, 1, 65536, INT32_MAX};
            const uint32_t n = fw_traj_ticks_for(q0, q1, vmax[v], vmax[v], 7, 1000000);
            TH_CHECK(n >= 7u);
            (void)fw_traj_ticks_for(q0, q1, vmax[v], 1, UINT32_MAX, 1);
        }
        for (unsigned t = 0; t < sizeof ticks / sizeof ticks[0]; t++) {
            fw_traj_t tr;
            fw_traj_start(&tr, q0, q1, ticks[t]);
            int32_t q[3];
            for (int k = 0; k < 5; k++) {
                const bool moving = fw_traj_sample(&tr, q);
                for (int j = 0; j < 3; j++) {
                    const int32_t lo = q0[j] < q1[j] ? q0[j] : q1[j];
                    const int32_t hi = q0[j] < q1[j] ? q1[j] : q0[j];
                    TH_CHECK(q[j] >= lo && q[j] <= hi);
                }
                TH_CHECK(moving || (q[0] == q1[0] && q[1] == q1[1] && q[2] == q1[2]));
            }
            tr.elapsed = ticks[t] > 0u ? ticks[t] - 1u : 0u;  /* the last sample */
            (void)fw_traj_sample(&tr, q);
        }
        fw_ctrl_cfg_t c;
        th_cfg_default(&c, false, 1);
        fw_grav_cfg_t g = c.params.grav;
        int32_t tau[3];
        fw_grav_torque(&g, &c.kin, q0, tau);
        g.m_ee_kg_q16 = (int32_t)200 << 16;              /* the largest payload */
        for (int j = 0; j < 3; j++) {
            g.m_link_kg_q16[j] = (int32_t)100 << 16;
        }
        g.m_casing_kg_q16 = (int32_t)100 << 16;
        c.kin.l_m_q24[1] = c.kin.l_m_q24[2] = 8 * FW_Q24_ONE;
        fw_grav_torque(&g, &c.kin, q1, tau);
        TH_CHECK(tau[0] == 0);
    }
}
