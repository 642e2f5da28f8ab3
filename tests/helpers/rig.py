"""A joint step on the rig, measured as `armctl step` measures it
(armhil.stepresp.run_step): the firmware's traced set point and the encoder
reading of the same tick, on the simulated time base, from the step's first
traced sample for duration_s; armhil.metrics.step_metrics of them."""

from __future__ import annotations

import numpy as np

from armhil.metrics import StepMetrics, step_metrics
from armproto.ticks import DT_S


def step_response(rig, joint: int, amplitude: float, duration_s: float = 3.0) -> StepMetrics:
    """Step `joint` of a started, enabled rig by amplitude (rad) from its
    current set point (JOINT_TARGET STEP) and measure it."""
    sp = rig.run_data.signals("SETPOINT_TRACE")
    q0 = [float(sp[f"SP_Q{j}"][-1]) for j in range(3)]
    target = list(q0)
    target[joint] += amplitude
    k0 = rig.tick
    rig.joint_target(target, "step")
    ticks = int(round(duration_s / DT_S))
    rig.run(ticks=ticks + 10)                  # the step lands, then duration_s of samples
    sp = rig.run_data.signals("SETPOINT_TRACE")
    enc_ticks, enc = rig.run_data.signal(f"ENC_Q{joint}")
    meas_at = dict(zip(enc_ticks.tolist(), enc.tolist()))
    k, v = sp["tick"], sp[f"SP_Q{joint}"]
    stepped = (k > k0) & (np.abs(v - target[joint]) < 1e-4)
    assert stepped.any(), "the firmware never traced the stepped set point"
    k_step = int(k[np.argmax(stepped)])
    keep = (k >= k_step) & (k < k_step + ticks)
    t = k[keep] * DT_S
    meas = np.array([meas_at[int(x)] for x in k[keep]])
    return step_metrics(t, meas, k_step * DT_S, q0[joint], target[joint])
