"""A joint step through the firmware, traced and measured.

The host asks the firmware for a set-point step on one joint (JOINT_TARGET,
mode STEP), records the firmware's set point (SETPOINT_TRACE) and the plant's
measured position (ENCODER_FEEDBACK) on the simulated time base, and computes
the step-response metrics of armhil.metrics.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import can
import numpy as np

from armproto import ArmhilError, RejectedError
from .client import ANSWER_TIMEOUT_S, JT_ID_BASE, firmware_frames, goal_event, joint_target_frame, no_answer
from .metrics import StepMetrics, step_metrics
from armproto.dbc import frames
from armproto.ticks import DT_S, TickClock


@dataclass
class StepResult:
    joint: int
    amplitude: float
    metrics: StepMetrics
    t: np.ndarray = field(repr=False)
    set_point: np.ndarray = field(repr=False)
    measured: np.ndarray = field(repr=False)
    torque: np.ndarray = field(repr=False)

    def as_dict(self) -> dict:
        return {"joint": self.joint, "amplitude": self.amplitude, **self.metrics.as_dict(),
                "peak_torque_nm": float(np.max(np.abs(self.torque))) if self.torque.size else None}


def current_set_point(bus: can.BusABC, node: int, timeout_s: float = ANSWER_TIMEOUT_S) -> list[float]:
    for name, sig in frames(bus, node, timeout_s):
        if name == "SETPOINT_TRACE":
            return [sig[f"SP_Q{j}"] for j in range(3)]
    raise no_answer("step (no SETPOINT_TRACE: is the firmware running and tracing?)", node, timeout_s)


def run_step(bus: can.BusABC, node: int, joint: int, amplitude: float, duration_s: float = 3.0,
             seq: int = 0, timeout_s: float = ANSWER_TIMEOUT_S, on_sample=None) -> StepResult:
    """Step joint by amplitude (rad) from its current set point; measure for duration_s
    of simulated time. on_sample(name, signals) sees every frame (e.g. a Recorder).
    Gives up when the firmware has been silent for timeout_s of wall time."""
    if joint not in (0, 1, 2):
        raise ArmhilError(f"joint must be 0, 1 or 2, got {joint}")
    if not 0 < abs(amplitude) <= 2.0:
        raise ArmhilError(f"step amplitude must be 0 < |a| <= 2 rad, got {amplitude}")
    q0 = current_set_point(bus, node, timeout_s)
    target = list(q0)
    target[joint] += amplitude
    seq &= 31
    bus.send(joint_target_frame(node, target, "step", seq))
    clock = TickClock()
    t, sp, meas, tau = [], [], [], []
    t_step = None
    last_meas = None
    end_step = None
    done = False
    for name, sig in firmware_frames(bus, node, timeout_s):
        if on_sample:
            on_sample(name, sig)
        if name == "GOAL_STATUS" and int(sig["GS_GOAL_ID"]) == JT_ID_BASE + seq \
                and goal_event(sig).status in ("rejected", "aborted"):
            raise RejectedError(f"step {goal_event(sig).describe()}")
        if name == "ENCODER_FEEDBACK":
            step_no = clock.on_encoder(int(sig["ENC_TICK"]))
            last_meas = sig[f"ENC_Q{joint}"]
            if end_step is not None and step_no >= end_step:
                done = True
                break
        elif name == "TORQUE_SETPOINT" and t_step is not None:
            tau.append(sig[f"TQ_TAU{joint}"])
        elif name == "SETPOINT_TRACE" and last_meas is not None:
            step_no = clock.place(int(sig["SP_TICK"]))
            v = sig[f"SP_Q{joint}"]
            if t_step is None and abs(v - target[joint]) < 1e-4:
                t_step = step_no * DT_S
                end_step = step_no + int(round(duration_s / DT_S))
            if t_step is not None:
                t.append(step_no * DT_S)
                sp.append(v)
                meas.append(last_meas)
    if not done:
        raise no_answer("step (the firmware went silent while the step ran)", node, timeout_s)
    if t_step is None or len(t) < 10:
        raise ArmhilError("the firmware never traced the stepped set point")
    # the sample at the step itself belongs to the old position: use it as y_start
    tt = np.asarray(t)
    m = step_metrics(tt, np.asarray(meas), t_step, q0[joint], target[joint])
    return StepResult(joint, amplitude, m, tt - t_step, np.asarray(sp), np.asarray(meas),
                      np.asarray(tau))
