/*
 * fuzz/fuzz_ctrl.c: libFuzzer harness over the firmware's frame handler
 * (fw_ctrl_on_frame) and timer (fw_ctrl_tick), built with
 * -fsanitize=fuzzer,address,undefined by mk/fuzz.mk (`make fuzz`).
 *
 * Configuration: fw_ctrl_cfg_default(), the TOML defaults the stack runs
 * with, every watchdog on (encoder jump, following error, saturation, host
 * timeout, joint-limit margin > 0). Two input bytes vary it (make_cfg());
 * one bit switches the watchdogs off, to reach what they would otherwise
 * stop first (unless FUZZ_CTRL_WATCHDOGS=on is in the environment: then
 * every input runs with them on), and every variant must pass
 * fw_ctrl_cfg_check().
 *
 * Input: the two configuration bytes, then a program of operations that drive
 * one fw_ctrl_t on the test harness (tests/harness; see run_op()): raw frames of any
 * id, flags and length 0..64; well-formed frames of each kind this firmware
 * receives; encoder frames that follow the set point (so that goals are
 * reached and the PID runs near its operating point); bursts of ticks
 * (lockstep on nodes 8..15 runs on a bus model's clock: its timer runs the
 * encoder watchdog); reports of the CAN controller's state
 * (fw_ctrl_on_bus_state). The outbox is drained before every call, as the
 * port does.
 *
 * After every call the invariants of fw/ctrl.h are checked (check()); a
 * violation is a failed TH_CHECK, which prints what failed and aborts:
 * libFuzzer reports a crash and saves the input as an artefact. Besides "no
 * crash, no UB", they are: the state is a valid fw_state_t and changes only
 * by a transition of the header's state machine caused by the frame (or
 * tick) that allows it; every emitted frame is a well-formed frame of ours;
 * torques in every TORQUE_SETPOINT are within the effort limit in force
 * (PARAM_SET's, below the ceiling), and zero with the brake outside ENABLED;
 * the outbox holds <= FW_OUTBOX_MAX frames; counters never decrease;
 * frames_rx counts every frame and frames_rejected at most one per frame,
 * and it is the sum of its causes; another node's frame changes nothing but
 * frames_rx; a rejected frame changes no control state; outside ENABLED the
 * set point, trajectory and PID states stay put; the tunables stay within
 * their documented ranges; the outbox, drained after every call, never
 * overflows (outbox_overflow stays 0: FW_OUTBOX_MAX suffices for the worst
 * call).
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "arm.h"
#include "fw/ctrl.h"
#include "fw/ctrl_cfg.h"
#include "harness/check.h"
#include "harness/harness.h"

#define MAX_TICKS_PER_INPUT 4000u    /* keeps every input fast */

/* ---- input reader ------------------------------------------------------- */

typedef struct {
    const uint8_t *p;
    size_t n;
} input_t;

static uint8_t take8(input_t *in)
{
    if (in->n == 0u) {
        return 0;
    }
    in->n--;
    return *in->p++;
}

static uint32_t take_le(input_t *in, unsigned bytes)
{
    uint32_t v = 0;
    for (unsigned b = 0; b < bytes; b++) {
        v |= (uint32_t)take8(in) << (8u * b);
    }
    return v;
}

/* ---- configuration ------------------------------------------------------ */

static bool g_watchdogs_always_on; /* FUZZ_CTRL_WATCHDOGS=on */
static bool g_bus_state_call;      /* check() after fw_ctrl_on_bus_state, not a tick */

static void make_cfg(fw_ctrl_cfg_t *cfg, uint8_t b0, uint8_t b1)
{
    static const int32_t effort_q16[4] = {
        TH_Q(3000.0, 16), TH_Q(10.0, 16), TH_Q(0.5, 16), TH_Q(3276.0, 16)
    };
    static const uint32_t rates[4] = {1000, 10, 20000, 250};
    /* configs/: every watchdog on */
    th_cfg_default(cfg, (b0 & 1u) != 0u, (uint8_t)((b0 >> 1) & FW_NODE_MASK));
    /* lockstep on nodes 8..15 runs on a bus model's clock (the timer's watchdog on) */
    cfg->sim_clock = cfg->lockstep && (cfg->node_id & 8u) != 0u;
    cfg->params.grav_comp = (b0 & 0x20u) != 0u;
    cfg->rate_hz = rates[(b1 >> 3) & 3u];
    for (int j = 0; j < 3; j++) {
        fw_pid_cfg_t *pid = &cfg->params.pid[j];
        pid->d_on_measurement = (b0 & 0x40u) != 0u;
        pid->effort_nm_q16 = effort_q16[b1 & 3u];
        if (pid->i_clamp_nm_q16 > pid->effort_nm_q16) {
            pid->i_clamp_nm_q16 = pid->effort_nm_q16;
        }
        cfg->effort_max_nm_q16[j] = pid->effort_nm_q16;
        cfg->params.d_filter_hz[j] = (b1 & 4u) != 0u ? cfg->rate_hz / 4u : 0u;
    }
    if ((b0 & 0x80u) != 0u) { /* short timers: reach every timeout quickly */
        cfg->encoder_timeout_ms = 3;
        cfg->goal_timeout_ms = 200;
        cfg->settle_ticks = 3;
        cfg->min_move_ms = 5;
        const uint32_t hz = cfg->rate_hz / 7u;
        cfg->status_hz = hz < 1u ? 1u : (hz > 1000u ? 1000u : hz);
        cfg->trace_divider = 1;
        cfg->reach_tol_m_q24 = TH_Q(0.05, 24);
    }
    if ((b1 & 0x20u) != 0u) {
        cfg->trace_divider = 0;
    }
    if ((b1 & 0x40u) != 0u && !g_watchdogs_always_on) {
        /* watchdogs off (the margin at its widest) */
        cfg->encoder_jump_rad_q28 = 0;
        cfg->following_error_ms = 0;
        cfg->saturation_ms = 0;
        cfg->host_timeout_ms = 0;
        cfg->joint_limit_margin_rad_q28 = TH_Q(1.0, 28);
    }
    if ((b1 & 0x80u) != 0u) { /* a floor the elbow can meet, no shell tolerance */
        cfg->kin.z_min_m_q24 = TH_Q(0.5, 24);
        cfg->kin.shell_tol_m_q24 = 0;
    }
    fw_cfg_problem_t why[1];
    TH_CHECK(fw_ctrl_cfg_check(cfg, why, 1) == 0u, "harness configuration refused: %s %s",
              why[0].field, why[0].reason);
}

/* ---- invariants --------------------------------------------------------- */

static bool ours(const fw_ctrl_cfg_t *cfg, uint32_t id)
{
    return (id & FW_NODE_MASK) == (cfg->node_id & FW_NODE_MASK);
}

/* f is a frame the handler hands to a handler (ours or e-stop broadcast,
 * classic standard data frame, right length); *base gets its base id. */
static bool accepted_frame(const fw_ctrl_cfg_t *cfg, const fw_can_frame_t *f, uint32_t *base)
{
    *base = f->id & ~FW_NODE_MASK;
    const bool bcast = *base == ARM_ESTOP_FRAME_ID && (f->id & FW_NODE_MASK) == 0u;
    uint8_t want;
    return (ours(cfg, f->id) || bcast) && th_rx_length(*base, &want) && f->flags == 0u &&
           f->len == want;
}

static void check_params(const fw_ctrl_cfg_t *cfg, const fw_ctrl_t *c)
{
    const fw_ctrl_params_t *p = &c->prm;
    for (int j = 0; j < 3; j++) {
        const fw_pid_cfg_t *pid = &p->pid[j];
        TH_CHECK(pid->effort_nm_q16 > 0 && pid->effort_nm_q16 <= cfg->effort_max_nm_q16[j],
                  "joint %d effort %d, ceiling %d", j, pid->effort_nm_q16,
                  cfg->effort_max_nm_q16[j]);
        TH_CHECK(pid->i_clamp_nm_q16 >= 0 && pid->i_clamp_nm_q16 <= pid->effort_nm_q16,
                  "joint %d i_clamp %d effort %d", j, pid->i_clamp_nm_q16, pid->effort_nm_q16);
        TH_CHECK(pid->p_q16 >= 0 && pid->p_q16 <= FW_GAIN_MAX_Q16 && pid->i_q16 >= 0 &&
                  pid->i_q16 <= FW_GAIN_MAX_Q16 && pid->d_q16 >= 0 &&
                  pid->d_q16 <= FW_GAIN_MAX_Q16, "joint %d gains %d %d %d", j, pid->p_q16,
                  pid->i_q16, pid->d_q16);
        TH_CHECK(pid->d_alpha_q16 > 0 && pid->d_alpha_q16 <= 65536, "joint %d alpha %d", j,
                  pid->d_alpha_q16);
        TH_CHECK(p->d_filter_hz[j] <= cfg->rate_hz / 2u, "joint %d filter %u Hz", j,
                  p->d_filter_hz[j]);
    }
    TH_CHECK(p->grav.m_ee_kg_q16 >= 0 && p->grav.m_ee_kg_q16 <= (200 << 16), "payload %d",
              p->grav.m_ee_kg_q16);
    TH_CHECK(p->max_speed_rad_s_q16 > 0 && p->max_speed_rad_s_q16 <= (20 << 16), "speed %d",
              p->max_speed_rad_s_q16);
}

/* The state machine's edges (fw/ctrl.h) and what may cause each. f: the
 * frame handed in, NULL for a tick. */
static void check_transition(const fw_ctrl_cfg_t *cfg, const fw_ctrl_t *b, const fw_ctrl_t *c,
                             const fw_can_frame_t *f)
{
    if (b->state == c->state) {
        return;
    }
    const fw_state_t from = b->state, to = c->state;
    if (to == FW_STATE_FAULT) { /* a watchdog or limit: a tick or a frame, from ENABLED */
        TH_CHECK(from == FW_STATE_ENABLED && c->fault != FW_FAULT_NONE,
                  "FAULT entered from %d with fault %d", from, c->fault);
        uint32_t b_id;
        TH_CHECK(f == NULL || accepted_frame(cfg, f, &b_id),
                  "FAULT entered by a frame the handler must drop: id 0x%x", f->id);
        return;
    }
    TH_CHECK(f != NULL, "tick moved %d -> %d", from, to);
    uint32_t base;
    TH_CHECK(accepted_frame(cfg, f, &base),
              "state %d -> %d by a frame the handler must drop: id 0x%x flags %u len %u", from,
              to, f->id, f->flags, f->len);
    switch (to) {
    case FW_STATE_ESTOP:
        TH_CHECK(base == ARM_ESTOP_FRAME_ID && (f->data[0] & 1u) == 1u,
                  "ESTOP entered by id 0x%x data0 %u", f->id, f->data[0]);
        break;
    case FW_STATE_IDLE:
        TH_CHECK((from == FW_STATE_BOOT && base == ARM_ENCODER_FEEDBACK_FRAME_ID) ||
                  (from == FW_STATE_ENABLED && base == ARM_COMMAND_FRAME_ID &&
                   f->data[0] == FW_CMD_DISABLE) ||
                  ((from == FW_STATE_FAULT || from == FW_STATE_ESTOP) &&
                   base == ARM_COMMAND_FRAME_ID && f->data[0] == FW_CMD_CLEAR_FAULT),
                  "IDLE entered from %d by id 0x%x data0 %u", from, f->id, f->data[0]);
        break;
    case FW_STATE_ENABLED:
        TH_CHECK(from == FW_STATE_IDLE && base == ARM_COMMAND_FRAME_ID &&
                  f->data[0] == FW_CMD_ENABLE, "ENABLED entered from %d by id 0x%x data0 %u",
                  from, f->id, f->data[0]);
        break;
    case FW_STATE_BOOT: /* CLEAR_FAULT of an e-stop that came before any encoder frame */
        TH_CHECK(from == FW_STATE_ESTOP && !c->have_encoder && base == ARM_COMMAND_FRAME_ID &&
                  f->data[0] == FW_CMD_CLEAR_FAULT, "BOOT entered from %d by id 0x%x", from,
                  f->id);
        break;
    default:
        TH_CHECK(false, "state %d -> %d by a frame (id 0x%x)", from, to, f->id);
    }
}

static void check_outbox(const fw_ctrl_cfg_t *cfg, const fw_ctrl_t *b, const fw_ctrl_t *c,
                         const fw_outbox_t *out, unsigned *torque_frames)
{
    TH_CHECK(out->count <= FW_OUTBOX_MAX, "outbox count %u", out->count);
    *torque_frames = 0;
    for (unsigned k = 0; k < out->count; k++) {
        const fw_can_frame_t *o = &out->frame[k];
        const uint32_t base = o->id & ~FW_NODE_MASK;
        uint8_t want;
        TH_CHECK(ours(cfg, o->id) && th_tx_length(base, &want) && o->len == want &&
                  o->flags == 0u, "emitted frame %u: id 0x%x len %u flags %u", k, o->id, o->len,
                  o->flags);
        if (base != ARM_TORQUE_SETPOINT_FRAME_ID) {
            continue;
        }
        (*torque_frames)++;
        const struct arm_torque_setpoint_t t = th_torque(o);
        const int32_t tau[3] = {t.tq_tau0, t.tq_tau1, t.tq_tau2};
        for (int j = 0; j < 3; j++) {
            /* the effort limit in force when the frame was computed: now, or
             * (a lockstep resend repeats the cached frame) before this call;
             * never merely the boot ceiling */
            const int32_t active = b->prm.pid[j].effort_nm_q16 > c->prm.pid[j].effort_nm_q16
                                       ? b->prm.pid[j].effort_nm_q16 : c->prm.pid[j].effort_nm_q16;
            const int32_t lim = th_effort_wire(active);
            TH_CHECK(lim <= th_effort_wire(cfg->effort_max_nm_q16[j]),
                      "active limit %d above the ceiling", lim);
            TH_CHECK(tau[j] >= -lim && tau[j] <= lim, "torque %d of joint %d beyond its active "
                      "effort limit %d", tau[j], j, lim);
        }
        TH_CHECK(t.tq_brake == 1u || c->state == FW_STATE_ENABLED,
                  "brake released in state %d", c->state);
        TH_CHECK(c->state == FW_STATE_ENABLED ||
                  (t.tq_brake == 1u && tau[0] == 0 && tau[1] == 0 && tau[2] == 0),
                  "state %d (outside ENABLED) but TORQUE_SETPOINT tick %u brake %u "
                  "tau %d %d %d (0.1 N*m)", c->state, t.tq_tick, t.tq_brake, tau[0], tau[1],
                  tau[2]);
        TH_CHECK(t.tq_tick == c->enc_tick, "torque tick %u, encoder tick %u", t.tq_tick,
                  c->enc_tick);
    }
}

static bool same_control(const fw_ctrl_t *a, const fw_ctrl_t *b)
{
    return memcmp(a->q_sp_rad_q28, b->q_sp_rad_q28, sizeof a->q_sp_rad_q28) == 0 &&
           memcmp(&a->traj, &b->traj, sizeof a->traj) == 0 && a->line == b->line &&
           memcmp(a->pid, b->pid, sizeof a->pid) == 0;
}

static void check(const fw_ctrl_cfg_t *cfg, const fw_ctrl_t *b, const fw_ctrl_t *c,
                  const fw_outbox_t *out, const fw_can_frame_t *f)
{
    TH_CHECK(c->state >= FW_STATE_BOOT && c->state <= FW_STATE_ESTOP, "state %d", c->state);
    TH_CHECK((unsigned)c->fault <= 255u, "fault %d", c->fault);  /* FS_FAULT is 8 bits */
    TH_CHECK(c->state != FW_STATE_FAULT || c->fault != FW_FAULT_NONE, "FAULT without a fault");
    TH_CHECK(c->fault == FW_FAULT_NONE || c->state == FW_STATE_FAULT ||
              c->state == FW_STATE_ESTOP, "fault %d in state %d", c->fault, c->state);
    check_transition(cfg, b, c, f);
    /* BOOT only before the first encoder frame; IDLE and ENABLED only after
     * it (an e-stop may come at any time, so ESTOP may lack feedback) */
    TH_CHECK(c->state != FW_STATE_BOOT || !c->have_encoder, "BOOT with an encoder reading");
    TH_CHECK(c->have_encoder || c->state == FW_STATE_BOOT || c->state == FW_STATE_ESTOP,
              "state %d without any encoder frame", c->state);
    TH_CHECK(!c->goal_active || c->state == FW_STATE_ENABLED, "goal active in state %d",
              c->state);
    TH_CHECK(!c->line || c->state == FW_STATE_ENABLED, "a line move in state %d (was %d)",
              c->state, b->state);

    /* counters: at most one rejection per frame, and one more when a control
     * step (an encoder frame's in lockstep, a tick's in real time) ends a
     * Cartesian line's check with REJECTED (motion.c counts the line goal's
     * refusal then) */
    const unsigned line_ended = b->line_check.active && !c->line_check.active ? 1u : 0u;
    TH_CHECK(c->cnt.frames_rx == b->cnt.frames_rx + (f != NULL ? 1u : 0u),
              "frames_rx %u -> %u", b->cnt.frames_rx, c->cnt.frames_rx);
    TH_CHECK(c->cnt.frames_rejected >= b->cnt.frames_rejected &&
              c->cnt.frames_rejected - b->cnt.frames_rejected <= (f != NULL ? 1u : 0u) + line_ended,
              "frames_rejected %u -> %u", b->cnt.frames_rejected, c->cnt.frames_rejected);
    TH_CHECK(c->cnt.frames_rejected == c->cnt.bad_length + c->cnt.unknown_id +
                  c->cnt.bad_format + c->cnt.bad_value + c->cnt.wrong_state +
                  c->cnt.bad_sequence,
              "frames_rejected %u is not the sum of its causes", c->cnt.frames_rejected);
    TH_CHECK(c->cnt.encoder_lost >= b->cnt.encoder_lost, "encoder_lost decreased");
    TH_CHECK(c->cnt.deadline_misses == b->cnt.deadline_misses &&
              c->cnt.send_errors == b->cnt.send_errors, "the port's counters changed by a frame");
    TH_CHECK(c->cnt.outbox_overflow == 0u, "outbox overflowed (%u frames dropped)",
              c->cnt.outbox_overflow);
    TH_CHECK(c->steps >= b->steps && c->ticks >= b->ticks, "steps/ticks decreased");

    unsigned torque_frames;
    check_outbox(cfg, b, c, out, &torque_frames);
    check_params(cfg, c);

    uint32_t base = 0;
    if (f != NULL) {
        const bool accepted = accepted_frame(cfg, f, &base);
        const bool is_encoder = accepted && base == ARM_ENCODER_FEEDBACK_FRAME_ID;
        /* lockstep answers an encoder frame with one torque frame (or none,
         * if it refuses the frame as stale); nothing else sends torque */
        TH_CHECK(torque_frames <= (cfg->lockstep && is_encoder ? 1u : 0u),
                  "%u torque frames for id 0x%x (lockstep %d)", torque_frames, f->id,
                  cfg->lockstep);
        const bool bcast = (f->id & ~FW_NODE_MASK) == ARM_ESTOP_FRAME_ID &&
                           (f->id & FW_NODE_MASK) == 0u;
        if (!ours(cfg, f->id) && !bcast) {
            /* another arm's frame: nothing but frames_rx may change */
            fw_ctrl_t expect = *b;
            expect.cnt.frames_rx = c->cnt.frames_rx;
            TH_CHECK(memcmp(&expect, c, sizeof expect) == 0 && out->count == 0u,
                      "frame for another node (id 0x%x) changed the controller", f->id);
        }
        /* a rejected frame is never applied; a run of them may trip a
         * watchdog (FAULT), which enter() handles like any fault. An
         * encoder frame's step that ends a Cartesian line's check with
         * REJECTED counts the line goal's refusal (motion.c), not the
         * frame's: that step ran, as it must. */
        const bool line_refused_in_step = is_encoder && line_ended;
        if (c->cnt.frames_rejected != b->cnt.frames_rejected && c->state != FW_STATE_FAULT &&
            !line_refused_in_step) {
            TH_CHECK(c->state == b->state && same_control(b, c) &&
                      c->goal_active == b->goal_active && c->goal_id == b->goal_id &&
                      memcmp(&c->prm, &b->prm, sizeof c->prm) == 0,
                      "rejected frame id 0x%x changed the control state", f->id);
        }
        if (!accepted) {
            TH_CHECK(c->state == b->state && same_control(b, c) && out->count == 0u &&
                      memcmp(&c->prm, &b->prm, sizeof c->prm) == 0 &&
                      c->have_encoder == b->have_encoder,
                      "dropped frame id 0x%x flags %u len %u had an effect", f->id, f->flags,
                      f->len);
        }
    } else {
        /* a tick, or a report of the controller's state (g_bus_state_call): the
         * only torque frame besides a real-time step's is the one a fault sends
         * at once (the sim clock's encoder watchdog, a bus-off) */
        const bool tripped = b->state == FW_STATE_ENABLED && c->state == FW_STATE_FAULT;
        const unsigned want = g_bus_state_call || cfg->lockstep
                                  ? (tripped ? 1u : 0u) : (c->have_encoder ? 1u : 0u);
        TH_CHECK(torque_frames == want, "%u torque frames for a %s", torque_frames,
                  g_bus_state_call ? "bus state" : "tick");
        TH_CHECK(c->ticks == b->ticks + (g_bus_state_call ? 0u : 1u), "ticks %u -> %u", b->ticks,
                  c->ticks);
        TH_CHECK(!tripped || c->fault == (g_bus_state_call ? FW_FAULT_BUS_OFF : c->fault),
                  "a bus state raised fault %d", c->fault);
    }
    /* outside ENABLED the set point, trajectory and PID states stay put
     * (the first encoder frame sets the set point to the measured joints) */
    if (b->state != FW_STATE_ENABLED && c->state != FW_STATE_ENABLED && b->have_encoder) {
        TH_CHECK(same_control(b, c), "set point/trajectory/PID changed in state %d -> %d",
                  b->state, c->state);
    }
}

/* ---- driver ------------------------------------------------------------- */

typedef struct {
    th_t th;
    uint32_t ticks_left;
} run_t;

static void feed(run_t *r, const fw_can_frame_t *f)
{
    const fw_ctrl_t before = r->th.c;
    th_feed(&r->th, f);
    check(&r->th.cfg, &before, &r->th.c, &r->th.out, f);
}

static void tick(run_t *r, uint32_t n)
{
    for (uint32_t k = 0; k < n && r->ticks_left > 0u; k++, r->ticks_left--) {
        const fw_ctrl_t before = r->th.c;
        th_tick(&r->th, 1);
        check(&r->th.cfg, &before, &r->th.c, &r->th.out, NULL);
    }
}

/* An encoder frame; follow: the joints are where the set point is (plus
 * a small input-chosen offset), else taken from the input. */
static void encoder(run_t *r, input_t *in, bool follow, uint8_t tick_step)
{
    const th_t *g = &r->th;
    int32_t q[3];
    for (int j = 0; j < 3; j++) {
        q[j] = follow ? th_wire_q16(g->c.q_sp_rad_q28[j]) + (int8_t)take8(in)
                      : (int32_t)(take_le(in, 3) << 13) >> 13;  /* 19-bit signed */
    }
    const fw_can_frame_t f = th_encoder_frame(g, th_enc_tick(g->c.enc_tick + tick_step), q[0],
                                               q[1], q[2]);
    feed(r, &f);
}

static void run_op(run_t *r, input_t *in)
{
    static const uint32_t rx_bases[8] = {
        ARM_ESTOP_FRAME_ID, ARM_ENCODER_FEEDBACK_FRAME_ID, ARM_JOINT_TARGET_FRAME_ID,
        ARM_CART_GOAL_FRAME_ID, ARM_COMMAND_FRAME_ID, ARM_PARAM_SET_FRAME_ID,
        ARM_PARAM_GET_FRAME_ID, ARM_TORQUE_SETPOINT_FRAME_ID
    };
    const uint8_t op = take8(in);
    fw_can_frame_t f;
    memset(&f, 0, sizeof f);
    switch (op >> 5) {
    case 0:
    case 1: { /* a raw frame: any flags, id, length 0..64, data */
        f.flags = (uint8_t)(take8(in) & 0x0Fu);
        f.id = (f.flags & FW_CAN_FLAG_EXTENDED) != 0u ? take_le(in, 4) & 0x1FFFFFFFu
                                                      : take_le(in, 2) & 0x7FFu;
        f.len = (uint8_t)(take8(in) % (FW_CAN_MAX_LEN + 1u));
        for (unsigned k = 0; k < f.len; k++) {
            f.data[k] = take8(in);
        }
        feed(r, &f);
        break;
    }
    case 2:
    case 3: { /* a well-formed frame of one kind, to our node (or e-stop broadcast) */
        const uint32_t base = rx_bases[op & 7u];
        f.id = base | ((op & 8u) != 0u && base == ARM_ESTOP_FRAME_ID
                       ? 0u : (r->th.cfg.node_id & FW_NODE_MASK));
        if (!th_rx_length(base, &f.len)) {
            f.len = 8;
        }
        for (unsigned k = 0; k < f.len; k++) {
            f.data[k] = take8(in);
        }
        feed(r, &f);
        break;
    }
    case 4: /* encoder: next tick, same tick (a resend) or a gap */
        encoder(r, in, (op & 16u) != 0u, (uint8_t)(op & 7u));
        break;
    case 5: /* a command (or e-stop) with the right encoding */
        f = (op & 3u) == 0u ? th_estop_frame(&r->th, 1)
                            : th_command_frame(&r->th, (uint8_t)(op & 3u), take8(in));
        feed(r, &f);
        break;
    case 6: /* a burst of ticks, or (28..31) a report of the controller's state */
        if ((op & 31u) >= 28u) {
            const fw_ctrl_t before = r->th.c;
            r->th.out.count = 0;
            const fw_bus_state_t st = (fw_bus_state_t)((op & 3u) == 3u ? FW_BUS_OFF : (op & 3u));
            fw_ctrl_on_bus_state(&r->th.cfg, &r->th.c, st, &r->th.out);
            g_bus_state_call = true;
            check(&r->th.cfg, &before, &r->th.c, &r->th.out, NULL);
            g_bus_state_call = false;
        } else {
            tick(r, (uint32_t)(op & 31u) + 1u);
        }
        break;
    default: /* a long run: steps a move to its end, with a following plant */
        for (uint32_t k = 0; k < (uint32_t)(op & 31u) * 16u + 1u && r->ticks_left > 0u; k++) {
            if (r->th.cfg.lockstep) {
                r->ticks_left--;
                input_t none = {NULL, 0};
                encoder(r, &none, true, 1);
            } else {
                input_t none = {NULL, 0};
                if (k % 2u == 0u && (op & 16u) == 0u) {
                    encoder(r, &none, true, 1);
                }
                tick(r, 1);
            }
        }
        break;
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerInitialize(int *argc, char ***argv);

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    const char *w = getenv("FUZZ_CTRL_WATCHDOGS");
    g_watchdogs_always_on = w != NULL && strcmp(w, "on") == 0;
    if (g_watchdogs_always_on) {
        fprintf(stderr, "fuzz_ctrl: every watchdog on for every input\n");
    }
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    input_t in = {data, size};
    static run_t r; /* large; static keeps it off the fuzzer's stack */
    const uint8_t b0 = take8(&in), b1 = take8(&in);
    fw_ctrl_cfg_t cfg;
    make_cfg(&cfg, b0, b1);
    th_start(&r.th, &cfg);
    r.ticks_left = MAX_TICKS_PER_INPUT;
    check_params(&r.th.cfg, &r.th.c);
    while (in.n > 0u) {
        run_op(&r, &in);
    }
    return 0;
}
