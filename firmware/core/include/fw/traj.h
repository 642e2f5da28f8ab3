/*
 * fw/traj.h: smooth joint-space moves, sampled once per control tick.
 *
 * A quintic (minimum-jerk) profile s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 from
 * q_start to q_end over `ticks` control ticks: zero velocity and acceleration
 * at both ends; peak speed 1.875 * |dq| / T.
 * Angles rad Q28 (fw/kin.h). No statics, no allocation.
 */
#ifndef FW_TRAJ_H
#define FW_TRAJ_H

#include <stdbool.h>
#include <stdint.h>

typedef struct {
    int32_t  q_start_rad_q28[3];
    int32_t  q_end_rad_q28[3];
    uint32_t ticks;     /* duration; 0: no move */
    uint32_t elapsed;   /* ticks sampled so far */
} fw_traj_t;

/* Duration in ticks for a move within a speed and an acceleration limit:
 * max(min_ticks, 1.875*dq/v_max, sqrt(5.7735*dq/a_max)), dq the largest
 * joint change (a quintic's peak speed is 1.875 dq/T, its peak acceleration
 * 5.7735 dq/T^2). v_max_rad_s_q16 > 0; a_max_rad_s2_q16 <= 0: no acceleration
 * limit; rate_hz > 0. */
uint32_t fw_traj_ticks_for(const int32_t q_start_rad_q28[3],
                           const int32_t q_end_rad_q28[3],
                           int32_t v_max_rad_s_q16, int32_t a_max_rad_s2_q16,
                           uint32_t min_ticks, uint32_t rate_hz);

void fw_traj_start(fw_traj_t *t, const int32_t q_start_rad_q28[3],
                   const int32_t q_end_rad_q28[3], uint32_t ticks);

/* Advances one tick and writes the set point. Returns true while moving,
 * false once the end has been reached (q_out is then q_end). */
bool fw_traj_sample(fw_traj_t *t, int32_t q_out_rad_q28[3]);

#endif /* FW_TRAJ_H */
