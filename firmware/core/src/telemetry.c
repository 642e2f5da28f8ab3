/* telemetry.c: what the controller reports on its own, and when: the
 * heartbeat (FW_STATUS, the last goal status repeated for a late reader,
 * one FW_COUNTERS page in turn) every rate_hz / status_hz ticks (steps in
 * lockstep), and SETPOINT_TRACE every trace_divider steps. How each frame
 * looks on the wire is proto.c's. */
#include "ctrl_internal.h"

static void heartbeat(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, fw_outbox_t *out)
{
    fw_proto_status(cfg, c, out);
    if (c->have_goal_status) {
        fw_proto_push(c, out, &c->last_goal_status);
    }
    fw_proto_counters(cfg, c, out);
}

void fw_telemetry_after_step(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, fw_outbox_t *out)
{
    if (cfg->trace_divider != 0u && c->steps % cfg->trace_divider == 0u) {
        fw_proto_trace(cfg, c, out);
    }
    if (cfg->lockstep && c->steps % c->tk.status_divider == 0u) {
        heartbeat(cfg, c, out);
    }
}

void fw_telemetry_after_tick(const fw_ctrl_cfg_t *cfg, fw_ctrl_t *c, fw_outbox_t *out)
{
    if (!cfg->lockstep && c->ticks % c->tk.status_divider == 0u) {
        heartbeat(cfg, c, out);
    }
}
