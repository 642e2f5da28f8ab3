/* harness/harness.c: the firmware core on a test harness (harness/harness.h). */
#include "harness/harness.h"

#include <string.h>

#include "fw/fixed.h"
#include "harness/check.h"

/* ---- configuration and start -------------------------------------------- */

void th_cfg_default(fw_ctrl_cfg_t *cfg, bool lockstep, uint8_t node_id)
{
    fw_ctrl_cfg_default(cfg);
    cfg->lockstep = lockstep;
    cfg->node_id = node_id;
}

void th_start(th_t *r, const fw_ctrl_cfg_t *cfg)
{
    memset(r, 0, sizeof *r);
    r->cfg = *cfg;
    fw_ctrl_init(&r->cfg, &r->c);
    TH_CHECK(r->c.state == FW_STATE_BOOT, "state %d", (int)r->c.state);
}

void th_boot(th_t *r, const fw_ctrl_cfg_t *cfg, int32_t q0_rad_q16, int32_t q1_rad_q16,
              int32_t q2_rad_q16)
{
    th_start(r, cfg);
    th_encoder(r, 0, q0_rad_q16, q1_rad_q16, q2_rad_q16);
    TH_CHECK(r->c.state == FW_STATE_IDLE, "state %d", (int)r->c.state);
}

void th_up(th_t *r, bool lockstep)
{
    fw_ctrl_cfg_t cfg;
    th_cfg_default(&cfg, lockstep, 1);
    th_boot(r, &cfg, TH_HOME_Q0_RAD_Q16, TH_HOME_Q1_RAD_Q16, TH_HOME_Q2_RAD_Q16);
}

/* ---- calls into the core ------------------------------------------------- */

void th_feed(th_t *r, const fw_can_frame_t *f)
{
    memset(&r->out, 0, sizeof r->out);
    fw_ctrl_on_frame(&r->cfg, &r->c, f, &r->out);
    TH_CHECK(r->out.count <= FW_OUTBOX_MAX, "outbox count %u", r->out.count);
}

void th_send(th_t *r, uint32_t base, const uint8_t *data, uint8_t len)
{
    fw_can_frame_t f = th_frame(r, base);
    f.len = len;
    if (len > 0u) {
        memcpy(f.data, data, len);
    }
    th_feed(r, &f);
}

void th_tick(th_t *r, uint32_t n)
{
    for (uint32_t k = 0; k < n; k++) {
        memset(&r->out, 0, sizeof r->out);
        fw_ctrl_tick(&r->cfg, &r->c, &r->out);
        r->ticks++;
        TH_CHECK(r->out.count <= FW_OUTBOX_MAX, "outbox count %u", r->out.count);
    }
}

/* ---- frames in ------------------------------------------------------------ */

fw_can_frame_t th_frame(const th_t *r, uint32_t base)
{
    fw_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = base | (r->cfg.node_id & FW_NODE_MASK);
    return f;
}

/* f, whose data the codec packed (n: what pack returned), with its DBC length */
static fw_can_frame_t packed(fw_can_frame_t f, int n, uint8_t dbc_len)
{
    TH_CHECK(n == (int)dbc_len, "id 0x%x: %d bytes packed, the DBC says %u", f.id, n, dbc_len);
    f.len = dbc_len;
    return f;
}

fw_can_frame_t th_encoder_frame(const th_t *r, uint8_t tick, int32_t q0_rad_q16,
                                 int32_t q1_rad_q16, int32_t q2_rad_q16)
{
    const struct arm_encoder_feedback_t m = {.enc_tick = tick, .enc_q0 = q0_rad_q16,
                                             .enc_q1 = q1_rad_q16, .enc_q2 = q2_rad_q16};
    fw_can_frame_t f = th_frame(r, ARM_ENCODER_FEEDBACK_FRAME_ID);
    const int n = arm_encoder_feedback_pack(f.data, &m, sizeof f.data);
    return packed(f, n, ARM_ENCODER_FEEDBACK_LENGTH);
}

fw_can_frame_t th_follow_frame(const th_t *r, uint8_t tick)
{
    const int32_t *q = r->c.q_sp_rad_q28;
    return th_encoder_frame(r, tick, th_wire_q16(q[0]), th_wire_q16(q[1]), th_wire_q16(q[2]));
}

fw_can_frame_t th_joint_target_frame(const th_t *r, int32_t q0_rad_q16, int32_t q1_rad_q16,
                                      int32_t q2_rad_q16, uint8_t mode, uint8_t seq)
{
    const struct arm_joint_target_t m = {.jt_q0 = q0_rad_q16, .jt_q1 = q1_rad_q16,
                                         .jt_q2 = q2_rad_q16, .jt_mode = mode, .jt_seq = seq};
    fw_can_frame_t f = th_frame(r, ARM_JOINT_TARGET_FRAME_ID);
    const int n = arm_joint_target_pack(f.data, &m, sizeof f.data);
    return packed(f, n, ARM_JOINT_TARGET_LENGTH);
}

fw_can_frame_t th_goal_frame(const th_t *r, double x_m, double y_m, double z_m, uint8_t id,
                              uint8_t branch, bool line, uint8_t move_time)
{
    const struct arm_cart_goal_t m = {
        .goal_x = (int16_t)(x_m * TH_GOAL_PER_M), .goal_y = (int16_t)(y_m * TH_GOAL_PER_M),
        .goal_z = (int16_t)(z_m * TH_GOAL_PER_M), .goal_id = id, .goal_branch = branch,
        .goal_line = line ? 1u : 0u, .goal_move_time = move_time,
    };
    fw_can_frame_t f = th_frame(r, ARM_CART_GOAL_FRAME_ID);
    const int n = arm_cart_goal_pack(f.data, &m, sizeof f.data);
    return packed(f, n, ARM_CART_GOAL_LENGTH);
}

fw_can_frame_t th_command_frame(const th_t *r, uint8_t code, uint8_t seq)
{
    const struct arm_command_t m = {.cmd_code = code, .cmd_seq = seq};
    fw_can_frame_t f = th_frame(r, ARM_COMMAND_FRAME_ID);
    const int n = arm_command_pack(f.data, &m, sizeof f.data);
    return packed(f, n, ARM_COMMAND_LENGTH);
}

fw_can_frame_t th_estop_frame(const th_t *r, uint8_t request)
{
    const struct arm_estop_t m = {.estop_request = request};
    fw_can_frame_t f = th_frame(r, ARM_ESTOP_FRAME_ID);
    const int n = arm_estop_pack(f.data, &m, sizeof f.data);
    return packed(f, n, ARM_ESTOP_LENGTH);
}

fw_can_frame_t th_param_set_frame(const th_t *r, uint8_t seq, uint8_t joint, uint8_t param,
                                   uint32_t value_q16)
{
    const struct arm_param_set_t m = {.ps_seq = seq, .ps_joint = joint, .ps_param = param,
                                      .ps_value = value_q16};
    fw_can_frame_t f = th_frame(r, ARM_PARAM_SET_FRAME_ID);
    const int n = arm_param_set_pack(f.data, &m, sizeof f.data);
    return packed(f, n, ARM_PARAM_SET_LENGTH);
}

fw_can_frame_t th_param_get_frame(const th_t *r, uint8_t seq, uint8_t joint, uint8_t param)
{
    const struct arm_param_get_t m = {.pg_seq = seq, .pg_joint = joint, .pg_param = param};
    fw_can_frame_t f = th_frame(r, ARM_PARAM_GET_FRAME_ID);
    const int n = arm_param_get_pack(f.data, &m, sizeof f.data);
    return packed(f, n, ARM_PARAM_GET_LENGTH);
}

/* ---- senders -------------------------------------------------------------- */

void th_encoder(th_t *r, uint8_t tick, int32_t q0_rad_q16, int32_t q1_rad_q16,
                 int32_t q2_rad_q16)
{
    const fw_can_frame_t f = th_encoder_frame(r, tick, q0_rad_q16, q1_rad_q16, q2_rad_q16);
    th_feed(r, &f);
}

void th_joint_target(th_t *r, int32_t q0_rad_q16, int32_t q1_rad_q16, int32_t q2_rad_q16,
                      uint8_t mode, uint8_t seq)
{
    const fw_can_frame_t f = th_joint_target_frame(r, q0_rad_q16, q1_rad_q16, q2_rad_q16, mode,
                                                    seq);
    th_feed(r, &f);
}

void th_goal(th_t *r, double x_m, double y_m, double z_m, uint8_t id, uint8_t branch, bool line,
              uint8_t move_time)
{
    const fw_can_frame_t f = th_goal_frame(r, x_m, y_m, z_m, id, branch, line, move_time);
    th_feed(r, &f);
}

uint8_t th_command(th_t *r, uint8_t code)
{
    const fw_can_frame_t f = th_command_frame(r, code, TH_COMMAND_SEQ);
    th_feed(r, &f);
    const fw_can_frame_t *a = th_sent(r, ARM_COMMAND_ACK_FRAME_ID);
    TH_CHECK(a != NULL, "no COMMAND_ACK for code %u", code);
    struct arm_command_ack_t m;
    memset(&m, 0, sizeof m);
    if (a != NULL) {
        TH_CHECK(arm_command_ack_unpack(&m, a->data, a->len) == 0, "len %u", a->len);
    }
    TH_CHECK(m.ca_state == (uint8_t)r->c.state, "COMMAND_ACK state %u, state %d", m.ca_state,
              (int)r->c.state);
    return m.ca_result;
}

/* ---- frames out ----------------------------------------------------------- */

const fw_can_frame_t *th_sent(const th_t *r, uint32_t base)
{
    for (unsigned k = 0; k < r->out.count; k++) {
        if ((r->out.frame[k].id & ~FW_NODE_MASK) == base) {
            return &r->out.frame[k];
        }
    }
    return NULL;
}

void th_goal_status(const th_t *r, uint8_t *status, uint8_t *reason)
{
    *status = 0xFF;
    *reason = 0xFF;
    for (unsigned k = 0; k < r->out.count; k++) {
        const fw_can_frame_t *f = &r->out.frame[k];
        if ((f->id & ~FW_NODE_MASK) == ARM_GOAL_STATUS_FRAME_ID) {
            struct arm_goal_status_t m;
            TH_CHECK(arm_goal_status_unpack(&m, f->data, f->len) == 0, "len %u", f->len);
            *status = m.gs_status;
            *reason = m.gs_reason;
        }
    }
}

struct arm_torque_setpoint_t th_torque(const fw_can_frame_t *f)
{
    struct arm_torque_setpoint_t t;
    memset(&t, 0, sizeof t);
    TH_CHECK(arm_torque_setpoint_unpack(&t, f->data, f->len) == 0, "len %u", f->len);
    return t;
}

void th_check_torque_frames(const th_t *r)
{
    for (unsigned k = 0; k < r->out.count; k++) {
        const fw_can_frame_t *f = &r->out.frame[k];
        if ((f->id & ~FW_NODE_MASK) != ARM_TORQUE_SETPOINT_FRAME_ID) {
            continue;
        }
        const struct arm_torque_setpoint_t t = th_torque(f);
        const int32_t tau[3] = {t.tq_tau0, t.tq_tau1, t.tq_tau2};
        for (int j = 0; j < 3; j++) {
            const int32_t lim = th_effort_wire(r->cfg.effort_max_nm_q16[j]);
            TH_CHECK(tau[j] >= -lim && tau[j] <= lim, "joint %d torque %d, ceiling %d (0.1 N*m)",
                      j, tau[j], lim);
            if (r->c.state != FW_STATE_ENABLED) {
                TH_CHECK(tau[j] == 0, "joint %d torque %d in state %d", j, tau[j],
                          (int)r->c.state);
            }
        }
        TH_CHECK(r->c.state == FW_STATE_ENABLED || t.tq_brake == 1u, "brake %u in state %d",
                  t.tq_brake, (int)r->c.state);
    }
}

/* ---- the DBC's facts ------------------------------------------------------ */

/* The frames of each direction (the DBC's transmitters), by message name. */
#define RX_FRAMES(X) X(ESTOP) X(ENCODER_FEEDBACK) X(JOINT_TARGET) X(CART_GOAL) X(COMMAND) \
                     X(PARAM_SET) X(PARAM_GET)
#define TX_FRAMES(X) X(TORQUE_SETPOINT) X(GOAL_STATUS) X(PARAM_ACK) X(SETPOINT_TRACE) \
                     X(COMMAND_ACK) X(FW_STATUS) X(FW_COUNTERS)
#define LENGTH_OF(name) case ARM_##name##_FRAME_ID: *len = ARM_##name##_LENGTH; return true;

bool th_rx_length(uint32_t base, uint8_t *len)
{
    switch (base) {
    RX_FRAMES(LENGTH_OF)
    default: return false;
    }
}

bool th_tx_length(uint32_t base, uint8_t *len)
{
    switch (base) {
    TX_FRAMES(LENGTH_OF)
    default: return false;
    }
}

int32_t th_wire_q16(int32_t q_rad_q28)
{
    const int64_t v = fw_rshift_round_i64(q_rad_q28, TH_ENC_SHIFT);
    return (int32_t)(v < TH_ENC_MIN_RAD_Q16 ? TH_ENC_MIN_RAD_Q16
                                         : (v > TH_ENC_MAX_RAD_Q16 ? TH_ENC_MAX_RAD_Q16 : v));
}

int32_t th_effort_wire(int32_t effort_nm_q16)
{
    const int64_t v = ((int64_t)effort_nm_q16 * TH_TORQUE_PER_NM + 32768) / 65536;
    return (int32_t)(v > INT16_MAX ? INT16_MAX : v);
}

uint8_t th_enc_tick(uint32_t n) { return (uint8_t)(n % FW_ENC_TICK_MOD); }
