"""Traces to a Rerun recording (.rrd): joint set points, measured positions,
torques and the simulated end effector, on one `sim_time` timeline.

Entity paths mirror the arm: arm/joint_N/{set_point,measured,torque},
world/arm/end_effector. Samples are buffered and sent as columns, so tracing
a 1 kHz loop costs little.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr

from armproto.ticks import DT_S, TickClock


class Recorder:
    def __init__(self, path: str | Path, application_id: str = "armhil",
                 flush_every: int = 2000):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rec = rr.RecordingStream(application_id)
        self.rec.save(str(self.path))
        self.clock = TickClock()
        self.flush_every = flush_every
        self._cols: dict[str, tuple[list, list]] = {}
        self._n = 0
        self.samples = 0

    def _add(self, entity: str, step: int, value: float):
        t, v = self._cols.setdefault(entity, ([], []))
        t.append(step * DT_S)
        v.append(value)
        self._n += 1
        self.samples += 1
        if self._n >= self.flush_every:
            self.flush()

    def feed(self, name: str, sig: dict):
        if name == "ENCODER_FEEDBACK":
            step = self.clock.on_encoder(int(sig["ENC_TICK"]))
            for j in range(3):
                self._add(f"arm/joint_{j}/measured", step, sig[f"ENC_Q{j}"])
        elif name == "SETPOINT_TRACE":
            step = self.clock.place(int(sig["SP_TICK"]))
            if step is not None:
                for j in range(3):
                    self._add(f"arm/joint_{j}/set_point", step, sig[f"SP_Q{j}"])
        elif name == "TORQUE_SETPOINT":
            step = self.clock.place(int(sig["TQ_TICK"]))
            if step is not None:
                for j in range(3):
                    self._add(f"arm/joint_{j}/torque", step, sig[f"TQ_TAU{j}"])
        elif name == "PLANT_EE" and self.clock.step is not None:
            self.rec.set_time("sim_time", duration=self.clock.step * DT_S)
            self.rec.log("world/arm/end_effector",
                         rr.Points3D([[sig["EE_X"], sig["EE_Y"], sig["EE_Z"]]], radii=0.02))

    def log_goal(self, xyz, status: str):
        if self.clock.step is not None:
            self.rec.set_time("sim_time", duration=self.clock.step * DT_S)
        self.rec.log("world/goal", rr.Points3D([list(xyz)], radii=0.03))
        self.rec.log("log/goals", rr.TextLog(f"goal {list(xyz)}: {status}"))

    def flush(self):
        for entity, (t, v) in self._cols.items():
            if t:
                self.rec.send_columns(
                    entity, indexes=[rr.TimeColumn("sim_time", duration=np.asarray(t))],
                    columns=rr.Scalars.columns(scalars=np.asarray(v, dtype=np.float64)))
        self._cols.clear()
        self._n = 0

    def close(self):
        self.flush()
        self.rec.flush()
        self.rec.disconnect()
