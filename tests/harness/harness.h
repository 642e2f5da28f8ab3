/*
 * harness.h: the firmware core on a test harness, for the C test programs (the
 * sanitised unit tests in tests/csan, the fuzz harness fuzz/fuzz_ctrl.c, the
 * tick benchmark bench/bench_tick.c).
 *
 * A th_t is one controller (fw_ctrl_t), the configuration it runs on and
 * its outbox. Frames go in built by the generated codec (build/gen/arm.h,
 * from dbc/arm.dbc): each builder packs one message for the harness's node with
 * its DBC length. Time passes only by th_tick(), the fake clock: n timer
 * ticks of fw_ctrl_tick(). What the core sent is read back from the outbox
 * with the codec, too.
 *
 * Every call that hands the core something (th_feed() and the senders built
 * on it, th_tick()) empties the outbox first, as a port that drains it after
 * every call, so r->out holds what that one call sent. The helpers check
 * what they rely on with TH_CHECK (harness/check.h): a pack that did not fill
 * its frame, an outbox beyond FW_OUTBOX_MAX, a missing or undecodable answer.
 *
 * The wire's units (the DBC's scales; tests/protocol/test_protocol_facts.py
 * checks the TH_* constants against it): joint angles in Q16 rad, 19-bit
 * signed (ENC_Q*, JT_Q*), positions in 0.1 mm (GOAL_*), torques in
 * 0.1 N*m (TQ_TAU*), encoder ticks modulo FW_ENC_TICK_MOD.
 *
 * Ownership: the caller owns the th_t (large: static, or in a test's frame);
 * no allocation, no statics. A harness runs on its own copy of the
 * configuration; a test may change r->cfg between calls (the core reads it
 * on every call). One thread.
 */
#ifndef TH_HARNESS_H
#define TH_HARNESS_H

#include <stdbool.h>
#include <stdint.h>

#include "arm.h"
#include "fw/ctrl.h"
#include "fw/ctrl_cfg.h"

/* v (a compile-time double) in Q(bits), rounded to nearest */
#define TH_Q(v, bits) ((int32_t)((v) * (double)(1LL << (bits)) + ((v) >= 0 ? 0.5 : -0.5)))

#define TH_ENC_SHIFT 12              /* Q28 rad -> ENC_Q*'s Q16 rad (scale 2^-16) */
#define TH_ENC_MIN_RAD_Q16 (-262144) /* ENC_Q*: 19-bit signed */
#define TH_ENC_MAX_RAD_Q16 262143
#define TH_GOAL_PER_M 10000.0        /* GOAL_X/Y/Z: scale 0.0001 m */
#define TH_TORQUE_PER_NM 10          /* TQ_TAU*: scale 0.1 N*m */
#define TH_COMMAND_SEQ 7u            /* CMD_SEQ of th_command(): any, the answer echoes it */

/* The home pose (0, 0.6, -1.2) rad, in the wire's Q16: th_up()'s first
 * encoder frame. */
#define TH_HOME_Q0_RAD_Q16 0
#define TH_HOME_Q1_RAD_Q16 39322
#define TH_HOME_Q2_RAD_Q16 (-78643)

typedef struct {
    fw_ctrl_cfg_t cfg;  /* the configuration the controller runs on */
    fw_ctrl_t c;
    fw_outbox_t out;    /* what the last call sent */
    uint32_t ticks;     /* the fake clock: timer ticks delivered by th_tick() */
} th_t;

/* ---- configuration and start -------------------------------------------- */

/* fw_ctrl_cfg_default() (configs/: every watchdog on, as armfw boots) in one
 * timing mode, for one node. */
void th_cfg_default(fw_ctrl_cfg_t *cfg, bool lockstep, uint8_t node_id);

/* A controller on a copy of cfg, freshly initialised (checked: BOOT), the
 * outbox empty and the clock at 0. cfg must pass fw_ctrl_cfg_check(). */
void th_start(th_t *r, const fw_ctrl_cfg_t *cfg);

/* th_start(), then the first encoder frame (tick 0) at q: IDLE (checked). */
void th_boot(th_t *r, const fw_ctrl_cfg_t *cfg, int32_t q0_rad_q16, int32_t q1_rad_q16,
              int32_t q2_rad_q16);

/* th_boot() on the default configuration of node 1 at the home pose. */
void th_up(th_t *r, bool lockstep);

/* ---- calls into the core ------------------------------------------------- */

/* Hands f in as it is (any id, flags, length). */
void th_feed(th_t *r, const fw_can_frame_t *f);

/* A frame of base id `base` to the harness's node with data[0..len) (len <= 64;
 * data may be NULL for len 0), handed in. */
void th_send(th_t *r, uint32_t base, const uint8_t *data, uint8_t len);

/* The fake clock: n timer ticks (fw_ctrl_tick()); r->out keeps the last one's frames. */
void th_tick(th_t *r, uint32_t n);

/* ---- frames in: built by the codec, for the harness's node -------------------- */

/* An empty frame (len 0, no flags) of base id `base` for the harness's node; to
 * another node: replace the id's low FW_NODE_ID_BITS. */
fw_can_frame_t th_frame(const th_t *r, uint32_t base);

/* ENCODER_FEEDBACK: tick (ENC_TICK) and joints in Q16 rad. */
fw_can_frame_t th_encoder_frame(const th_t *r, uint8_t tick, int32_t q0_rad_q16,
                                 int32_t q1_rad_q16, int32_t q2_rad_q16);
/* ENCODER_FEEDBACK of a plant that follows exactly: the joints at the set point. */
fw_can_frame_t th_follow_frame(const th_t *r, uint8_t tick);
/* JOINT_TARGET: joints in Q16 rad, mode (JT_MODE), sequence (JT_SEQ). */
fw_can_frame_t th_joint_target_frame(const th_t *r, int32_t q0_rad_q16, int32_t q1_rad_q16,
                                      int32_t q2_rad_q16, uint8_t mode, uint8_t seq);
/* CART_GOAL: the target in m (sent in the wire's 0.1 mm, truncated), goal id,
 * branch (GOAL_BRANCH), a Cartesian line or not, move time (GOAL_MOVE_TIME,
 * 0.2 s units; 0: the firmware's choice). */
fw_can_frame_t th_goal_frame(const th_t *r, double x_m, double y_m, double z_m, uint8_t id,
                              uint8_t branch, bool line, uint8_t move_time);
/* COMMAND: code (CMD_CODE), sequence (CMD_SEQ). */
fw_can_frame_t th_command_frame(const th_t *r, uint8_t code, uint8_t seq);
/* ESTOP: request (ESTOP_REQUEST, 0 or 1). */
fw_can_frame_t th_estop_frame(const th_t *r, uint8_t request);
/* PARAM_SET and PARAM_GET: sequence, joint, parameter (PS_PARAM), value Q16. */
fw_can_frame_t th_param_set_frame(const th_t *r, uint8_t seq, uint8_t joint, uint8_t param,
                                   uint32_t value_q16);
fw_can_frame_t th_param_get_frame(const th_t *r, uint8_t seq, uint8_t joint, uint8_t param);

/* ---- senders: a frame built as above and handed in ---------------------- */

void th_encoder(th_t *r, uint8_t tick, int32_t q0_rad_q16, int32_t q1_rad_q16,
                 int32_t q2_rad_q16);
void th_joint_target(th_t *r, int32_t q0_rad_q16, int32_t q1_rad_q16, int32_t q2_rad_q16,
                      uint8_t mode, uint8_t seq);
void th_goal(th_t *r, double x_m, double y_m, double z_m, uint8_t id, uint8_t branch, bool line,
              uint8_t move_time);
/* COMMAND code with TH_COMMAND_SEQ; returns the COMMAND_ACK's result
 * (CA_RESULT; checked: the ACK was sent and reports the state now). */
uint8_t th_command(th_t *r, uint8_t code);

/* ---- frames out: the last call's outbox ----------------------------------- */

/* The first frame of base id `base` in the outbox, or NULL. */
const fw_can_frame_t *th_sent(const th_t *r, uint32_t base);

/* The status (GS_STATUS) and reason (GS_REASON) of the outbox's last
 * GOAL_STATUS; 0xFF both when there is none. */
void th_goal_status(const th_t *r, uint8_t *status, uint8_t *reason);

/* A TORQUE_SETPOINT frame, decoded (checked). */
struct arm_torque_setpoint_t th_torque(const fw_can_frame_t *f);

/* Checks every TORQUE_SETPOINT in the outbox: torques within the effort
 * ceiling (cfg.effort_max_nm_q16), zero with the brake outside ENABLED. */
void th_check_torque_frames(const th_t *r);

/* ---- the DBC's facts ------------------------------------------------------ */

/* The DBC length of a frame this firmware receives (rx) or sends (tx), by
 * base id; false for any other id. */
bool th_rx_length(uint32_t base, uint8_t *len);
bool th_tx_length(uint32_t base, uint8_t *len);

/* A Q28 angle on the wire: Q16 rad, rounded to nearest (fw_rshift_round_i64)
 * and clamped to the signal's 19-bit range. */
int32_t th_wire_q16(int32_t q_rad_q28);

/* An effort limit on the wire, 0.1 N*m, rounded as the core rounds it and
 * clamped to the signal's 16-bit range. */
int32_t th_effort_wire(int32_t effort_nm_q16);

/* Any tick count as ENC_TICK (modulo FW_ENC_TICK_MOD). */
uint8_t th_enc_tick(uint32_t n);

#endif /* TH_HARNESS_H */
