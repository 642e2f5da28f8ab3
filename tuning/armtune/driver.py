"""A trial's moves on a started rig (armrig.Rig), measured on the plant's own
state (double-precision joint angles, applied torques), never on wall time.

    moves, gains, failure = run_moves(rig, spec)

First the spec's gains (and D-filter options) are set over CAN (PARAM_SET,
each answered OK with the value sent). Then each move starts from the same
state: disabled (braked), the plant back at home, the move's options set
(gravity compensation, feed-forward), enabled, held for hold_s. Then:
  step, move  JOINT_TARGET to the hold pose + amplitude on one joint; over
              window_s: rise 10-90 %, overshoot, settling 2 %, steady-state
              error (armhil.metrics), peak torque, time at the effort limit,
              torque chatter (mean |change| per tick over the second half),
              the largest excursion of the other joints; for a smooth move
              also the tracking error against the firmware's SETPOINT_TRACE
              and the settling tail after the move ended;
  path        the goals in turn (Rig.path): per goal its status and time, the
              plant's true tip error after a dwell; path_error_mm is the worst
              error of a reached goal.
A move fails (status "failed", with a reason) on a firmware fault, a refusal,
a goal not ending as expected (reachable reached, unreachable rejected) or a
parameter not taken as sent; the moves after it still run.
"""

from __future__ import annotations

import numpy as np

from armproto.ticks import DT_S

from armhil.client import PARAMS, param_value_q16
from armhil.metrics import step_metrics
from armrig import RigError

from .spec import GAIN_NAMES, describe_move

#: How long after the plant saw the brake come on unasked the driver listens
#: for the heartbeat that names the fault (one comes every 100 ticks).
FAULT_LISTEN_TICKS = 250


class MoveFailed(Exception):
    pass


def _r(v, nd):
    return None if v is None else round(float(v), nd)


def step_result(t, y, tau, y_start: float, y_final: float, effort: float) -> dict:
    """The metrics of one joint's response (rounded to what a tick resolves)."""
    m = step_metrics(t, y, 0.0, y_start, y_final)
    tail = tau[len(tau) // 2:]
    sat = int(np.count_nonzero(np.abs(tau) >= effort - 0.05))
    return {"rise_s": _r(m.rise_time_s, 5), "overshoot_pct": _r(m.overshoot_pct, 4),
            "settling_s": _r(m.settling_time_s, 4), "sse_mrad": _r(m.steady_state_error * 1e3, 5),
            "peak_torque_nm": _r(float(np.max(np.abs(tau))), 2),
            "saturated_ms": _r(sat * DT_S * 1e3, 1),
            "chatter_nm": _r(float(np.mean(np.abs(np.diff(tail)))) if len(tail) > 1 else 0.0, 4)}


class Driver:
    def __init__(self, rig, spec: dict):
        self.rig, self.spec = rig, spec
        self.effort = np.asarray(rig.robot["limits"]["effort_nm"], dtype=float)
        self.active_gains: dict[str, dict[int, float]] = {}
        self.records: list[dict] = []

    # -- the firmware -------------------------------------------------------------------
    def set_params(self, items) -> None:
        """PARAM_SET each (name, joint, value) in one tick: every answer OK
        with the active value equal to the one sent (the wire's unsigned Q16)."""
        for name, _, _ in items:
            if name not in PARAMS:
                raise MoveFailed(f"the firmware's protocol has no parameter {name!r} "
                                 f"(dbc/arm.dbc PS_PARAM: {', '.join(PARAMS)})")
        try:
            acks = self.rig.set_params(items)
        except RigError as e:
            raise MoveFailed(str(e)) from None
        for (name, joint, value), a in zip(items, acks):
            raw = param_value_q16(name, float(value))
            active = int(round(float(a.value) * 65536))
            if a.result != "ok" or active != raw:
                raise MoveFailed(f"PARAM_SET {name} of joint {joint} = {raw / 65536:g}: firmware "
                                 f"answered {a.result}, active {active / 65536:g}")
            self.active_gains.setdefault(name, {})[joint] = active / 65536

    def command(self, name: str, want_state: str) -> None:
        try:
            a = self.rig.command(name)
        except RigError as e:
            raise MoveFailed(str(e)) from None
        if a.result != "ok" or a.state != want_state:
            raise MoveFailed(f"{name}: firmware answered {a.result} in state {a.state}")

    def fault_name(self) -> str:
        """After the plant saw the brake come on unasked: the fault the firmware names."""
        rig = self.rig
        try:
            rig.run(until=lambda r: r.state in ("FAULT", "ESTOP"), max_ticks=FAULT_LISTEN_TICKS)
        except RigError:
            pass
        return f"fault {rig.fault}" if rig.state == "FAULT" else f"firmware went {rig.state}"

    def encoder_q(self) -> np.ndarray:
        """The joint angles of the encoder frame of this tick, as the firmware
        read them (the wire's Q16: its last ENCODER_FEEDBACK)."""
        enc = self.rig.run_data.signals("ENCODER_FEEDBACK")
        return np.array([enc["ENC_Q0"][-1], enc["ENC_Q1"][-1], enc["ENC_Q2"][-1]])

    # -- moves ------------------------------------------------------------------------------
    def prepare(self, mv) -> None:
        """Disabled (braked), back at home with zero velocity, the move's
        options set, enabled, held: every move starts from the same state."""
        rig = self.rig
        if rig.state in ("FAULT", "ESTOP"):
            self.command("clear", "IDLE")
        elif rig.state == "ENABLED":
            self.command("disable", "IDLE")
        rig.plant.reset()           # the next step is braked at home (the firmware is IDLE)
        rig.run(2)
        opts = [("gravity_comp", 0, 1.0 if mv["gravity_comp"] else 0.0)]
        if mv.get("feedforward") or "feedforward" in PARAMS:
            opts.append(("feedforward", 0, 1.0 if mv.get("feedforward") else 0.0))
        self.set_params(opts)
        self.hold_q = self.encoder_q()      # what the firmware holds once enabled
        self.command("enable", "ENABLED")
        for _ in range(int(round(mv["hold_s"] / DT_S))):
            rig.run(1)              # the first step is the first with the enabled torque
            if rig.plant.braked:
                raise MoveFailed(self.fault_name() + " while holding")

    def step(self, mv, res, idx) -> None:
        rig, plant = self.rig, self.rig.plant
        j, amp = mv["joint"], mv["amplitude"]
        target = self.hold_q.copy()
        target[j] += amp
        # the set point the firmware will hold: the wire's Q16 of the target
        target = np.round(target * 65536) / 65536
        mode = "step" if mv["kind"] == "step" else "move"
        k0 = rig.tick + 1            # the first tick whose torque has the new set point
        rig.joint_target(target.tolist(), mode)
        n = int(round(mv["window_s"] / DT_S))
        q = np.empty((n + 1, 3))
        tau = np.empty((n + 1, 3))
        fault = None
        for k in range(n + 1):
            rig.run(1)
            q[k] = plant.joint_positions()
            tau[k] = plant.applied_torques
            if plant.braked:
                fault = self.fault_name()
                q, tau = q[:k + 1], tau[:k + 1]
                break
        t = np.arange(len(q)) * DT_S          # t = 0: the step (its sample is still the old state)
        res.update(step_result(t, q[:, j], tau[:, j], self.hold_q[j], target[j], self.effort[j]))
        if mode == "move":
            res.update(self.tracking(j, q, target[j], k0, res.get("settling_s")))
        others = [i for i in range(3) if i != j]
        res["coupling_mrad"] = _r(float(np.max(np.abs(q[:, others] - self.hold_q[others]))) * 1e3, 4)
        if self.spec.get("record"):
            self.records.append({"move": idx, "t": t.tolist(), "q": q.tolist(), "tau": tau.tolist(),
                                 "hold": self.hold_q.tolist(), "target": target.tolist()})
        if fault is not None:
            raise MoveFailed(fault)

    def tracking(self, j, q, target, k0, settling_s) -> dict:
        """Of a smooth move: the largest |set point - position| while it runs
        (from the firmware's SETPOINT_TRACE), when the set point arrived, and
        the settling tail after that."""
        tr = self.rig.run_data.signals("SETPOINT_TRACE")
        sp = {int(k) - k0: float(v) for k, v in zip(tr["tick"], tr[f"SP_Q{j}"])
              if 0 <= int(k) - k0 < len(q)}
        if not sp:
            return {"tracking_mrad": None, "move_s": None, "tail_s": None}
        err = max(abs(q[i, j] - v) for i, v in sp.items())
        done = [i for i, v in sorted(sp.items()) if abs(v - target) < 1e-6]
        move_s = done[0] * DT_S if done else None
        tail = None if settling_s is None or move_s is None else max(0.0, settling_s - move_s)
        return {"tracking_mrad": _r(err * 1e3, 4), "move_s": _r(move_s, 3), "tail_s": _r(tail, 4)}

    def path(self, mv, res) -> None:
        rows = self.rig.path(mv["goals"], dwell_s=mv["dwell_s"])
        for r in rows:
            r.pop("tick", None)
        res["goals"] = rows
        reached = [r["error_mm"] for r in rows if r["status"] == "reached" and r["error_mm"] is not None]
        res["path_error_mm"] = max(reached) if reached else None
        times = [r["time_s"] for r in rows if r["status"] == "reached" and r["time_s"] is not None]
        res["path_time_s"] = _r(sum(times), 3) if times else None
        if self.rig.state in ("FAULT", "ESTOP"):
            raise MoveFailed(f"fault {self.rig.fault}" if self.rig.state == "FAULT"
                             else f"firmware went {self.rig.state}")
        wrong = [r for r in rows if (r["status"] == "reached") != (r["expected"] == "reachable")
                 or (r["expected"] == "unreachable" and r["status"] != "rejected")]
        if wrong:
            r = wrong[0]
            raise MoveFailed(f"goal {r['goal']} ({r['expected']}) ended {r['status']}"
                             + (f" ({r['reason']})" if r["reason"] else ""))


def run_moves(rig, spec: dict) -> tuple[list[dict], dict, str | None, list[dict]]:
    """The spec's gains, then its moves, on a started rig: (one result per
    move, the gains in force {name: {joint: value}}, the first failure or
    None, the recorded responses if spec["record"])."""
    d = Driver(rig, spec)
    g = spec["gains"]
    items = [(k, j, g[k][j]) for j in range(3) for k in GAIN_NAMES]
    for k in ("d_filter_hz", "d_on_measurement"):
        if k in g:
            v = g[k] if isinstance(g[k], list) else [g[k]] * 3
            items += [(k, j, float(v[j])) for j in range(3)]
    try:
        d.set_params(items)
    except MoveFailed as e:
        return [], d.active_gains, f"gains not set: {e}", d.records
    moves, failure = [], None
    for idx, mv in enumerate(spec["moves"]):
        res = {k: mv[k] for k in mv if k != "goals"}
        try:
            d.prepare(mv)
            if mv["kind"] == "path":
                d.path(mv, res)
            else:
                d.step(mv, res, idx)
        except MoveFailed as e:
            res["status"], res["reason"] = "failed", str(e)
        res.setdefault("status", "ok")
        res.setdefault("reason", None)
        if res["status"] != "ok" and failure is None:
            failure = f"move {idx + 1} ({describe_move(mv)}): {res['reason']}"
        moves.append(res)
    rig.run(1)
    return moves, d.active_gains, failure, d.records
