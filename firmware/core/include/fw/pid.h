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
 * plus what a real drive adds: saturation at the joint's effort limit,
 * anti-windup (the integrator does not grow while the output is saturated in
 * the direction of the error), a first-order low-pass on the derivative, an
 * option to differentiate the measurement instead of the error (no kick when
 * the set point jumps), and a feed-forward torque (gravity compensation)
 * added before saturation.
 *
 * Gain changes are bumpless: the integrator stores torque (the sum of
 * i*dt*error), not the error integral, so a new i changes only what is added
 * from the next tick on. The caller applies new gains between two steps.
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
    int32_t d_alpha_q16;     /* derivative low-pass factor per tick, (0, 1] in Q16;
                                65536: no filtering */
    bool    d_on_measurement;/* D acts on -d(position)/dt instead of d(error)/dt */
} fw_pid_cfg_t;

typedef struct {
    int64_t i_term_nm_q44;   /* integral torque, Q44 for resolution at 1 kHz */
    int32_t prev_error_rad_q28;
    int32_t prev_position_rad_q28;
    int64_t d_filt_rad_q44;  /* filtered per-tick change, Q44 rad */
    bool    primed;          /* false until the first step: no derivative kick */
    bool    saturated;       /* last output hit the effort limit */
} fw_pid_state_t;

void fw_pid_reset(fw_pid_state_t *st);

/* One step. rate_hz: the loop rate (dt = 1/rate_hz), > 0. ff_nm_q16: a
 * feed-forward torque added to the PID output before saturation.
 * Returns the torque in N*m Q16, within [-effort, effort]. */
int32_t fw_pid_step(const fw_pid_cfg_t *cfg, fw_pid_state_t *st,
                    int32_t set_point_rad_q28, int32_t position_rad_q28,
                    int32_t ff_nm_q16, uint32_t rate_hz);

/* The low-pass factor for a derivative cut-off of cutoff_hz at rate_hz (a
 * cut-off above rate_hz counts as rate_hz):
 * alpha = w/(1+w) with w = 2*pi*fc/rate (backward Euler). cutoff_hz 0: none. */
int32_t fw_pid_alpha_q16(uint32_t cutoff_hz, uint32_t rate_hz);

#endif /* FW_PID_H */
