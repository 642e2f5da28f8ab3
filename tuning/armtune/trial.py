"""One trial: the real firmware (build/armfw) and the real PyBullet plant in
lockstep on a bus of its own, driven by a schedule that acts at given ticks.

A trial is a JSON-able dict (make_spec) and gives a JSON-able result
(run_trial), so that the same trial runs in this process, in a pool worker,
in a subprocess or as a Ray task and gives the same answer.

How it is deterministic. The plant runs in this process (sim_bridge as a
library: run_bridge with an on_tick hook), and every frame the trial sends
(PARAM_SET, COMMAND, JOINT_TARGET, CART_GOAL) goes out of the plant's own
socket from on_tick(k), i.e. right after ENCODER_FEEDBACK(k). Frames of one
socket arrive in order, and in lockstep the plant sends ENCODER(k+1) only
after the firmware has answered tick k, so the firmware applies a frame sent
at tick k before its step k+1, whatever the machine's load: the same spec
gives the same ticks, the same torques, bit for bit. The trial reads only
what the firmware must have sent before the plant could step again (what
arrived by on_tick(k+2) for the firmware's step k), and measures on the
plant's own state (double-precision joint angles and applied torques), never
on wall time.

The bus: python-can udp_multicast on a multicast group and port that no other
trial of this process uses, inside the private network namespace of the
calling process (armtune.netns.enter; run_trial refuses to open a bus
anywhere else). Between moves the arm is disabled (braked), put back at the
home pose and enabled again, so that every move starts from the same state.

Moves (each measured separately):
  step  a set-point step of one joint (JOINT_TARGET mode STEP), after a hold:
        rise 10-90 %, overshoot, settling 2 %, steady-state error
        (armhil.metrics), peak torque, time at the effort limit, torque
        chatter (mean |change| per tick over the second half of the window),
        largest excursion of the other joints;
  move  the same, but a smooth quintic move (JOINT_TARGET mode MOVE): what
        feed-forward acts on; the tail is measured from the move's end;
  path  Cartesian goals (CART_GOAL) one after the other (configs/demo_path.csv):
        per goal the firmware's status and time, the plant's true tip error
        after a dwell; path_error_mm is the worst error of a reached goal.

A trial fails (status "failed", with a reason) on a firmware fault, a move
the firmware refused, a goal not reached that is reachable (or the reverse),
a parameter not taken as sent, a timeout or a crash; the other moves still
run, so a sweep row keeps what could be measured.
"""

from __future__ import annotations

import copy
import itertools
import math
import os
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from armproto import ArmhilError, config
from armproto import bus as armbus
from armproto.dbc import NODE_MASK, db, encode, frame_id, name_of
from armproto.ticks import DT_S
from armhil.client import PARAMS, COMMANDS, GoalWaiter, goal_frame, joint_target_frame, param_value_q16
from armhil.geometry import expected_reachable
from armhil import procs
from armhil.metrics import step_metrics
from armhil.stack import _child_setup, firmware_cmd

from . import netns

GAIN_NAMES = ("p", "i", "d", "i_clamp")
#: Defaults of a step move (the moves of bench/step_table.py: +0.2 rad from home).
STEP_RAD = 0.2
HOLD_S = 0.5
WINDOW_S = 3.0
#: How long after a fault the trial listens for the heartbeat that names it.
FAULT_LISTEN_TICKS = 250
#: Lockstep resend after this much wall time without an answer (a lost frame;
#: physics does not depend on it, only how fast a lossy trial runs).
RESEND_TIMEOUT_S = float(os.environ.get("ARMTUNE_RESEND_S", "0.05"))

_bus_counter = itertools.count()


class TrialError(ArmhilError):
    """A trial spec that cannot run (bad input: one clear line)."""


# ---- specs ------------------------------------------------------------------


def step_move(joint: int, amplitude: float = STEP_RAD, *, gravity_comp: bool = True,
              feedforward: bool = False, hold_s: float = HOLD_S,
              window_s: float = WINDOW_S) -> dict:
    return {"kind": "step", "joint": int(joint), "amplitude": float(amplitude),
            "gravity_comp": bool(gravity_comp), "feedforward": bool(feedforward),
            "hold_s": float(hold_s), "window_s": float(window_s)}


def joint_move(joint: int, amplitude: float = STEP_RAD, *, gravity_comp: bool = True,
               feedforward: bool = False, hold_s: float = HOLD_S,
               window_s: float = WINDOW_S) -> dict:
    """A smooth quintic move of one joint (the firmware's own trajectory)."""
    return dict(step_move(joint, amplitude, gravity_comp=gravity_comp, feedforward=feedforward,
                          hold_s=hold_s, window_s=window_s), kind="move")


def path_move(goals, *, gravity_comp: bool = True, feedforward: bool = False,
              hold_s: float = HOLD_S, dwell_s: float = 0.5) -> dict:
    return {"kind": "path", "goals": [[float(v) for v in g] for g in goals],
            "gravity_comp": bool(gravity_comp), "feedforward": bool(feedforward),
            "hold_s": float(hold_s), "dwell_s": float(dwell_s)}


def demo_goals(path: str | Path | None = None) -> list[list[float]]:
    """The demo path's goals (configs/demo_path.csv by default)."""
    from armhil.stack import read_goals

    return [list(g) for g in read_goals(path or config.CONFIG_DIR / "demo_path.csv")]


def gains_of(preset: str | dict) -> dict:
    """{p, i, d, i_clamp: [3 floats]} and the preset's options, from a preset
    name/path (configs/gains) or a dict of the same shape."""
    g = config.gains(preset) if isinstance(preset, str) else preset
    out = {k: [float(x) for x in g[k]] for k in GAIN_NAMES}
    for k in ("d_filter_hz", "d_on_measurement"):
        if k in g:
            out[k] = g[k]
    return out


def make_spec(gains: str | dict, moves: list[dict], *, payload_kg: float | None = None,
              model_payload_kg: float | None = None, links_m=None, encoder_noise_rad: float = 0.0, loss: float = 0.0,
              seed: int = 0, node: int = 1, record: bool = False,
              wall_timeout_s: float = 600.0, label: str | None = None) -> dict:
    """A trial as a JSON-able dict (see the module's doc for the moves)."""
    return {"gains": gains_of(gains), "moves": list(moves),
            "payload_kg": None if payload_kg is None else float(payload_kg),
            "model_payload_kg": None if model_payload_kg is None else float(model_payload_kg),
            "links_m": None if links_m is None else [float(v) for v in links_m],
            "encoder_noise_rad": float(encoder_noise_rad), "loss": float(loss), "seed": int(seed),
            "node": int(node), "record": bool(record), "wall_timeout_s": float(wall_timeout_s),
            "label": label}


def _check_spec(spec: dict) -> None:
    g = spec["gains"]
    for k in GAIN_NAMES:
        v = g.get(k)
        if not (isinstance(v, list) and len(v) == 3):
            raise TrialError(f"gains.{k} must be three numbers, got {v!r}")
        for j, x in enumerate(v):
            param_value_q16(k, float(x))     # the firmware's own range, or ArmhilError
    if not spec["moves"]:
        raise TrialError("a trial needs at least one move")
    for mv in spec["moves"]:
        kind = mv.get("kind")
        if kind in ("step", "move"):
            if mv["joint"] not in (0, 1, 2) or not 0 < abs(mv["amplitude"]) <= 2.0:
                raise TrialError(f"a {kind} needs joint 0..2 and 0 < |amplitude| <= 2 rad: {mv}")
            if not (mv["window_s"] >= 0.05 and mv["hold_s"] >= 0.0):
                raise TrialError(f"a {kind} needs window_s >= 0.05 s and hold_s >= 0: {mv}")
        elif kind == "path":
            if not mv["goals"]:
                raise TrialError("a path needs goals")
        else:
            raise TrialError(f"unknown move kind {kind!r} (step, move or path)")
    if not 0.0 <= spec["loss"] < 1.0:
        raise TrialError(f"loss must be a probability 0 <= p < 1, got {spec['loss']}")
    if not 0.0 <= spec["encoder_noise_rad"] <= 0.05:
        raise TrialError(f"encoder noise must be 0..0.05 rad, got {spec['encoder_noise_rad']}")
    if spec["payload_kg"] is not None and not 0.0 <= spec["payload_kg"] <= 200.0:
        raise TrialError(f"payload must be 0..200 kg, got {spec['payload_kg']}")
    if not 0 <= spec["node"] <= NODE_MASK:
        raise TrialError(f"node must be 0..{NODE_MASK}")


# ---- the plant, with an encoder that may be noisy ----------------------------


def _noisy_plant_class():
    from sim_bridge.plant import Plant   # pybullet is imported here

    class TrialPlant(Plant):
        """The plant; its encoder (joint_angles, what run_bridge sends) adds
        seeded Gaussian noise indexed by the bus tick, so that a resent frame
        carries the same reading. true_positions() is the noise-free state."""

        def setup_noise(self, sigma_rad: float, seed: int, n_ticks: int) -> None:
            self.noise_index = 0
            self._noise = (np.random.default_rng(seed).normal(0.0, sigma_rad, (n_ticks, 3))
                           if sigma_rad > 0 else None)

        def true_positions(self) -> np.ndarray:
            return np.array(super().joint_angles())

        def joint_angles(self) -> tuple[float, float, float]:
            q = super().joint_angles()
            if self._noise is None:
                return q
            n = self._noise[min(self.noise_index, len(self._noise) - 1)]
            return q[0] + float(n[0]), q[1] + float(n[1]), q[2] + float(n[2])

    return TrialPlant


# ---- the bus tap --------------------------------------------------------------


class _Tap:
    """The plant's bus, seen once more: every frame run_bridge receives is also
    handed to on_rx. Duck-types what run_bridge and FaultyBus use."""

    def __init__(self, bus, on_rx):
        self.bus, self.on_rx = bus, on_rx

    def send(self, msg, timeout=None):
        self.bus.send(msg, timeout)

    def recv(self, timeout=None):
        msg = self.bus.recv(timeout=timeout)
        if msg is not None:
            self.on_rx(msg)
        return msg

    def shutdown(self):
        self.bus.shutdown()

    def __getattr__(self, name):
        return getattr(self.bus, name)


class _MoveFailed(Exception):
    pass


# ---- the schedule -------------------------------------------------------------


class _Driver:
    """Runs the trial's script, one resumption per plant tick (on_tick).

    The script is a generator that yields how many ticks to wait (>= 1); it
    sends frames only while running inside on_tick, so every frame leaves
    right after an encoder frame (see the module's doc)."""

    WATCH = ("GOAL_STATUS", "PARAM_ACK", "COMMAND_ACK", "FW_STATUS", "FW_COUNTERS", "SETPOINT_TRACE")

    def __init__(self, spec: dict, plant, bus, robot: dict, stop: threading.Event):
        self.spec, self.plant, self.bus, self.robot, self.stop = spec, plant, bus, robot, stop
        self.node = spec["node"]
        d = db()
        self.msgs = {d.get_message_by_name(n).frame_id | self.node: d.get_message_by_name(n)
                     for n in self.WATCH}
        self.enc_msg = d.get_message_by_name("ENCODER_FEEDBACK")
        self.inbox: list[tuple[int, bytes]] = []
        self.frames_foreign = 0
        self.frames_ours = 0
        self.tick = 0
        self.resume_at = 0
        self.seq = itertools.count(1)
        self.goal_ids = itertools.cycle(range(1, 200))
        self.param_acks: dict[int, dict] = {}
        self.cmd_acks: dict[int, dict] = {}
        self.waiters: list[GoalWaiter] = []
        self.fw_status: dict | None = None
        self.fw_counters: dict[int, dict] = {}
        self.moves: list[dict] = []
        self.active_gains: dict = {}
        self.failure: str | None = None
        self.records: list[dict] = []
        self.sp_trace: dict[int, tuple] | None = None   # tick -> set points, while a move is traced
        self.effort = np.asarray(robot["limits"]["effort_nm"], dtype=float)
        self.gen = self.script()

    # -- bus --------------------------------------------------------------------
    def on_rx(self, msg) -> None:
        aid = msg.arbitration_id
        if (aid & NODE_MASK) != self.node:
            self.frames_foreign += 1      # another arm's frame: must never happen here
            return
        self.frames_ours += 1
        if aid in self.msgs:
            self.inbox.append((aid, bytes(msg.data)))

    def _drain(self) -> None:
        for aid, data in self.inbox:
            m = self.msgs[aid]
            if len(data) != m.length:
                continue
            sig = m.decode(data, decode_choices=False)
            name = m.name
            if name == "PARAM_ACK":
                self.param_acks[int(sig["PA_SEQ"])] = sig
            elif name == "COMMAND_ACK":
                self.cmd_acks[int(sig["CA_SEQ"])] = sig
            elif name == "GOAL_STATUS":
                for w in self.waiters:
                    w.feed(name, sig)
            elif name == "FW_STATUS":
                self.fw_status = sig
            elif name == "FW_COUNTERS":
                self.fw_counters[int(sig["FC_PAGE"])] = sig
            elif name == "SETPOINT_TRACE" and self.sp_trace is not None:
                # traced by step k before the torque of k + 1: k < this tick, and close
                k = self.tick - ((self.tick - int(sig["SP_TICK"])) % 128 or 128)
                self.sp_trace[k] = (sig["SP_Q0"], sig["SP_Q1"], sig["SP_Q2"])
        self.inbox.clear()

    def send(self, msg) -> None:
        self.bus.send(msg)

    # -- tick -------------------------------------------------------------------
    def on_tick(self, plant, stats) -> None:
        self.tick = stats.ticks
        self._drain()
        if self.tick >= self.resume_at:
            try:
                n = next(self.gen)
            except StopIteration:
                n = None
            if n is None:
                self.stop.set()
            else:
                self.resume_at = self.tick + max(1, int(n))
        # the next encoder frame (tick + 1) carries the next noise sample
        plant.noise_index = self.tick + 1

    # -- helpers ------------------------------------------------------------------
    def encoder_q(self) -> np.ndarray:
        """The joint angles of the encoder frame of this tick, as the firmware
        read them (the wire's Q16)."""
        q = self.plant.joint_positions()
        data = self.enc_msg.encode({"ENC_TICK": 0, "ENC_Q0": float(np.clip(q[0], -4, 3.9999)),
                                    "ENC_Q1": float(np.clip(q[1], -4, 3.9999)),
                                    "ENC_Q2": float(np.clip(q[2], -4, 3.9999))},
                                   scaling=True, strict=False)
        sig = self.enc_msg.decode(data)
        return np.array([sig["ENC_Q0"], sig["ENC_Q1"], sig["ENC_Q2"]])

    def state_name(self) -> str:
        return "BOOT" if self.fw_status is None else name_of("FW_STATUS", "FS_STATE",
                                                             self.fw_status["FS_STATE"])

    def set_params(self, items):
        """PARAM_SET each (name, joint, value) now; two ticks later every
        answer must be there, OK, with the active value equal to the one sent
        (the wire's unsigned Q16)."""
        sent = []
        for name, joint, value in items:
            if name not in PARAMS:
                raise _MoveFailed(f"the firmware's protocol has no parameter {name!r} "
                                  f"(dbc/arm.dbc PS_PARAM: {', '.join(PARAMS)})")
            raw = param_value_q16(name, float(value))
            seq = next(self.seq) & 0xFF
            self.param_acks.pop(seq, None)
            self.send(encode("PARAM_SET", self.node, PS_SEQ=seq, PS_JOINT=joint,
                             PS_PARAM=PARAMS[name], PS_VALUE=raw / 65536))
            sent.append((seq, name, joint, raw))
        yield 2
        for seq, name, joint, raw in sent:
            a = self.param_acks.get(seq)
            if a is None:
                raise _MoveFailed(f"no PARAM_ACK for {name} of joint {joint}")
            result = name_of("PARAM_ACK", "PA_RESULT", a["PA_RESULT"]).lower()
            active = int(round(float(a["PA_VALUE"]) * 65536))
            if result != "ok" or active != raw:
                raise _MoveFailed(f"PARAM_SET {name} of joint {joint} = {raw / 65536:g}: firmware "
                                  f"answered {result}, active {active / 65536:g}")
            self.active_gains.setdefault(name, {})[joint] = active / 65536

    def command(self, name: str, want_state: str):
        seq = next(self.seq) & 0xFF
        self.cmd_acks.pop(seq, None)
        self.send(encode("COMMAND", self.node, CMD_CODE=COMMANDS[name], CMD_SEQ=seq))
        yield 2
        a = self.cmd_acks.get(seq)
        if a is None:
            raise _MoveFailed(f"no COMMAND_ACK for {name}")
        result = name_of("COMMAND_ACK", "CA_RESULT", a["CA_RESULT"]).lower()
        state = name_of("FW_STATUS", "FS_STATE", a["CA_STATE"])
        if result != "ok" or state != want_state:
            raise _MoveFailed(f"{name}: firmware answered {result} in state {state}")
        self.enabled = state == "ENABLED"

    def fault_name(self):
        """After the plant saw the brake come on unasked: listen for the
        heartbeat that names the fault (it comes every 100 ticks)."""
        for _ in range(FAULT_LISTEN_TICKS):
            if self.fw_status is not None and self.state_name() in ("FAULT", "ESTOP"):
                break
            yield 1
        st = self.state_name()
        fault = name_of("FW_STATUS", "FS_FAULT", self.fw_status["FS_FAULT"]) if self.fw_status else "?"
        self.enabled = False
        return f"fault {fault}" if st == "FAULT" else f"firmware went {st}"

    # -- the script ------------------------------------------------------------------
    def script(self):
        spec = self.spec
        self.enabled = False
        try:
            g = spec["gains"]
            items = [(k, j, g[k][j]) for j in range(3) for k in GAIN_NAMES]
            for k in ("d_filter_hz", "d_on_measurement"):
                if k in g:
                    v = g[k] if isinstance(g[k], list) else [g[k]] * 3
                    items += [(k, j, float(v[j])) for j in range(3)]
            yield from self.set_params(items)
        except _MoveFailed as e:
            self.failure = f"gains not set: {e}"
            return
        for idx, mv in enumerate(spec["moves"]):
            res = {k: mv[k] for k in mv if k not in ("goals",)}
            try:
                yield from self.prepare(mv)
                if mv["kind"] == "path":
                    yield from self.path(mv, res)
                else:
                    yield from self.step(mv, res, idx)
            except _MoveFailed as e:
                res["status"], res["reason"] = "failed", str(e)
            res.setdefault("status", "ok")
            res.setdefault("reason", None)
            if res["status"] != "ok" and self.failure is None:
                self.failure = f"move {idx + 1} ({describe_move(mv)}): {res['reason']}"
            self.moves.append(res)
        yield 1

    def prepare(self, mv):
        """Disabled (braked), back at home with zero velocity, the move's
        options set, enabled: every move starts from the same state."""
        if self.state_name() in ("FAULT", "ESTOP"):
            yield from self.command("clear", "IDLE")
        elif self.enabled:
            yield from self.command("disable", "IDLE")
        self.plant.reset()          # the next step is braked at home (the firmware is IDLE)
        yield 2
        opts = [("gravity_comp", 0, 1.0 if mv["gravity_comp"] else 0.0)]
        if mv.get("feedforward") or "feedforward" in PARAMS:
            opts.append(("feedforward", 0, 1.0 if mv.get("feedforward") else 0.0))
        yield from self.set_params(opts)
        self.hold_q = self.encoder_q()      # what the firmware holds once enabled
        yield from self.command("enable", "ENABLED")
        for _ in range(int(round(mv["hold_s"] / DT_S))):
            if self.plant.braked:
                raise _MoveFailed((yield from self.fault_name()) + " while holding")
            yield 1

    def step(self, mv, res, idx):
        j, amp = mv["joint"], mv["amplitude"]
        target = self.hold_q.copy()
        target[j] += amp
        # the set point the firmware will hold: the wire's Q16 of the target
        target = np.round(target * 65536) / 65536
        mode = "step" if mv["kind"] == "step" else "move"
        self.send(joint_target_frame(self.node, target.tolist(), mode, seq=idx))
        k0 = self.tick + 1           # the first tick whose torque has the new set point
        self.sp_trace = {} if mode == "move" else None
        n = int(round(mv["window_s"] / DT_S))
        q = np.empty((n + 1, 3))
        tau = np.empty((n + 1, 3))
        fault = None
        for k in range(n + 1):
            yield 1
            q[k] = self.plant.true_positions()
            tau[k] = self.plant.applied_torques
            if self.plant.braked:
                fault = yield from self.fault_name()
                q, tau = q[:k + 1], tau[:k + 1]
                break
        t = np.arange(len(q)) * DT_S          # t = 0: the step (its sample is still the old state)
        y = q[:, j]
        res.update(step_result(t, y, tau[:, j], self.hold_q[j], target[j], self.effort[j],
                               move_ticks=0))
        if mode == "move":
            res.update(self.tracking(j, q, target[j], k0, res.get("settling_s")))
        self.sp_trace = None
        others = [i for i in range(3) if i != j]
        res["coupling_mrad"] = _r(float(np.max(np.abs(q[:, others] - self.hold_q[others]))) * 1e3, 4)
        if self.spec.get("record"):
            self.records.append({"move": idx, "t": t.tolist(), "q": q.tolist(), "tau": tau.tolist(),
                                 "hold": self.hold_q.tolist(), "target": target.tolist()})
        if fault is not None:
            raise _MoveFailed(fault)

    def tracking(self, j, q, target, k0, settling_s):
        """Of a smooth move: the largest |set point - position| while it runs
        (from the firmware's SETPOINT_TRACE), when the set point arrived, and
        the settling tail after that."""
        sp = {k - k0: v[j] for k, v in self.sp_trace.items() if 0 <= k - k0 < len(q)}
        if not sp:
            return {"tracking_mrad": None, "move_s": None, "tail_s": None}
        err = max(abs(q[i, j] - v) for i, v in sp.items())
        done = [i for i, v in sorted(sp.items()) if abs(v - target) < 1e-6]
        move_s = done[0] * DT_S if done else None
        tail = None if settling_s is None or move_s is None else max(0.0, settling_s - move_s)
        return {"tracking_mrad": _r(err * 1e3, 4), "move_s": _r(move_s, 3), "tail_s": _r(tail, 4)}

    def path(self, mv, res):
        goals, rows = mv["goals"], []
        dwell = int(round(mv["dwell_s"] / DT_S))
        limit = int(round(float(config.rates()["motion"]["goal_timeout_s"]) / DT_S)) + 500
        failure = None
        for xyz in goals:
            gid = next(self.goal_ids)
            expected = "reachable" if expected_reachable(self.robot, xyz) else "unreachable"
            row = {"goal": list(xyz), "expected": expected, "status": None, "reason": None,
                   "error_mm": None, "time_s": None}
            rows.append(row)
            try:
                frame = goal_frame(self.node, gid, xyz)
            except ArmhilError as e:
                row["status"], row["reason"] = "rejected", f"not sendable: {e}"
                continue
            waiter = GoalWaiter(gid)
            self.waiters = [waiter]
            self.send(frame)
            for _ in range(limit):
                yield 1
                if waiter.final is not None or self.plant.braked:
                    break
            final = waiter.final
            if final is None:
                if self.plant.braked:
                    failure = yield from self.fault_name()
                    row["status"], row["reason"] = "aborted", failure
                    break
                row["status"], row["reason"] = "timeout", "no final status from the firmware"
                continue
            row["status"], row["reason"] = final.status, final.reason
            if final.status == "reached":
                for _ in range(dwell):
                    yield 1
                    if self.plant.braked:
                        break
                if self.plant.braked:
                    failure = yield from self.fault_name()
                    row["reason"] = f"after reaching: {failure}"
                    break
                ee = self.plant.ee_position()
                row["error_mm"] = _r(float(np.linalg.norm(ee - np.asarray(xyz))) * 1e3, 4)
                row["time_s"] = _r(final.elapsed_s, 3)
            elif final.status == "aborted" and final.reason == "fault":
                failure = f"fault {final.fault}"
                self.enabled = False
                break
        self.waiters = []
        res["goals"] = rows
        reached = [r["error_mm"] for r in rows if r["status"] == "reached" and r["error_mm"] is not None]
        res["path_error_mm"] = max(reached) if reached else None
        times = [r["time_s"] for r in rows if r["status"] == "reached" and r["time_s"] is not None]
        res["path_time_s"] = _r(sum(times), 3) if times else None
        wrong = [r for r in rows if (r["status"] == "reached") != (r["expected"] == "reachable")
                 or (r["expected"] == "unreachable" and r["status"] != "rejected")]
        if failure is not None:
            raise _MoveFailed(failure)
        if wrong:
            r = wrong[0]
            raise _MoveFailed(f"goal {r['goal']} ({r['expected']}) ended {r['status']}"
                              + (f" ({r['reason']})" if r["reason"] else ""))


def _r(v, nd):
    return None if v is None else round(float(v), nd)


def describe_move(mv: dict) -> str:
    gc = "gc on" if mv["gravity_comp"] else "gc off"
    ff = ", ff" if mv.get("feedforward") else ""
    if mv["kind"] == "path":
        return f"path of {len(mv['goals'])} goals, {gc}{ff}"
    return f"{mv['kind']} joint {mv['joint']} {mv['amplitude']:+g} rad, {gc}{ff}"


def step_result(t, y, tau, y_start: float, y_final: float, effort: float,
                move_ticks: int = 0) -> dict:
    """The metrics of one joint's response (rounded to what a tick resolves)."""
    m = step_metrics(t, y, 0.0, y_start, y_final)
    tail = tau[len(tau) // 2:]
    sat = int(np.count_nonzero(np.abs(tau) >= effort - 0.05))
    return {"rise_s": _r(m.rise_time_s, 5), "overshoot_pct": _r(m.overshoot_pct, 4),
            "settling_s": _r(m.settling_time_s, 4), "sse_mrad": _r(m.steady_state_error * 1e3, 5),
            "peak_torque_nm": _r(float(np.max(np.abs(tau))), 2),
            "saturated_ms": _r(sat * DT_S * 1e3, 1),
            "chatter_nm": _r(float(np.mean(np.abs(np.diff(tail)))) if len(tail) > 1 else 0.0, 4)}


# ---- running one trial ------------------------------------------------------------


def _bus_address() -> tuple[str, int]:
    """A multicast group and port no other trial of this process has used."""
    n = next(_bus_counter)
    pid = os.getpid()
    h = (pid * 2654435761 + n * 40503) & 0xFFFFFFFF
    group = f"239.77.{(h >> 8) & 0xFF}.{1 + (h & 0xFF) % 254}"
    port = 20000 + (h >> 16) % 40000
    return group, port


def run_trial(spec: dict, *, bus_address: tuple[str, int] | None = None,
              allow_shared_namespace: bool = False) -> dict:
    """Run one trial; the result dict (see the module's doc).

    Must run inside a private network namespace: this process's own
    (armtune.netns.enter) or, with allow_shared_namespace, the one it was
    started in (scripts/armhil-ns: the tests). bus_address forces the group
    and port (the isolation test's negative control)."""
    if not (netns.entered() or (allow_shared_namespace and os.environ.get("ARMHIL_NETNS") == "1")):
        raise TrialError("a trial runs only inside a private network namespace "
                         "(armtune.netns.enter(), or the runners of armtune.runner)")
    spec = copy.deepcopy(spec)
    robot = config.robot()
    if spec.get("links_m"):
        robot["geometry"]["links_m"] = list(spec["links_m"])
    _check_spec(spec)
    rates = config.rates()
    payload = spec["payload_kg"] if spec["payload_kg"] is not None else robot["mass"]["ee_mass_kg"]
    group, port = bus_address or _bus_address()
    t_wall = time.monotonic()
    n_ticks = 1 + sum(int((mv.get("hold_s", 0) + mv.get("window_s", 0)) / DT_S) + 100
                      + (len(mv.get("goals", [])) * 12000) for mv in spec["moves"])

    Plant = _noisy_plant_class()
    plant = Plant(robot, payload_kg=payload)
    plant.setup_noise(spec["encoder_noise_rad"], spec["seed"], n_ticks)
    logdir = Path(tempfile.mkdtemp(prefix="armtune-"))
    fw = bus = stats = None
    stop = threading.Event()
    abort: dict = {}
    try:
        bus = armbus.open_bus("udp_multicast", group, port=port)
        driver = _Driver(spec, plant, bus, robot, stop)
        model_payload = spec.get("model_payload_kg")
        cmd = firmware_cmd("udp_multicast", group, spec["node"], True, config.gains("default"),
                           robot, rates, payload=payload if model_payload is None else model_payload)
        cmd[cmd.index("--can") + 1] = f"udp_multicast:{group}:{port}"
        with open(logdir / "firmware.log", "w") as log:
            fw = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                  preexec_fn=_child_setup("firmware", False))

        def watchdog():
            deadline = t_wall + spec["wall_timeout_s"]
            while not stop.wait(0.2):
                if fw.poll() is not None:
                    tail = (logdir / "firmware.log").read_text()[-500:].strip()
                    abort["reason"] = f"firmware exited with code {fw.returncode}: {tail}"
                    stop.set()
                elif time.monotonic() > deadline:
                    abort["reason"] = (f"timeout: not done after {spec['wall_timeout_s']:g} s of "
                                       f"wall time (at tick {driver.tick})")
                    stop.set()

        dog = threading.Thread(target=watchdog, name="trial-watchdog", daemon=True)
        dog.start()
        from sim_bridge.bridge import run_bridge
        from sim_bridge.faults import FaultSpec

        faults = FaultSpec(rx_drop=spec["loss"], seed=spec["seed"]) if spec["loss"] > 0 else None
        stats = run_bridge(_Tap(bus, driver.on_rx), plant, node=spec["node"], lockstep=True, stop=stop,
                           ee_divider=int(rates["plant_ee_divider"]),
                           status_divider=max(1, round(rates["control_hz"] / rates["status_hz"])),
                           resend_timeout_s=RESEND_TIMEOUT_S, startup_resend_s=0.01,
                           faults=faults, on_tick=driver.on_tick)
        stop.set()
        dog.join()
    finally:
        stop.set()
        procs.stop([fw])
        if bus is not None:
            bus.shutdown()
        plant.close()
    failure = abort.get("reason") or driver.failure
    if abort.get("reason"):
        for mv in spec["moves"][len(driver.moves):]:
            driver.moves.append({**{k: mv[k] for k in mv if k != "goals"}, "status": "failed",
                                 "reason": "not run: " + abort["reason"]})
    counters = {}
    for page in driver.fw_counters.values():
        for k, v in page.items():
            if k.startswith("FC_") and k != "FC_PAGE":
                counters[k[3:].lower()] = int(v)
    result = {
        "label": spec.get("label"),
        "status": "failed" if failure else "ok",
        "reason": failure,
        # "trial": the gains/firmware failed it (a fault, a refusal); "infrastructure":
        # the machine did (a timeout, a crash): a search must not score the latter
        "failure_kind": None if not failure else "infrastructure" if abort.get("reason") else "trial",
        "gains": {k: [driver.active_gains.get(k, {}).get(j) for j in range(3)] for k in GAIN_NAMES},
        "moves": driver.moves,
        "frames_foreign": driver.frames_foreign,
        # how this run went on this machine: not part of the result proper
        # (resends and their echoes depend on the load, the physics does not)
        "run": {"wall_s": round(time.monotonic() - t_wall, 3), "ticks": driver.tick,
                "resends": stats.resends if stats else None,
                "stale_torque": stats.stale_torque if stats else None,
                "frames_ours": driver.frames_ours, "firmware_counters": counters},
    }
    if spec.get("record"):
        result["records"] = driver.records
    if not failure:
        import shutil
        shutil.rmtree(logdir, ignore_errors=True)
    else:
        result["run"]["logs"] = str(logdir)
    return result


def outcome(result: dict) -> dict:
    """A result without how the run went on this machine ("run"): what must
    be the same for the same spec, whichever runner ran it."""
    return {k: v for k, v in result.items() if k != "run"}


def run_isolated(spec: dict) -> dict:
    """run_trial in a fresh process in a fresh private namespace (`python -m
    armtune.trial`): what a Ray task calls, since a Ray worker has threads and
    cannot move into a namespace itself."""
    import json
    import sys

    r = subprocess.run([sys.executable, "-m", "armtune.trial"], input=json.dumps(spec),
                       capture_output=True, text=True)
    if r.returncode != 0 or not r.stdout.strip():
        return failed_result(spec, f"trial process exited with code {r.returncode}: "
                             + (r.stderr.strip().splitlines() or ["(no output)"])[-1])
    return json.loads(r.stdout)


def failed_result(spec: dict, reason: str, kind: str = "infrastructure") -> dict:
    """The result of a trial that could not run at all: every move failed.
    kind: "infrastructure" (a crash, a timeout) or "spec" (bad input)."""
    return {"label": spec.get("label"), "status": "failed", "reason": reason,
            "failure_kind": kind,
            "gains": {k: [None] * 3 for k in GAIN_NAMES},
            "moves": [{**{k: mv[k] for k in mv if k != "goals"}, "status": "failed",
                       "reason": "not run: " + reason} for mv in spec.get("moves", [])],
            "frames_foreign": None,
            "run": {"wall_s": None, "ticks": None, "resends": None, "stale_torque": None,
                    "frames_ours": None, "firmware_counters": {}}}


def main() -> int:
    """`python -m armtune.trial`: one trial spec (JSON) on stdin, its result
    (JSON) on stdout, run in a private network namespace of its own."""
    import json
    import sys

    spec = json.loads(sys.stdin.read())
    try:
        netns.enter()
        result = run_trial(spec)
    except TrialError as e:
        result = failed_result(spec, str(e), "spec")
    except ArmhilError as e:
        result = failed_result(spec, str(e))
    except Exception as e:   # a crash is a failed trial with its reason, never a lost one
        result = failed_result(spec, f"internal error: {type(e).__name__}: {e}")
    sys.stdout.write(json.dumps(result) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
