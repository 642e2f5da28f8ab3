/*
 * fuzz/ctrl_testhook.c: a test-only C face of fw_ctrl for Python's ctypes
 * (tests/support/ctrl.py: the frame storm, the shells, the protocol facts),
 * built as build/libctrl_testhook.so and linked against build/libfwcore.so,
 * so that the code under test is the shared core the other Python tests
 * load, and Python never mirrors fw_ctrl_cfg_t / fw_ctrl_t (their layouts
 * change with the firmware).
 *
 * Ownership: the caller allocates ctrl_cfg_sizeof() and ctrl_sizeof() bytes
 * (ctypes.create_string_buffer) and passes them to every call.
 *
 * Frames out are written as packed records of CTRL_REC_SIZE bytes:
 *   id u32 little-endian, len u8, flags u8, data[64]
 * and every call returns how many records it wrote (the outbox count).
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "fw/ctrl.h"
#include "fw/ctrl_cfg.h"

#define CTRL_REC_SIZE (4u + 1u + 1u + FW_CAN_MAX_LEN)

size_t ctrl_cfg_sizeof(void) { return sizeof(fw_ctrl_cfg_t); }
size_t ctrl_sizeof(void) { return sizeof(fw_ctrl_t); }
size_t ctrl_rec_size(void) { return CTRL_REC_SIZE; }
unsigned ctrl_outbox_max(void) { return FW_OUTBOX_MAX; }

/* The default configuration (fw_ctrl_cfg_default(): configs/) in lockstep
 * or real time for node 0..FW_NODE_MASK, and a controller freshly
 * initialised from it (state BOOT). */
void ctrl_make_default(fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, int lockstep, unsigned node_id)
{
    fw_ctrl_cfg_default(cfg);
    cfg->lockstep = lockstep != 0;
    cfg->node_id = (uint8_t)(node_id & FW_NODE_MASK);
    fw_ctrl_init(cfg, c);
}

/* Sets element elem of the configuration field `name` (fw/ctrl_cfg.h) to a
 * nano-SI value and restarts the controller on the new configuration:
 * 0, or -1 for an unknown field or a value out of range, -2 when the
 * configuration as a whole fails fw_ctrl_cfg_check (the controller is then
 * not restarted). */
int ctrl_cfg_set(fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, const char *name, unsigned elem,
                 int64_t value_nano)
{
    const unsigned id = fw_cfg_field_find(name);
    if (!fw_cfg_field_set(cfg, id, elem, value_nano)) {
        return -1;
    }
    if (fw_ctrl_cfg_check(cfg, NULL, 0) != 0u) {
        return -2;
    }
    fw_ctrl_init(cfg, c);
    return 0;
}

static int drain(const fw_outbox_t *ob, uint8_t *out, size_t out_cap)
{
    int n = 0;
    for (unsigned k = 0; k < ob->count && k < FW_OUTBOX_MAX; k++) {
        if (out == NULL || (size_t)(k + 1u) * CTRL_REC_SIZE > out_cap) {
            break;
        }
        uint8_t *r = out + (size_t)k * CTRL_REC_SIZE;
        const fw_can_frame_t *f = &ob->frame[k];
        for (unsigned b = 0; b < 4u; b++) {
            r[b] = (uint8_t)(f->id >> (8u * b));
        }
        r[4] = f->len;
        r[5] = f->flags;
        memcpy(r + 6, f->data, FW_CAN_MAX_LEN);
        n++;
    }
    return ob->count > FW_OUTBOX_MAX ? -1 : n; /* -1: the outbox overflowed */
}

/* Hands one frame to fw_ctrl_on_frame(); len is clamped to 64 (the struct's
 * capacity), data holds len bytes (may be NULL for len 0). */
int ctrl_on_frame(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, uint32_t id, unsigned flags,
                  unsigned len, const uint8_t *data, uint8_t *out, size_t out_cap)
{
    fw_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = id;
    f.flags = (uint8_t)flags;
    f.len = (uint8_t)(len > FW_CAN_MAX_LEN ? FW_CAN_MAX_LEN : len);
    if (data != NULL && f.len > 0u) {
        memcpy(f.data, data, f.len);
    }
    fw_outbox_t ob;
    memset(&ob, 0, sizeof ob);
    fw_ctrl_on_frame(cfg, c, &f, &ob);
    return drain(&ob, out, out_cap);
}

int ctrl_tick(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, uint8_t *out, size_t out_cap)
{
    fw_outbox_t ob;
    memset(&ob, 0, sizeof ob);
    fw_ctrl_tick(cfg, c, &ob);
    return drain(&ob, out, out_cap);
}

int ctrl_state(const fw_ctrl_t *c) { return (int)c->state; }
int ctrl_fault(const fw_ctrl_t *c) { return (int)c->fault; }
int ctrl_goal_active(const fw_ctrl_t *c) { return c->goal_active ? 1 : 0; }

/* frames_rx, frames_rejected, encoder_lost, deadline_misses,
 * outbox_overflow, send_errors */
void ctrl_counters(const fw_ctrl_t *c, uint32_t out[6])
{
    out[0] = c->cnt.frames_rx;
    out[1] = c->cnt.frames_rejected;
    out[2] = c->cnt.encoder_lost;
    out[3] = c->cnt.deadline_misses;
    out[4] = c->cnt.outbox_overflow;
    out[5] = c->cnt.send_errors;
}

/* The rejection counters by cause, in CAUSES order (tests/helpers/ctrl.py). */
void ctrl_causes(const fw_ctrl_t *c, uint32_t out[6])
{
    out[0] = c->cnt.bad_length;
    out[1] = c->cnt.unknown_id;
    out[2] = c->cnt.bad_format;
    out[3] = c->cnt.bad_value;
    out[4] = c->cnt.wrong_state;
    out[5] = c->cnt.bad_sequence;
}

/* The port's reports (fw/ctrl.h). */
void ctrl_report_send_error(fw_ctrl_t *c) { fw_ctrl_count_send_error(c); }
void ctrl_report_deadline_miss(fw_ctrl_t *c) { fw_ctrl_count_deadline_miss(c); }

/* fw_ctrl_on_frame with an outbox that already holds `prefill` frames (as
 * a port that did not drain it would pass): what the controller does when
 * the outbox is full. Returns the outbox count afterwards. */
int ctrl_on_frame_prefilled(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, uint32_t id, unsigned len,
                            const uint8_t *data, unsigned prefill)
{
    fw_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = id;
    f.len = (uint8_t)(len > FW_CAN_MAX_LEN ? FW_CAN_MAX_LEN : len);
    if (data != NULL && f.len > 0u) {
        memcpy(f.data, data, f.len);
    }
    fw_outbox_t ob;
    memset(&ob, 0, sizeof ob);
    ob.count = (uint8_t)(prefill > FW_OUTBOX_MAX ? FW_OUTBOX_MAX : prefill);
    fw_ctrl_on_frame(cfg, c, &f, &ob);
    return ob.count;
}

void ctrl_set_point(const fw_ctrl_t *c, int32_t q_rad_q28[3])
{
    memcpy(q_rad_q28, c->q_sp_rad_q28, sizeof c->q_sp_rad_q28);
}

void ctrl_measured(const fw_ctrl_t *c, int32_t q_rad_q28[3])
{
    memcpy(q_rad_q28, c->q_meas_rad_q28, sizeof c->q_meas_rad_q28);
}

void ctrl_torque(const fw_ctrl_t *c, int32_t tau_nm_q16[3])
{
    memcpy(tau_nm_q16, c->tau_nm_q16, sizeof c->tau_nm_q16);
}

/* The control state as bytes, for equality checks: set point, trajectory,
 * Cartesian line, PID states, torques, the goal. Returns the size (the
 * bytes are written only if cap suffices). */
size_t ctrl_control_bytes(const fw_ctrl_t *c, uint8_t *buf, size_t cap)
{
    const size_t n = sizeof c->q_sp_rad_q28 + sizeof c->traj + sizeof c->line +
                     sizeof c->line_from_m_q24 + sizeof c->pid + sizeof c->tau_nm_q16 +
                     sizeof c->goal_active + sizeof c->goal_id + sizeof c->goal_m_q24;
    if (buf == NULL || cap < n) {
        return n;
    }
    size_t at = 0;
#define PUT(field) do { memcpy(buf + at, &c->field, sizeof c->field); at += sizeof c->field; } while (0)
    PUT(q_sp_rad_q28); PUT(traj); PUT(line); PUT(line_from_m_q24); PUT(pid);
    PUT(tau_nm_q16); PUT(goal_active); PUT(goal_id); PUT(goal_m_q24);
#undef PUT
    return at;
}

/* The tunable parameters in force, as bytes (see ctrl_control_bytes). */
size_t ctrl_params_bytes(const fw_ctrl_t *c, uint8_t *buf, size_t cap)
{
    if (buf != NULL && cap >= sizeof c->prm) {
        memcpy(buf, &c->prm, sizeof c->prm);
    }
    return sizeof c->prm;
}
