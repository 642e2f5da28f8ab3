"""Step-response metrics in the seed's vocabulary (Table 2): rise time,
percent overshoot, settling time, steady-state error.

Definitions (the usual control-textbook ones):
  rise time       10 % to 90 % of the step, first crossings           [s]
  overshoot       peak beyond the final set point, % of the step       [%]
  settling time   from the step until the response stays within 2 %
                  of the step around the final set point               [s]
  steady state    |set point - mean response| over the last 10 % of
  error           the window                                           [rad]
A metric that never happened in the window (never reached 90 %, never
settled) is None, not a made-up number.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass
class StepMetrics:
    rise_time_s: float | None
    overshoot_pct: float
    settling_time_s: float | None
    steady_state_error: float
    step: float

    def as_dict(self) -> dict:
        return asdict(self)


def _first_crossing(t, y, level, rising):
    idx = np.nonzero(y >= level if rising else y <= level)[0]
    if idx.size == 0:
        return None
    k = int(idx[0])
    if k == 0:
        return float(t[0])
    # linear interpolation between the samples around the crossing
    y0, y1 = y[k - 1], y[k]
    frac = 0.0 if y1 == y0 else (level - y0) / (y1 - y0)
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def step_metrics(t, y, t_step: float, y_start: float, y_final: float,
                 band: float = 0.02, tail: float = 0.1) -> StepMetrics:
    """Metrics of response y(t) to a set-point step from y_start to y_final at t_step."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size < 10 or t.shape != y.shape:
        raise ValueError("need at least 10 samples of t and y of equal length")
    step = y_final - y_start
    if step == 0:
        raise ValueError("the step has zero amplitude")
    after = t >= t_step
    ts, ys = t[after], y[after]
    # normalised response: 0 at start, 1 at the final set point
    n = (ys - y_start) / step
    t10 = _first_crossing(ts, n, 0.1, True)
    t90 = _first_crossing(ts, n, 0.9, True)
    rise = None if t10 is None or t90 is None else t90 - t10
    overshoot = max(0.0, float(np.max(n)) - 1.0) * 100.0
    outside = np.nonzero(np.abs(n - 1.0) > band)[0]
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == n.size - 1:
        settling = None
    else:
        settling = float(ts[outside[-1] + 1] - t_step)
    k_tail = max(1, int(round(ts.size * tail)))
    sse = abs(y_final - float(np.mean(ys[-k_tail:])))
    return StepMetrics(rise, overshoot, settling, sse, step)
