/*
 * fw/ctrl.h: the joint controller, its state machine and its CAN protocol,
 * hardware-free.
 *
 * Owns the firmware's state: the latest encoder reading, the trajectory,
 * three PID loops, the active goal, the tunable parameters and the counters.
 * Frames come in through fw_ctrl_on_frame(); frames to send go out through an
 * outbox the caller drains to its CAN port after every call.
 *
 * Two timing modes (fw_ctrl_cfg_t.lockstep):
 *   real time  the port calls fw_ctrl_tick() at rate_hz on a monotonic timer;
 *              each tick uses the latest encoder frame.
 *   lockstep   every new ENCODER_FEEDBACK frame runs one control step and is
 *              answered by a TORQUE_SETPOINT carrying the same tick; a repeated
 *              tick is answered again with the same frame (idempotent), so the
 *              plant may resend after a loss. fw_ctrl_tick() only ages timers.
 *
 * State machine (FS_STATE): BOOT -(first encoder frame)-> IDLE
 * -(COMMAND ENABLE)-> ENABLED -(DISABLE)-> IDLE; any -(ESTOP)-> ESTOP;
 * ENABLED -(detected fault)-> FAULT; FAULT/ESTOP -(CLEAR_FAULT)-> IDLE.
 * Outside ENABLED the torque is zero and the brake is requested.
 *
 * The boot configuration (fw_ctrl_cfg_t) is const; the parameters a host may
 * tune over CAN (gains, filter, gravity compensation, feed-forward, payload,
 * speed) are a copy inside the state (fw_ctrl_params_t), changed only
 * between two steps.
 *
 * Counters only grow (they wrap on the wire). Not thread-safe: one caller.
 */
#ifndef FW_CTRL_H
#define FW_CTRL_H

#include <stdbool.h>
#include <stdint.h>

#include "fw/can_frame.h"
#include "fw/ff.h"
#include "fw/grav.h"
#include "fw/kin.h"
#include "fw/pid.h"
#include "fw/traj.h"

/* States; the numbers go on the wire (FS_STATE in dbc/arm.dbc). */
typedef enum {
    FW_STATE_BOOT = 0,    /* no encoder frame seen yet */
    FW_STATE_IDLE = 1,    /* zero torque, brake */
    FW_STATE_ENABLED = 2, /* tracking the set point */
    FW_STATE_FAULT = 3,   /* latched: zero torque, brake */
    FW_STATE_ESTOP = 4    /* zero torque, brake */
} fw_state_t;

/* Faults; the numbers go on the wire (FS_FAULT in dbc/arm.dbc, whose value
 * table is this list: tests/protocol checks they agree). Never renumber. */
typedef enum {
    FW_FAULT_NONE = 0,
    FW_FAULT_ENCODER_TIMEOUT = 1,   /* real time: no encoder frame for the timeout */
    FW_FAULT_ENCODER_SEQUENCE = 2,  /* stale ticks in a row; lockstep: a skipped tick */
    FW_FAULT_ENCODER_JUMP = 3,      /* a joint moved faster than physically plausible */
    FW_FAULT_FOLLOWING_ERROR = 4,   /* |set point - position| over the limit, sustained */
    FW_FAULT_JOINT_LIMIT = 5,       /* a measured joint beyond its limit + margin */
    FW_FAULT_TORQUE_SATURATION = 6, /* a joint at its effort limit, sustained */
    FW_FAULT_HOST_TIMEOUT = 7       /* streamed set points stopped */
} fw_fault_t;

/* Goal status values (GS_STATUS) and extra reasons beyond fw_kin_reason_t. */
typedef enum {
    FW_GOAL_NONE = 0, FW_GOAL_ACCEPTED = 1, FW_GOAL_REJECTED = 2,
    FW_GOAL_REACHED = 3, FW_GOAL_ABORTED = 4
} fw_goal_status_t;
#define FW_REASON_WRONG_STATE 6u  /* not ENABLED (GS_STATE says where it is) */
#define FW_REASON_TIMEOUT     7u
#define FW_REASON_FAULT       8u  /* a fault ended the goal (GS_FAULT names it) */
/* JOINT_TARGET frames are answered with GOAL_STATUS ids 224 + JT_SEQ. */
#define FW_JOINT_TARGET_ID_BASE 224u

/* Tunable parameters (PS_PARAM); numbers go on the wire. */
typedef enum {
    FW_PARAM_P = 0, FW_PARAM_I = 1, FW_PARAM_D = 2, FW_PARAM_I_CLAMP = 3,
    FW_PARAM_EFFORT_LIMIT = 4, FW_PARAM_D_FILTER_HZ = 5, FW_PARAM_D_ON_MEASUREMENT = 6,
    FW_PARAM_GRAVITY_COMP = 7, FW_PARAM_PAYLOAD_KG = 8, FW_PARAM_MAX_SPEED = 9,
    FW_PARAM_FEEDFORWARD = 10,
    FW_PARAM_COUNT = 11
} fw_param_t;

typedef enum {
    FW_PARAM_OK = 0, FW_PARAM_OUT_OF_RANGE = 1, FW_PARAM_UNKNOWN = 2,
    FW_PARAM_BAD_JOINT = 3, FW_PARAM_WRONG_STATE = 4
} fw_param_result_t;

/* COMMAND codes (CMD_CODE); COMMAND_ACK also answers ESTOP, with code 0. */
typedef enum { FW_CMD_ESTOP_ACK = 0, FW_CMD_ENABLE = 1, FW_CMD_DISABLE = 2,
               FW_CMD_CLEAR_FAULT = 3 } fw_cmd_t;

/* The largest gain a host may set (N*m/rad, N*m/(rad*s), N*m*s/rad). */
#define FW_GAIN_MAX_Q16 ((int32_t)30000 << 16)

typedef struct {
    fw_pid_cfg_t  pid[3];
    uint32_t      d_filter_hz[3];   /* 0: no filter (as reported back) */
    fw_grav_cfg_t grav;
    bool          grav_comp;
    fw_ff_cfg_t   ff;               /* link inertias of the feed-forward (fw/ff.h) */
    bool          feedforward;      /* velocity and acceleration feed-forward of moves */
    int32_t       max_speed_rad_s_q16;
} fw_ctrl_params_t;

typedef struct {
    fw_kin_cfg_t kin;
    fw_ctrl_params_t params;        /* initial values of the tunables */
    int32_t  effort_max_nm_q16[3];  /* hard ceiling for EFFORT_LIMIT */
    uint32_t rate_hz;               /* control rate, e.g. 1000 */
    uint8_t  node_id;               /* 0..15, low bits of every arbitration id */
    bool     lockstep;
    uint32_t min_move_ticks;
    int32_t  max_accel_rad_s2_q16;  /* joint acceleration limit of moves; <= 0: none */
    int32_t  reach_tol_m_q24;       /* goal reached inside this distance... */
    uint32_t settle_ticks;          /* ...for this many consecutive ticks */
    uint32_t goal_timeout_ticks;    /* after acceptance; then ABORTED */
    uint32_t trace_divider;         /* SETPOINT_TRACE every N steps (0: off) */
    uint32_t status_divider;        /* FW_STATUS every N ticks */
    uint32_t encoder_timeout_ticks; /* real time: no encoder frame -> FAULT */
    /* watchdogs and limits; a zero tick count disables the check */
    int32_t  encoder_jump_rad_q28;  /* largest plausible change per tick */
    uint32_t encoder_stale_limit;   /* stale encoder frames in a row -> FAULT */
    int32_t  following_error_rad_q28;
    uint32_t following_error_ticks;
    int32_t  joint_limit_margin_rad_q28;
    uint32_t saturation_ticks;
    uint32_t host_timeout_ticks;    /* streamed JOINT_TARGETs must come this often */
} fw_ctrl_cfg_t;

/* Counters only grow (libcanard style). frames_rejected is the sum of the
 * bad_* and wrong_state causes. */
typedef struct {
    uint32_t frames_rx;         /* every frame handed in */
    uint32_t frames_rejected;   /* ours, and not applied */
    uint32_t bad_length;        /* DLC does not match the DBC */
    uint32_t unknown_id;        /* an id of this node that the DBC does not define */
    uint32_t bad_format;        /* extended id, RTR, FD or error frame */
    uint32_t bad_value;         /* a signal outside its range or meaning */
    uint32_t wrong_state;       /* not allowed in this state */
    uint32_t bad_sequence;      /* repeated, stale or out-of-order control frames */
    uint32_t encoder_lost;      /* tick gaps seen in ENCODER_FEEDBACK */
    uint32_t deadline_misses;   /* reported by the port */
    uint32_t faults;            /* transitions into FAULT */
} fw_ctrl_counters_t;

typedef struct {
    fw_state_t state;
    fw_fault_t fault;
    fw_ctrl_counters_t cnt;
    fw_ctrl_params_t prm;
    /* feedback */
    bool     have_encoder;
    uint8_t  enc_tick;
    int32_t  q_meas_rad_q28[3];
    uint32_t ticks_since_encoder;
    uint32_t encoder_stale_run;
    /* watchdogs */
    uint32_t following_ticks;
    uint32_t saturated_ticks;
    bool     streaming;         /* the last JOINT_TARGET was STREAM */
    uint8_t  stream_seq;
    uint32_t ticks_since_stream;
    /* control */
    int32_t  q_sp_rad_q28[3];
    fw_traj_t traj;             /* joint move, or the path parameter of a line */
    bool     line;              /* Cartesian line: traj.q_*[0] is s in Q28 */
    int32_t  line_from_m_q24[3];
    fw_kin_branch_t line_branch;
    fw_pid_state_t pid[3];
    fw_ff_diff_t ff_diff;       /* set points of a Cartesian line, for its feed-forward */
    int32_t  tau_nm_q16[3];
    uint32_t steps;             /* control steps run */
    uint32_t ticks;             /* timer ticks (real time) or steps (lockstep) */
    uint32_t status_count;      /* heartbeats sent: selects the FW_COUNTERS page */
    /* goal */
    bool     goal_active;
    uint8_t  goal_id;
    int32_t  goal_m_q24[3];
    uint32_t goal_elapsed;
    uint32_t goal_settled;
    /* the last goal status, repeated with every heartbeat so that a host
     * that missed it (a late reader) still learns how its goal ended */
    bool     have_goal_status;
    fw_can_frame_t last_goal_status;
    /* lockstep answer cache */
    bool     answered;
    fw_can_frame_t last_torque;
} fw_ctrl_t;

#define FW_OUTBOX_MAX 12
typedef struct {
    fw_can_frame_t frame[FW_OUTBOX_MAX];
    uint8_t count;
} fw_outbox_t;

void fw_ctrl_init(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c);

/* Hands in one received frame; frames to send are appended to out. */
void fw_ctrl_on_frame(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c,
                      const fw_can_frame_t *f, fw_outbox_t *out);

/* The port got something off the bus that is not a CAN frame at all (an
 * undecodable datagram): counted as received and rejected (bad_format). */
void fw_ctrl_count_undecodable(fw_ctrl_t *c);

/* One timer tick (rate_hz). Runs a control step in real time mode. */
void fw_ctrl_tick(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, fw_outbox_t *out);

/* Sets one tunable parameter (value unsigned Q16, as PS_VALUE) and returns
 * the result; *active_q16 receives the value now in force. Also what a
 * PARAM_SET frame does. */
fw_param_result_t fw_ctrl_set_param(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, uint8_t joint,
                                    uint8_t param, uint32_t value_q16, uint32_t *active_q16);
fw_param_result_t fw_ctrl_get_param(const fw_ctrl_cfg_t *cfg, const fw_ctrl_t *c, uint8_t joint,
                                    uint8_t param, uint32_t *value_q16);

#endif /* FW_CTRL_H */
