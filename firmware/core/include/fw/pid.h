/*
 * fw/pid.h: one joint's PID loop in fixed point, with the semantics of
 * control_toolbox::Pid as effort_controllers/JointPositionController uses it
 * (the seed's ROS set-up), so the seed's gain tables mean the same here:
 *
 *   error   = set point - position                      [rad]
 *   i_term += i * dt * error, clamped to [-i_clamp, i_clamp]   [N*m]
 *   d_error = (error - previous error) / dt              [rad/s]
 *   torque  = p * error + i_term + d * d_error           [N*m]
 *
 * plus what a real drive adds: saturation at the joint's effort limit and
 * anti-windup (the integrator does not grow while the output is saturated in
 * the direction of the error).
 *
 * Units and Q formats:
 *   gains    p_q16 N*m/rad, i_q16 N*m/(rad*s), d_q16 N*m*s/rad, all Q16
 *   i_clamp_nm_q16, effort_nm_q16, torques: N*m in Q16
 *   angles   rad in Q28 (as fw/kin.h)
 *
 * Config apart from state: the config is const during a step; no statics.
 */
#ifndef FW_PID_H
#define FW_PID_H

#include <stdbool.h>
#include <stdint.h>

typedef struct {
    int32_t p_q16;
    int32_t i_q16;
    int32_t d_q16;
    int32_t i_clamp_nm_q16;  /* >= 0; 0 disables the integral, as in ros_control */
    int32_t effort_nm_q16;   /* > 0: output saturation */
} fw_pid_cfg_t;

typedef struct {
    int64_t i_term_nm_q44;   /* integral torque, Q44 for resolution at 1 kHz */
    int32_t prev_error_rad_q28;
    bool    primed;          /* false until the first step: no derivative kick */
    bool    saturated;       /* last output hit the effort limit */
} fw_pid_state_t;

void fw_pid_reset(fw_pid_state_t *st);

/* One step. rate_hz: the loop rate (dt = 1/rate_hz), > 0.
 * Returns the torque in N*m Q16, within [-effort, effort]. */
int32_t fw_pid_step(const fw_pid_cfg_t *cfg, fw_pid_state_t *st,
                    int32_t set_point_rad_q28, int32_t position_rad_q28,
                    uint32_t rate_hz);

#endif /* FW_PID_H */
