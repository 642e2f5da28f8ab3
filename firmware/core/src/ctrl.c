/* ctrl.c: the controller's state machine and watchdogs: init, the timer
 * tick, the control step, state transitions and faults, the encoder's
 * sequence and plausibility checks, the limits looked at every step, and the
 * counters the port reports. No wire format here (proto.c has it). */
#include "fw/ctrl.h"

#include "fw/fixed.h"

#include <stddef.h>
#include <string.h>

#include "ctrl_internal.h"
#include "fw/assert.h"
#include "fw/grav.h"

/* A duration in control ticks, rounded to nearest; a non-zero duration is
 * at least one tick (0 stays 0: "off" where the field allows it). */
static uint32_t ms_to_ticks(uint32_t ms, uint32_t rate_hz)
{
    if (ms == 0u) {
        return 0u;
    }
    const uint64_t t = ((uint64_t)ms * rate_hz + 500u) / 1000u;
    return t == 0u ? 1u : (t > UINT32_MAX ? UINT32_MAX : (uint32_t)t);
}

void fw_ctrl_init(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c)
{
    FW_ASSERT(cfg != NULL && c != NULL);
    FW_ASSERT(fw_ctrl_cfg_check(cfg, NULL, 0) == 0u); /* rate_hz > 0 among others */
    memset(c, 0, sizeof *c);
    c->state = FW_STATE_BOOT;
    c->prm = cfg->params;
    for (int j = 0; j < 3; j++) {
        /* derived here, so that it always matches the rate it runs at */
        c->prm.pid[j].d_alpha_q16 = fw_pid_alpha_q16(c->prm.d_filter_hz[j], cfg->rate_hz);
        fw_pid_reset(&c->pid[j]);
    }
    c->tk.min_move = ms_to_ticks(cfg->min_move_ms, cfg->rate_hz);
    c->tk.goal_timeout = ms_to_ticks(cfg->goal_timeout_ms, cfg->rate_hz);
    c->tk.status_divider = cfg->rate_hz / cfg->status_hz;
    c->tk.encoder_timeout = ms_to_ticks(cfg->encoder_timeout_ms, cfg->rate_hz);
    c->tk.following_error = ms_to_ticks(cfg->following_error_ms, cfg->rate_hz);
    c->tk.saturation = ms_to_ticks(cfg->saturation_ms, cfg->rate_hz);
    c->tk.host_timeout = ms_to_ticks(cfg->host_timeout_ms, cfg->rate_hz);
}

/* ---- counters ------------------------------------------------------------ */

void fw_ctrl_reject(fw_ctrl_t *c, uint32_t *cause)
{
    c->cnt.frames_rejected++;
    (*cause)++;
}

void fw_ctrl_count_undecodable(fw_ctrl_t *c)
{
    FW_ASSERT(c != NULL);
    c->cnt.frames_rx++;
    fw_ctrl_reject(c, &c->cnt.bad_format);
}

void fw_ctrl_count_send_error(fw_ctrl_t *c)
{
    FW_ASSERT(c != NULL);
    c->cnt.send_errors++;
}

void fw_ctrl_count_deadline_miss(fw_ctrl_t *c)
{
    FW_ASSERT(c != NULL);
    c->cnt.deadline_misses++;
}

/* ---- state machine ------------------------------------------------------- */

void fw_ctrl_hold_here(fw_ctrl_t *c)
{
    memcpy(c->q_sp_rad_q28, c->q_meas_rad_q28, sizeof c->q_sp_rad_q28);
    fw_traj_start(&c->traj, c->q_meas_rad_q28, c->q_meas_rad_q28, 0);
    c->line = false;
    c->following_ticks = 0;
    c->saturated_ticks = 0;
    c->streaming = false;
    for (int j = 0; j < 3; j++) {
        fw_pid_reset(&c->pid[j]);
    }
}

void fw_ctrl_enter(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, fw_state_t s, fw_outbox_t *out)
{
    c->state = s;   /* first: the abort below reports the state it led to */
    if (s == FW_STATE_ENABLED) {
        fw_ctrl_hold_here(c);
        return;
    }
    const uint8_t why = s == FW_STATE_FAULT ? FW_REASON_FAULT : FW_REASON_WRONG_STATE;
    fw_motion_stop_line_check(cfg, c, out, why);
    fw_motion_end_goal(cfg, c, out, FW_GOAL_ABORTED, why);
    /* the move stops with its goal: a line's trajectory runs in its path
     * parameter, which must not outlive it (a line whose check ended in
     * the step that faulted started there, fuzz/corpus's
     * line_accepted_then_faulted) */
    if (c->line) {
        c->line = false;
        fw_traj_start(&c->traj, c->q_sp_rad_q28, c->q_sp_rad_q28, 0);
    }
    /* a lockstep resend of this tick must not replay the torque from
     * before the stop */
    c->tau_nm_q16[0] = c->tau_nm_q16[1] = c->tau_nm_q16[2] = 0;
    fw_proto_cache_torque(cfg, c);
}

/* A category-0 stop, raised before the step computes its torque, so that
 * the frame of the detecting tick already carries zero torque and the brake
 * request. Latched until CLEAR_FAULT; only a running arm can fault. */
void fw_ctrl_raise_fault(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, fw_fault_t f, fw_outbox_t *out)
{
    if (c->state != FW_STATE_ENABLED) {
        return;
    }
    c->fault = f;
    c->cnt.faults++;
    fw_ctrl_enter(cfg, c, FW_STATE_FAULT, out);
}

fw_cmd_result_t fw_ctrl_command(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, uint8_t code,
                                fw_outbox_t *out)
{
    fw_cmd_result_t r = FW_CMD_OK;
    switch (code) {
    case FW_CMD_ENABLE:
        if (c->state == FW_STATE_IDLE) {
            fw_ctrl_enter(cfg, c, FW_STATE_ENABLED, out);
        } else if (c->state != FW_STATE_ENABLED) {
            r = FW_CMD_WRONG_STATE;   /* BOOT included: no feedback to hold yet */
        }
        break;
    case FW_CMD_DISABLE:
        if (c->state == FW_STATE_ENABLED) {
            fw_ctrl_enter(cfg, c, FW_STATE_IDLE, out);
        } else if (c->state != FW_STATE_IDLE) {
            r = FW_CMD_WRONG_STATE;
        }
        break;
    case FW_CMD_CLEAR_FAULT:
        if (c->state == FW_STATE_FAULT || c->state == FW_STATE_ESTOP) {
            c->fault = FW_FAULT_NONE;
            fw_ctrl_enter(cfg, c, c->have_encoder ? FW_STATE_IDLE : FW_STATE_BOOT, out);
        } else if (c->state != FW_STATE_IDLE) {
            r = FW_CMD_WRONG_STATE;
        }
        break;
    default:
        r = FW_CMD_UNKNOWN_COMMAND;
        break;
    }
    if (r == FW_CMD_WRONG_STATE) {
        fw_ctrl_reject(c, &c->cnt.wrong_state);
    } else if (r != FW_CMD_OK) {
        fw_ctrl_reject(c, &c->cnt.bad_value);
    }
    return r;
}

/* ---- watchdogs ----------------------------------------------------------- */

static int64_t abs64(int64_t v) { return v < 0 ? -v : v; }

/* The limits that look at one control step, in order of severity: a joint
 * beyond its limit, then a sustained following error, sustained
 * saturation, and streamed set points that stopped. */
static void check_limits(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, fw_outbox_t *out)
{
    bool following = false, saturated = false, beyond = false;
    for (int j = 0; j < 3; j++) {
        const int64_t e = (int64_t)c->q_sp_rad_q28[j] - c->q_meas_rad_q28[j];
        const int64_t q = c->q_meas_rad_q28[j];
        following |= abs64(e) > cfg->following_error_rad_q28;
        saturated |= c->pid[j].saturated;
        beyond |= q < (int64_t)cfg->kin.q_min_rad_q28[j] - cfg->joint_limit_margin_rad_q28 ||
                  q > (int64_t)cfg->kin.q_max_rad_q28[j] + cfg->joint_limit_margin_rad_q28;
    }
    c->following_ticks = following ? c->following_ticks + 1u : 0u;
    c->saturated_ticks = saturated ? c->saturated_ticks + 1u : 0u;
    c->ticks_since_stream++;
    if (beyond) {
        fw_ctrl_raise_fault(cfg, c, FW_FAULT_JOINT_LIMIT, out);
    } else if (c->tk.following_error != 0u && c->following_ticks >= c->tk.following_error) {
        fw_ctrl_raise_fault(cfg, c, FW_FAULT_FOLLOWING_ERROR, out);
    } else if (c->tk.saturation != 0u && c->saturated_ticks >= c->tk.saturation) {
        fw_ctrl_raise_fault(cfg, c, FW_FAULT_TORQUE_SATURATION, out);
    } else if (c->streaming && c->tk.host_timeout != 0u &&
               c->ticks_since_stream > c->tk.host_timeout) {
        fw_ctrl_raise_fault(cfg, c, FW_FAULT_HOST_TIMEOUT, out);
    }
}

/* ---- the control step ---------------------------------------------------- */

/* Feed-forward of the trajectory under way (fw/ff.h): the quintic's own
 * derivatives for joint moves, backward differences for Cartesian lines;
 * nothing for steps, streams and holds. */
static void add_feedforward(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, bool moving, bool line,
                            int32_t ff[3])
{
    if (!moving) {
        fw_ff_diff_reset(&c->ff_diff);
        return;
    }
    int32_t qd[3], qdd[3], tau[3];
    if (line) {
        fw_ff_reference_diff(&c->ff_diff, c->q_sp_rad_q28, cfg->rate_hz, qd, qdd);
    } else {
        fw_ff_reference_traj(&c->traj, cfg->rate_hz, qd, qdd);
    }
    fw_ff_torque(&c->prm.grav, &c->prm.ff, &cfg->kin, c->q_sp_rad_q28, qd, qdd, tau);
    for (int j = 0; j < 3; j++) {
        ff[j] = fw_add_sat_i32(ff[j], tau[j]);
    }
}

static void step(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, fw_outbox_t *out)
{
    bool moving = false;
    const bool line = c->line;      /* before the set point: a line's last sample ends it */
    bool checking = false;          /* a line goal's check holds the set point */
    if (c->state == FW_STATE_ENABLED) {
        checking = fw_motion_line_step(cfg, c, out);
        moving = checking ? false : fw_motion_next_set_point(cfg, c);
        check_limits(cfg, c, out);     /* may leave ENABLED */
    }
    if (c->state == FW_STATE_ENABLED) {
        int32_t ff[3] = {0, 0, 0};
        if (c->prm.grav_comp) {
            fw_grav_torque(&c->prm.grav, &cfg->kin, c->q_sp_rad_q28, ff);
        }
        if (c->prm.feedforward) {
            add_feedforward(cfg, c, moving, line, ff);
        }
        for (int j = 0; j < 3; j++) {
            c->tau_nm_q16[j] = fw_pid_step(&c->prm.pid[j], &c->pid[j], c->q_sp_rad_q28[j],
                                           c->q_meas_rad_q28[j], ff[j], cfg->rate_hz);
        }
        /* a goal paused by a line's check is not settled there */
        fw_motion_track_goal(cfg, c, moving || checking, out);
    } else {
        c->tau_nm_q16[0] = c->tau_nm_q16[1] = c->tau_nm_q16[2] = 0;
    }
    fw_proto_send_torque(cfg, c, out);
    c->steps++;
    fw_telemetry_after_step(cfg, c, out);
}

/* ---- feedback ------------------------------------------------------------ */

void fw_ctrl_encoder(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, uint8_t tick,
                     const int32_t q_rad_q28[3], fw_outbox_t *out)
{
    /* The tick is the control loop's alive counter. */
    if (c->have_encoder) {
        const uint32_t gap = (tick + FW_ENC_TICK_MOD - c->enc_tick) % FW_ENC_TICK_MOD;
        if (gap == 0u) {
            fw_ctrl_reject(c, &c->cnt.bad_sequence);     /* repeated: never applied twice */
            if (cfg->lockstep && c->answered) {
                fw_proto_push(c, out, &c->last_torque);  /* a resend: answer again */
            }
            return;
        }
        if (gap > FW_ENC_TICK_MOD / 2u) {
            fw_ctrl_reject(c, &c->cnt.bad_sequence);     /* stale or out of order */
            if (++c->encoder_stale_run < cfg->encoder_stale_limit) {
                return;
            }
            /* the sender's count restarted: fault, and follow the new count */
            fw_ctrl_raise_fault(cfg, c, FW_FAULT_ENCODER_SEQUENCE, out);
        } else if (gap > 1u) {
            c->cnt.encoder_lost += gap - 1u;
            if (cfg->lockstep) {
                /* lockstep never skips a tick: the plant stepped without us */
                fw_ctrl_raise_fault(cfg, c, FW_FAULT_ENCODER_SEQUENCE, out);
            }
        }
        /* a gap of n ticks allows n times the per-tick change */
        const int64_t jump_limit = (int64_t)cfg->encoder_jump_rad_q28 *
                                   (int64_t)(gap > FW_ENC_TICK_MOD / 2u ? 1u : gap);
        for (int j = 0; j < 3; j++) {
            if (cfg->encoder_jump_rad_q28 > 0 &&
                abs64((int64_t)q_rad_q28[j] - c->q_meas_rad_q28[j]) > jump_limit) {
                fw_ctrl_raise_fault(cfg, c, FW_FAULT_ENCODER_JUMP, out);
            }
        }
    }
    c->encoder_stale_run = 0;
    c->enc_tick = tick;
    memcpy(c->q_meas_rad_q28, q_rad_q28, sizeof c->q_meas_rad_q28);
    c->ticks_since_encoder = 0;
    c->answered = false;
    if (!c->have_encoder) {
        c->have_encoder = true;
        fw_ctrl_hold_here(c);
        if (c->state == FW_STATE_BOOT) {
            c->state = FW_STATE_IDLE;   /* an e-stop before feedback stays latched */
        }
    }
    if (cfg->lockstep) {
        step(cfg, c, out);
    }
}

/* ---- the timer ----------------------------------------------------------- */

void fw_ctrl_tick(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, fw_outbox_t *out)
{
    FW_ASSERT(cfg != NULL && c != NULL && out != NULL && out->count <= FW_OUTBOX_MAX);
    c->ticks++;
    if (cfg->lockstep) {
        /* the plant's encoder frames are the clock (fw/ctrl.h); on a bus
         * model the timer still runs the watchdog of their arrival */
        if (cfg->sim_clock && c->have_encoder) {
            c->ticks_since_encoder++;
            if (c->ticks_since_encoder > c->tk.encoder_timeout && c->state == FW_STATE_ENABLED) {
                fw_ctrl_raise_fault(cfg, c, FW_FAULT_ENCODER_TIMEOUT, out);
                fw_proto_push(c, out, &c->last_torque);   /* zero torque and the brake, now */
            }
        }
        return;
    }
    if (c->have_encoder) {
        c->ticks_since_encoder++;
        if (c->ticks_since_encoder > c->tk.encoder_timeout) {
            fw_ctrl_raise_fault(cfg, c, FW_FAULT_ENCODER_TIMEOUT, out);
        }
        step(cfg, c, out);
    }
    fw_telemetry_after_tick(cfg, c, out);
}

uint32_t fw_ctrl_quiet_ticks(const fw_ctrl_cfg_t *cfg, const fw_ctrl_t *c)
{
    FW_ASSERT(cfg != NULL && c != NULL);
    if (!cfg->lockstep) {
        return 0u;
    }
    if (!cfg->sim_clock || !c->have_encoder || c->state != FW_STATE_ENABLED) {
        return UINT32_MAX;
    }
    /* the encoder timeout trips on the tick that takes ticks_since_encoder past it */
    return c->ticks_since_encoder >= c->tk.encoder_timeout
               ? 0u : c->tk.encoder_timeout - c->ticks_since_encoder;
}

/* ---- the CAN controller ------------------------------------------------------ */

void fw_ctrl_on_bus_state(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, fw_bus_state_t state,
                          fw_outbox_t *out)
{
    FW_ASSERT(cfg != NULL && c != NULL && out != NULL);
    const fw_bus_state_t was = c->bus_state;
    c->bus_state = state;
    if (state == was) {
        return;
    }
    if (state == FW_BUS_PASSIVE) {
        c->cnt.bus_passive++;
    } else if (state == FW_BUS_OFF) {
        c->cnt.bus_off++;
        if (c->state == FW_STATE_ENABLED) {
            fw_ctrl_raise_fault(cfg, c, FW_FAULT_BUS_OFF, out);
            fw_proto_push(c, out, &c->last_torque);   /* goes out when the bus takes it again */
        }
    }
}

/* ---- parameters in force ------------------------------------------------- */

fw_param_result_t fw_ctrl_set_param(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, uint8_t joint,
                                    uint8_t param, uint32_t value_q16, uint32_t *active_q16)
{
    FW_ASSERT(cfg != NULL && c != NULL && active_q16 != NULL);
    const fw_param_result_t r = fw_param_set(cfg, &c->prm, joint, param, value_q16);
    if (fw_param_get(&c->prm, joint, param, active_q16) != FW_PARAM_OK) {
        *active_q16 = 0;
    }
    return r;
}

fw_param_result_t fw_ctrl_get_param(const fw_ctrl_cfg_t *cfg, const fw_ctrl_t *c, uint8_t joint,
                                    uint8_t param, uint32_t *value_q16)
{
    FW_ASSERT(cfg != NULL && c != NULL && value_q16 != NULL);
    const fw_param_result_t r = fw_param_get(&c->prm, joint, param, value_q16);
    if (r != FW_PARAM_OK) {
        *value_q16 = 0;
    }
    return r;
}
