"""What must hold on every tick of every rig run, whatever the host or the
plant does: the firmware's invariants, stated once, checked over a run's
recorded frames in batches (numpy over the Recording, a Python step only
where the host acted or the firmware reported something).

    from armrig import invariants
    bad = invariants.check(rig)                      # [Violation, ...], [] if all hold
    invariants.check(rig, skip={"torque_within_effort_limit": "why"})
    invariants.assert_hold(rig)                      # InvariantViolation naming each one

Every rig run is checked: `armrig.scenario.run`, `armctl demo`, `armctl
explore`, and a test's `rig`/`rig_factory` through the pytest plugin (a test
opts out of one by name with `@pytest.mark.armhil_invariants(skip={NAME:
"reason"})`, a scenario with `[scenario] skip_invariants = {NAME = "reason"}`).
INVARIANTS lists them, each with its reason and the frames it reads
(docs/invariants.md is the same list in words).

How a run is read (the rig's lockstep, armrig.rig): ENCODER(k) is step k of
the firmware and TORQUE_SETPOINT(k) its answer; a frame the host sends at
tick k arrives after step k and acts from step k + 1 on, so "within one
tick" means the next torque frame after the frame's arrival. The checks
follow the state machine of fw/ctrl.h (LEGAL) from the host's frames and the
firmware's answers: a stop the host did not ask for (a braked torque frame
in ENABLED) is a fault the firmware detected, and must be reported as one.
The limits come from the firmware's own configuration of the run (`armfw
--print-config` with the rig's options) and the parameter table
(armhil.fwcore.param_limits); counters are compared modulo their width.
"""

from __future__ import annotations

import json
import math
import subprocess
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable, Iterable, Mapping

import numpy as np

from armproto import ArmhilError
from armproto.dbc import NODE_MASK, codes, db, decode_fields, signal
from armproto.ticks import DT_S, TICK_MOD

from armhil.client import COUNTER_NAMES
from armhil.columns import decode_columns

#: fw/ctrl.h's state machine: BOOT -> IDLE (first encoder frame) -> ENABLED
#: (ENABLE) -> IDLE (DISABLE); any -> ESTOP; ENABLED -> FAULT; FAULT/ESTOP ->
#: IDLE (CLEAR_FAULT), or BOOT if no encoder frame was ever seen.
LEGAL = frozenset({("BOOT", "IDLE"), ("IDLE", "ENABLED"), ("ENABLED", "IDLE"),
                   ("ENABLED", "FAULT"), ("FAULT", "IDLE"), ("ESTOP", "IDLE"), ("FAULT", "BOOT"),
                   ("ESTOP", "BOOT"), *((s, "ESTOP") for s in ("BOOT", "IDLE", "ENABLED", "FAULT"))})
#: Transitions of LEGAL the code cannot take, and why (make coverage counts
#: them apart): a FAULT is only entered from ENABLED, which needs an encoder
#: frame first, so CLEAR_FAULT from FAULT always finds one.
UNREACHABLE = {("FAULT", "BOOT"): "FAULT is entered only from ENABLED, after an encoder frame, "
                                  "so CLEAR_FAULT from FAULT always leads to IDLE"}


@dataclass(frozen=True)
class Invariant:
    name: str
    reason: str                  # why it must hold
    reads: tuple[str, ...]       # the frames it reads


INVARIANTS: tuple[Invariant, ...] = (
    Invariant("brake_means_zero_torque",
              "a torque frame that requests the brake carries zero torque on every joint: a drive "
              "told to brake and to push at once does either",
              ("TORQUE_SETPOINT",)),
    Invariant("stopped_outside_enabled",
              "outside ENABLED the torque is zero and the brake requested, from the first torque "
              "frame after the ESTOP, the DISABLE or the fault (within one tick of its arrival) "
              "until an ENABLE is accepted",
              ("ESTOP", "COMMAND", "COMMAND_ACK", "TORQUE_SETPOINT")),
    Invariant("torque_within_effort_limit",
              "no joint's torque beyond its effort limit in force (the configuration's, or the "
              "last PARAM_SET of effort_limit acknowledged), to the wire's half step",
              ("TORQUE_SETPOINT", "PARAM_ACK")),
    Invariant("transitions_of_the_state_machine",
              "every state the firmware reports is the state fw/ctrl.h's machine is in after the "
              "frames it has seen: only its transitions, each with its cause (ENABLE, DISABLE, "
              "CLEAR_FAULT, ESTOP, a fault only from ENABLED)",
              ("FW_STATUS", "COMMAND_ACK", "GOAL_STATUS", "ESTOP", "COMMAND", "TORQUE_SETPOINT")),
    Invariant("commands_answered_by_the_machine",
              "every COMMAND and ESTOP is acknowledged with the result the state machine gives "
              "(ok, wrong_state, unknown_command)",
              ("COMMAND", "ESTOP", "COMMAND_ACK")),
    Invariant("motion_only_when_enabled",
              "a goal or joint target is accepted only in ENABLED, and refused as WRONG_STATE "
              "only outside it",
              ("CART_GOAL", "JOINT_TARGET", "GOAL_STATUS")),
    Invariant("every_request_answered_once",
              "every well-formed CART_GOAL, JOINT_TARGET (a refused stream too), COMMAND, "
              "ESTOP, PARAM_SET and PARAM_GET gets exactly one answer, in the tick it arrives "
              "(a Cartesian line whose end has a solution: from the step that ends its check, "
              "LineGoalAnswerSteps steps on, or ABORTED/REJECTED wrong_state or fault when a "
              "newer goal or a stop ends the check first); nothing is answered that was not asked",
              ("CART_GOAL", "JOINT_TARGET", "COMMAND", "ESTOP", "PARAM_SET", "PARAM_GET",
               "GOAL_STATUS", "COMMAND_ACK", "PARAM_ACK")),
    Invariant("one_final_status_per_goal",
              "every accepted CART_GOAL ends in exactly one final GOAL_STATUS (reached or "
              "aborted): before another is accepted, when the arm leaves ENABLED, by the goal "
              "timeout at the latest; no final status for a goal that is not under way",
              ("CART_GOAL", "GOAL_STATUS")),
    Invariant("reached_within_tolerance",
              "a goal called reached is within the reach tolerance of the plant's true tip at "
              "that tick (GS_ERROR too), after the settle time",
              ("GOAL_STATUS", "CART_GOAL", "truth")),
    Invariant("accepted_goal_reachable",
              "an accepted CART_GOAL lies in the workspace of the configured arm (shells, floor, "
              "joint limits) to within 1 mm",
              ("CART_GOAL", "GOAL_STATUS")),
    Invariant("params_read_back",
              "a PARAM_SET acknowledged OK is in force with the value sent, a refused one "
              "changes nothing, a PARAM_GET reads the value in force, and a value is refused "
              "exactly when the parameter table says (range, flag, whole, effort and i_clamp "
              "order, Nyquist)",
              ("PARAM_SET", "PARAM_GET", "PARAM_ACK")),
    Invariant("counters_never_decrease",
              "FW_COUNTERS and FW_STATUS counters only grow (modulo their width)",
              ("FW_COUNTERS", "FW_STATUS")),
    Invariant("rejections_counted_by_cause",
              "every frame handed to the firmware is counted (frames_rx) and every rejected one "
              "once, under its cause (bad_length, unknown_id, bad_value, wrong_state, "
              "bad_sequence; frames_rejected their sum), encoder ticks lost and faults too, "
              "in the heartbeat after it",
              ("FW_COUNTERS", "FW_STATUS", "every frame")),
    Invariant("fault_named",
              "FAULT always names its fault, the same one until CLEAR_FAULT; IDLE, ENABLED and "
              "BOOT name none",
              ("FW_STATUS", "GOAL_STATUS")),
    Invariant("encoder_gap_stops",
              "lockstep: an encoder tick missing while ENABLED stops the arm at the next encoder "
              "frame (ENCODER_SEQUENCE)",
              ("ENCODER_FEEDBACK", "TORQUE_SETPOINT")),
    Invariant("encoder_jump_stops",
              "a joint that moves more than encoder_jump per tick while ENABLED stops the arm in "
              "that tick (ENCODER_JUMP)",
              ("ENCODER_FEEDBACK", "TORQUE_SETPOINT")),
    Invariant("joint_limit_stops",
              "a measured joint beyond its limit and margin while ENABLED stops the arm in that "
              "tick (JOINT_LIMIT)",
              ("ENCODER_FEEDBACK", "TORQUE_SETPOINT")),
    Invariant("saturation_stops",
              "a joint at its effort limit for saturation_ms while ENABLED stops the arm (within "
              "10 ticks more: the wire cannot tell a torque at its limit from one 0.05 N*m below; "
              "TORQUE_SATURATION)",
              ("TORQUE_SETPOINT", "PARAM_ACK")),
    Invariant("host_timeout_stops",
              "streamed set points that stop for host_timeout_ms while ENABLED stop the arm "
              "(HOST_TIMEOUT)",
              ("JOINT_TARGET", "TORQUE_SETPOINT")),
    Invariant("heartbeat_every_period",
              "FW_STATUS and the next FW_COUNTERS page after every rate/status_hz control steps, "
              "pages in turn; SETPOINT_TRACE every trace_divider steps",
              ("FW_STATUS", "FW_COUNTERS", "SETPOINT_TRACE", "ENCODER_FEEDBACK")),
)
NAMES = {i.name: i for i in INVARIANTS}
#: saturation_stops allows this many ticks more than saturation_ms: the wire's
#: 0.1 N*m cannot tell a torque at its limit from one just below it.
SAT_SLACK = 10
#: At most this many violations of one invariant are kept (the first one
#: says what broke; the rest is usually its consequence).
KEEP = 3


class InvariantError(ArmhilError):
    """An invariant name that does not exist, or a run that cannot be checked."""


@dataclass
class Violation:
    """One invariant that did not hold, where, and the frames that show it."""

    invariant: str
    tick: int
    what: str
    frames: tuple = ()          # (tick, id, data) of the frames concerned

    def __str__(self) -> str:
        shown = "; ".join(_frame_words(f) for f in self.frames)
        return (f"invariant {self.invariant} violated at tick {self.tick} "
                f"(t = {self.tick * DT_S:.3f} s): {self.what}" + (f" [frames: {shown}]" if shown else ""))


class InvariantViolation(AssertionError):
    """A run broke invariants; the message has one line per violation."""

    def __init__(self, violations: list[Violation], more: dict[str, int] | None = None):
        self.violations = violations
        self.more = dict(more or {})
        lines = [str(v) for v in violations]
        for name, n in (more or {}).items():
            lines.append(f"... and {n} more violations of {name}")
        super().__init__("\n".join(lines))


def _frame_words(f) -> str:
    k, fid, data = f
    m = _BASE.get(fid & ~NODE_MASK)
    return f"tick {k} {m.name if m else 'id'} {fid:03X}#{bytes(data).hex().upper()}"


# ---- the configuration a run had ---------------------------------------------------------

@dataclass(frozen=True)
class Limits:
    """What the firmware of a run was configured with (armfw --print-config),
    in the units the checks use, and what the rig did to the plant."""

    node: int
    lockstep: bool
    rate_hz: int
    status_divider: int
    trace_divider: int
    effort_ceiling_q16: tuple[int, int, int]
    q_min_q28: tuple[int, int, int]
    q_max_q28: tuple[int, int, int]
    margin_q28: int
    links_m: tuple[float, float, float]
    floor_m: float
    reach_tol_m: float
    settle_ticks: int
    goal_timeout_ticks: int
    encoder_jump_q28: int
    saturation_ticks: int
    host_timeout_ticks: int
    params0: Mapping[tuple[int, int], int]     # (param, joint) -> Q16 at boot (joint 0: global)
    encoder_noise_rad: float = 0.0
    frame_loss: float = 0.0
    #: lockstep on a bus model's clock (--sim-clock): the timer's encoder
    #: watchdog trips after encoder_timeout_ticks without an encoder frame
    sim_clock: bool = False
    encoder_timeout_ticks: int = 0

    @classmethod
    def from_config(cls, cfg: Mapping, *, node: int | None = None, encoder_noise_rad: float = 0.0,
                    frame_loss: float = 0.0) -> "Limits":
        """From armfw --print-config's JSON (every value a list)."""
        def one(k):
            return cfg[k][0]

        def q(v, bits):
            return int(round(float(v) * (1 << bits)))

        rate = int(one("rate"))
        prm = _param_ids()
        p0: dict[tuple[int, int], int] = {}
        per_joint = {"p": "kp", "i": "ki", "d": "kd", "i_clamp": "i-clamp", "effort_limit": "effort",
                     "d_filter_hz": "d-filter-hz", "d_on_measurement": "d-on-measurement"}
        glob = {"gravity_comp": "gravity-comp", "payload_kg": "payload", "max_speed": "max-speed",
                "feedforward": "feedforward"}
        for name, key in per_joint.items():
            for j in range(3):
                p0[(prm[name], j)] = q(float(cfg[key][j]), 16)
        for name, key in glob.items():
            p0[(prm[name], 0)] = q(float(one(key)), 16)
        return cls(
            node=int(one("node")) if node is None else node, lockstep=bool(one("lockstep")),
            rate_hz=rate, status_divider=max(1, rate // int(one("status-hz"))),
            trace_divider=int(one("trace-divider")),
            effort_ceiling_q16=tuple(q(v, 16) for v in cfg["effort"]),
            q_min_q28=tuple(q(v, 28) for v in cfg["joint-min"]),
            q_max_q28=tuple(q(v, 28) for v in cfg["joint-max"]),
            margin_q28=q(one("joint-limit-margin"), 28),
            links_m=tuple(float(v) for v in cfg["links"]), floor_m=float(one("floor")),
            reach_tol_m=float(one("reach-tol")), settle_ticks=int(one("settle-ticks")),
            goal_timeout_ticks=_ms_ticks(float(one("goal-timeout")) * 1000, rate),
            encoder_jump_q28=q(one("encoder-jump"), 28),
            saturation_ticks=_ms_ticks(float(one("saturation-ms")), rate),
            host_timeout_ticks=_ms_ticks(float(one("host-timeout-ms")), rate),
            params0=p0, encoder_noise_rad=float(encoder_noise_rad), frame_loss=float(frame_loss),
            sim_clock=bool(cfg.get("sim-clock", [False])[0]),
            encoder_timeout_ticks=_ms_ticks(float(cfg.get("encoder-timeout-ms", [0])[0]), rate))


def _ms_ticks(ms: float, rate_hz: int) -> int:
    """fw ctrl.c's ms_to_ticks: rounded, at least 1 for a non-zero time, 0 is off."""
    ms = int(round(ms))
    if ms == 0:
        return 0
    return max(1, (ms * rate_hz + 500) // 1000)


@lru_cache(maxsize=64)
def _print_config(argv: tuple[str, ...]) -> str:
    r = subprocess.run(list(argv), capture_output=True, text=True, timeout=30)
    if r.returncode != 0:
        raise InvariantError(f"{argv[0]} --print-config refused the rig's options: "
                             f"{(r.stderr or r.stdout).strip()[:300]}")
    return r.stdout


def limits_of(rig) -> Limits:
    """The Limits of a rig's run: its firmware's configuration from the same
    options the rig starts it with (the Cortex-M4 image's from its tree's
    Linux build, whose option table it shares)."""
    fw = rig.firmware
    payload = rig.payload_kg if rig.model_payload_kg is None else rig.model_payload_kg
    argv = fw.command("udp_multicast:239.0.0.1:1", node=rig.node, lockstep=True, gains=rig.gains,
                      robot=rig.robot, rates=rig.rates, payload=payload, extra=rig.firmware_args,
                      sim_clock=bool(getattr(rig, "modelled", False)))
    opts = argv[argv.index("--can") + 2:]
    cfg = json.loads(_print_config((str(fw.table_from), "--print-config", *opts)))
    return Limits.from_config(cfg, node=rig.node, encoder_noise_rad=rig.encoder_noise_rad,
                              frame_loss=rig.frame_loss)


# ---- protocol facts, from the DBC -----------------------------------------------------------

_BASE = {m.frame_id: m for m in db().messages}
_ID = {m.name: m.frame_id for m in db().messages}
_LEN = {m.frame_id: m.length for m in db().messages}
_FW_BASES = frozenset(m.frame_id for m in db().messages if "FIRMWARE" in m.senders)
_PLANT_BASES = frozenset(m.frame_id for m in db().messages if "PLANT" in m.senders)
#: the frames armfw's dispatch hands to a handler (the rest of the DBC it only counts)
_HANDLED = frozenset(_ID[n] for n in ("ESTOP", "ENCODER_FEEDBACK", "JOINT_TARGET", "CART_GOAL",
                                      "COMMAND", "PARAM_SET", "PARAM_GET"))
_STATE = {v: k.upper() for k, v in codes("FW_STATUS", "FS_STATE").items()}
_STATE_CODE = {v: k for k, v in _STATE.items()}
_FAULT = {v: k.upper() for k, v in codes("FW_STATUS", "FS_FAULT").items()}
_FAULT_CODE = {v: k for k, v in _FAULT.items()}
_GS = codes("GOAL_STATUS", "GS_STATUS")
_GS_NAME = {v: k for k, v in _GS.items()}
_REASON = codes("GOAL_STATUS", "GS_REASON")
_KIN_REASONS = frozenset(_REASON[k] for k in ("outside_outer_shell", "inside_inner_shell",
                                              "joint_limit", "below_floor"))
_CMD = codes("COMMAND", "CMD_CODE")
_CA_CODE = codes("COMMAND_ACK", "CA_CODE")
_CA = codes("COMMAND_ACK", "CA_RESULT")
_PA = codes("PARAM_ACK", "PA_RESULT")
_BRANCHES = codes("CART_GOAL", "GOAL_BRANCH")
_JT_MODE = codes("JOINT_TARGET", "JT_MODE")
_JT_ID_BASE = int(db().dbc.attributes["JointTargetGoalIdBase"].value)
_JT_SEQ_MOD = 1 << signal("JOINT_TARGET", "JT_SEQ").length
#: a line goal's ACCEPTED comes this many control steps after the goal, a
#: REJECTED of its check at the latest then (the steps check its samples)
_LINE_STEPS = int(db().dbc.attributes["LineGoalAnswerSteps"].value)
_PA_JOINT_MASK = (1 << signal("PARAM_ACK", "PA_JOINT").length) - 1
_TAU = ("TQ_TAU0", "TQ_TAU1", "TQ_TAU2")
_TAU_STEP = float(signal("TORQUE_SETPOINT", "TQ_TAU0").scale)
_GS_ERROR_STEP = float(signal("GOAL_STATUS", "GS_ERROR").scale)
_Q_STEP = float(signal("ENCODER_FEEDBACK", "ENC_Q0").scale)      # the encoder's resolution, rad
_Q28_PER_WIRE = int(round(_Q_STEP * (1 << 28)))
_LIMIT_SLACK_Q28 = 2     # a joint limit and its margin, each rounded to Q28 once
#: FW_COUNTERS' pages, each counter's page and width (the DBC's multiplexing)
_COUNTER_PAGE: dict[str, tuple[int, int]] = {}
for _s in db().get_message_by_name("FW_COUNTERS").signals:
    if _s.multiplexer_ids:
        _COUNTER_PAGE[_s.name] = (int(_s.multiplexer_ids[0]), _s.length)
_PAGES = max(p for p, _ in _COUNTER_PAGE.values()) + 1
_FS_WIDTH = {s.name: s.length for s in db().get_message_by_name("FW_STATUS").signals}
#: counter signals -> (counter name, width): FW_STATUS's short copies, FW_COUNTERS' pages
_FS_FIELDS = {"FS_FRAMES_RX": ("frames_rx", _FS_WIDTH["FS_FRAMES_RX"]),
              "FS_FRAMES_REJECTED": ("frames_rejected", _FS_WIDTH["FS_FRAMES_REJECTED"]),
              "FS_ENCODER_LOST": ("encoder_lost", _FS_WIDTH["FS_ENCODER_LOST"]),
              "FS_DEADLINE_MISSES": ("deadline_misses", _FS_WIDTH["FS_DEADLINE_MISSES"])}
_FC_FIELDS = {sig: (COUNTER_NAMES[sig], width) for sig, (_, width) in _COUNTER_PAGE.items()}
#: the order fw ctrl.c raises faults in one step (the first wins): the
#: encoder's checks, then check_limits'
_PRIORITY = ("ENCODER_TIMEOUT", "ENCODER_SEQUENCE", "ENCODER_JUMP", "JOINT_LIMIT",
             "FOLLOWING_ERROR", "TORQUE_SATURATION", "HOST_TIMEOUT")


@lru_cache(maxsize=1)
def _param_ids() -> dict[str, int]:
    return codes("PARAM_SET", "PS_PARAM")


@lru_cache(maxsize=1)
def _param_table():
    """{param id: armhil.fwcore.ParamLimits} of the core's parameter table."""
    from armhil import fwcore

    ids = _param_ids()
    return {ids[name]: row for name, row in fwcore.param_limits().items() if name in ids}


# ---- the run, decoded once ----------------------------------------------------------------

class _Run:
    """A recording's frames as numpy columns and the sparse events the walk reads."""

    def __init__(self, rec, lim: Limits):
        node = lim.node
        fr = frames_as_made(rec, node)
        self.frames = fr
        n = len(fr)
        tick = np.fromiter((k for k, _, _ in fr), np.int64, n)
        fid = np.fromiter((f for _, f, _ in fr), np.int64, n)
        ln = np.fromiter((len(d) for _, _, d in fr), np.int64, n)
        self.tick, self.fid = tick, fid
        base = fid & ~NODE_MASK
        ours = (fid & NODE_MASK) == node

        def rows(name):
            b = _ID[name]
            return np.flatnonzero(ours & (base == b) & (ln == _LEN[b]))

        def cols(name, idx, sigs=None):
            return decode_columns(name, b"".join(fr[i][2] for i in idx), sigs)

        # torque frames: one per control step. A frame that repeats the one
        # before's TQ_TICK is its cached torque sent again, no step: a lockstep
        # resend, or on a modelled bus the zero torque a fault found by the
        # timer (the encoder watchdog) or a bus-off sends at once
        ti = rows("TORQUE_SETPOINT")
        t = cols("TORQUE_SETPOINT", ti)
        if len(ti) > 1:
            tq = t["TQ_TICK"].astype(np.int64)
            keep = np.concatenate([[True], tq[1:] != tq[:-1]])
            ti = ti[keep]
            t = {k: v[keep] for k, v in t.items()}
        self.t_idx = ti
        self.t_tick = tick[ti]
        self.t_brake = t["TQ_BRAKE"].astype(bool)
        self.t_tau = np.stack([t[k] for k in _TAU], axis=1) if len(ti) else np.zeros((0, 3))
        self.t_wire = np.rint(self.t_tau / _TAU_STEP).astype(np.int64)
        # encoder frames the firmware got (the plant's; a dropped one is never sent)
        ei = rows("ENCODER_FEEDBACK")
        e = cols("ENCODER_FEEDBACK", ei)
        self.e_tick = tick[ei]
        self.e_wire = e["ENC_TICK"].astype(np.int64)
        self.e_q28 = (np.stack([np.rint(e[f"ENC_Q{j}"] / _Q_STEP) for j in range(3)], axis=1)
                      .astype(np.int64) * _Q28_PER_WIRE) if len(ei) else np.zeros((0, 3), np.int64)
        # the encoder frame of each step (a step answers the encoder frame of its tick)
        pos = np.searchsorted(self.e_tick, self.t_tick)
        pos = np.minimum(pos, max(len(ei) - 1, 0))
        self.step_ok = (len(ei) > 0) & (self.e_tick[pos] == self.t_tick) if len(ei) else np.zeros(len(ti), bool)
        self.s_enc = pos
        self.s_q28 = self.e_q28[pos] if len(ei) else np.zeros((len(ti), 3), np.int64)
        gap = np.zeros(len(ei), np.int64)
        if len(ei) > 1:
            gap[1:] = (self.e_wire[1:] - self.e_wire[:-1]) % TICK_MOD
        self.e_gap = gap
        self.s_gap = gap[pos] if len(ei) else np.zeros(len(ti), np.int64)
        ee = rows("PLANT_EE")
        self.ee_tick = tick[ee]
        tr = rows("SETPOINT_TRACE")
        self.trace_tick = tick[tr]
        # sparse: host frames (delivered to the firmware) and the firmware's reports
        fw_mask = ours & np.isin(base, list(_FW_BASES))
        plant_mask = ours & np.isin(base, list(_PLANT_BASES))
        delivered = ours | (fid == _ID["ESTOP"])
        host_idx = np.flatnonzero(delivered & ~fw_mask & ~plant_mask)
        self.host = [(int(tick[i]), int(i)) for i in host_idx]
        self.host_tick = tick[host_idx]
        self.delivered_other_tick = np.sort(np.concatenate([self.host_tick, self.ee_tick]))
        report = {_ID[n] for n in ("GOAL_STATUS", "COMMAND_ACK", "PARAM_ACK", "FW_STATUS",
                                   "FW_COUNTERS")}
        rep_idx = np.flatnonzero(fw_mask & np.isin(base, list(report)))
        self.reports = []
        for i in rep_idx:
            d = decode_fields(int(fid[i]), fr[i][2], node)
            if d is not None:
                self.reports.append((int(tick[i]), int(i), d[0], d[1]))
        # the truth: row k is the plant after k steps
        tr_ = rec.truth
        self.truth_tick = tr_.tick
        self.truth_tip = tr_.tip

    def frame(self, i: int):
        return self.frames[i]


_RANK = {_ID[n]: k for k, n in enumerate(("TORQUE_SETPOINT", "SETPOINT_TRACE", "FW_STATUS",
                                          "GOAL_STATUS", "FW_COUNTERS"))}


def frames_as_made(rec, node: int) -> list[tuple[int, int, bytes]]:
    """(tick, id, data) of a run in the order the firmware made and heard
    them: a modelled bus's in _firmware_order (arbitration delivers a
    heartbeat queued before an answer after it), an ideal bus's as recorded."""
    return _firmware_order(rec, node) if getattr(rec, "modelled", False) and rec.bus else rec.frames()


def _firmware_order(rec, node: int) -> list[tuple[int, int, bytes]]:
    """A modelled bus's frames (run.bus: the order of their ends) in the
    order the firmware saw and made them, ticked as the ideal bus ticks
    them: every frame it receives in arrival order (its end), each followed
    by what the firmware sent in answer (submitted at that arrival, or
    after it: its timer), the frames of an encoder frame's control step as
    ctrl.c sends them (the goal statuses the step sends before its torque,
    in the block before, then the torque, the trace, the heartbeat). A step's frames carry its
    encoder frame's tick (the plant sends it at k * dt); a frame received
    between two steps carries the tick of the step before it."""
    from armproto.ticks import DT_S

    dt = round(DT_S * 1e9)
    rows = rec.bus
    fw_rows, inputs = [], []
    for fid, data, sender, submitted, queued, start, end, *_ in rows:
        if sender.startswith("firmware") and (fid & NODE_MASK) == node:
            fw_rows.append((submitted, fid, bytes(data)))
        elif (fid & NODE_MASK) == node or fid == _ID["ESTOP"]:
            inputs.append((end, submitted, fid, bytes(data)))
    # what the firmware made and the bus had not carried yet when the run
    # ended (an answer still in its queue) is the firmware's all the same
    for fid, data, sender, submitted, *_ in getattr(rec, "pending", []):
        if sender.startswith("firmware") and (fid & NODE_MASK) == node:
            fw_rows.append((submitted, fid, bytes(data)))
    fw_rows.sort(key=lambda r: r[0])              # stable: the bus's order within one instant
    ends = np.array([e for e, *_ in inputs], np.int64)
    caused: list[list] = [[] for _ in inputs]
    early: list = []                        # sent before the firmware heard anything
    later: list[list] = [[] for _ in inputs]    # sent after an arrival: the firmware's timer
    for n, (sub, fid, data) in enumerate(fw_rows):
        i = int(np.searchsorted(ends, sub, side="right")) - 1
        if i < 0:
            early.append((n, fid, data))
        elif sub == ends[i]:
            caused[i].append((n, fid, data))
        else:
            later[i].append((n, fid, data))
    out: list[tuple[int, int, bytes]] = [(0, fid, data) for _, fid, data in early]
    block = 0
    enc, gs_id, st_id = _ID["ENCODER_FEEDBACK"], _ID["GOAL_STATUS"], _ID["FW_STATUS"]
    last_gs = None
    for (end, sub, fid, data), outs, timer in zip(inputs, caused, later):
        if fid & ~NODE_MASK == enc:
            prev, block = block, int(sub // dt)
            out.append((block, fid, data))
            finals, rest = [], []
            heartbeat = any(ofid & ~NODE_MASK == st_id for _, ofid, _ in outs)
            repeated = False
            for n, ofid, odata in outs:
                if ofid & ~NODE_MASK != gs_id or len(odata) != 8:
                    rest.append((n, ofid, odata))
                elif heartbeat and not repeated and odata == last_gs:
                    repeated = True                # the heartbeat's repeat of the last status
                    rest.append((n, ofid, odata))
                else:
                    # a goal's status the step sent before its torque: a
                    # final one, a fault's end of a goal or of a line's
                    # check, a line's answer (and the end of the goal it supersedes)
                    finals.append((n, ofid, odata))
                    last_gs = odata
            out += [(prev, f, d) for _, f, d in finals]          # before this step's torque
            rest.sort(key=lambda x: (_RANK.get(x[1] & ~NODE_MASK, 9), x[0]))
            out += [(block, f, d) for _, f, d in rest]
            out += [(block, f, d) for _, f, d in timer]           # before the next step
            for _, f, d in timer:
                if f & ~NODE_MASK == gs_id:
                    last_gs = d
        else:
            out.append((block, fid, data))
            out += [(block, f, d) for _, f, d in outs + timer]
            for _, f, d in outs + timer:
                if f & ~NODE_MASK == gs_id:
                    last_gs = d
    return out


# ---- the walk: fw/ctrl.h's machine along the run ------------------------------------------------

class _Walk:
    """Follows the state machine through the run and collects violations."""

    def __init__(self, run: _Run, lim: Limits):
        self.run, self.lim = run, lim
        self.out: dict[str, list[Violation]] = {}
        self.more: dict[str, int] = {}
        self.state = "BOOT"
        self.fault = 0
        self.fault_known = True        # False after a stop the firmware detected, until it names it
        self.cause: tuple[str, int, int | None] = ("boot", 0, None)   # why not ENABLED: (what, tick, frame)
        self.goal: dict | None = None  # the CART_GOAL under way
        self.line: dict | None = None  # a line CART_GOAL whose check is under way (no answer yet)
        self.pool: dict[int, list] = {}   # tick -> [[answer, taken], ...]: the firmware's answers
        self.params = dict(lim.params0)
        self.streaming = False
        self.stream_seq = 0
        self.stream_step: int | None = None   # step index of the last stream set point accepted
        self.cnt = {"bad_length": 0, "unknown_id": 0, "bad_value": 0, "wrong_state": 0,
                    "bad_sequence": 0, "faults": 0}
        self.sat_run = 0               # consecutive ENABLED steps with a joint at its limit
        self.enabled_steps = 0         # ENABLED steps since the goal under way was accepted
        self.fault_allowed: set[int] | None = None   # the codes a detected stop may name
        self.heartbeats: list = []     # (step, tick, frame) of each FW_STATUS
        self.pages: list = []          # (step, tick, frame, page) of each FW_COUNTERS
        self.samples: list = []        # counter frames with what they must read
        self.steps_done = 0
        #: the last block: it may be incomplete (see missing())
        self.open_tick = int(run.t_tick[-1]) if len(run.t_tick) else 0

    # -- bookkeeping --------------------------------------------------------------------
    def bad(self, name: str, tick: int, what: str, *frames) -> None:
        lst = self.out.setdefault(name, [])
        if len(lst) >= KEEP:
            self.more[name] = self.more.get(name, 0) + 1
            return
        fr = tuple(self.run.frame(i) for i in frames if i is not None)
        lst.append(Violation(name, int(tick), what, fr))

    def missing(self, tick: int, what: str, i: int) -> None:
        """An answer that is not in the recording: a violation, unless its
        block is the run's last, which a rig on a bus may end before all of
        it has arrived (it waits for each tick's torque, not the rest)."""
        if tick < self.open_tick:
            self.bad("every_request_answered_once", tick, what, i)

    def leave(self, state: str, what: str, tick: int, frame: int | None) -> None:
        self.state = state
        if state != "ENABLED":
            self.cause = (what, tick, frame)

    # -- the firmware's reports -------------------------------------------------------------
    def report_state(self, tick: int, i: int, name: str, state_code: int, fault_code: int | None,
                     where: str) -> None:
        st = _STATE.get(int(state_code), f"STATE_{int(state_code)}")
        if fault_code is not None:
            self.check_fault_code(tick, i, st, int(fault_code), where)
        if st != self.state:
            self.bad("transitions_of_the_state_machine", tick,
                     f"{where} says {st}, but after the frames it has seen the firmware is "
                     f"{self.state} ({self.cause_words()})", self.cause[2], i)

    def check_fault_code(self, tick: int, i: int, st: str, code: int, where: str) -> None:
        if st == "FAULT":
            if code == 0:
                self.bad("fault_named", tick, f"{where} says FAULT without a fault code", i)
            elif not self.fault_known and self.state == "FAULT":
                if self.fault_allowed is not None and code not in self.fault_allowed:
                    want = " or ".join(_FAULT[c] for c in sorted(self.fault_allowed))
                    self.bad("fault_named", tick, f"{where} names fault {_FAULT.get(code, code)}; "
                             f"the watchdog due at tick {self.cause[1]} is {want}", self.cause[2], i)
                self.fault, self.fault_known = code, True
            elif self.state == "FAULT" and code != self.fault:
                self.bad("fault_named", tick, f"{where} names fault {_FAULT.get(code, code)}, but "
                         f"the fault latched is {_FAULT.get(self.fault, self.fault)}", self.cause[2], i)
        elif st in ("IDLE", "ENABLED", "BOOT") and code != 0:
            self.bad("fault_named", tick, f"{where} names fault {_FAULT.get(code, code)} in {st}", i)

    def cause_words(self) -> str:
        what, tick, _ = self.cause
        if self.state == "ENABLED":
            return "enabled"
        return f"{what} at tick {tick}"

    # -- the driver -------------------------------------------------------------------------
    def drive(self) -> None:
        """The run in the order the firmware saw it: steps (spans of them,
        checked in numpy), the reports each step made, the host's frames of
        each tick with the answers to them."""
        run = self.run
        points = []          # (tick, phase, order, payload); phase 0/2: a step's reports, 3: host frames
        # a host frame is answered in the block of the last step before it
        # (a dropped encoder frame leaves its tick without a step of its own)
        host: dict[int, list[tuple[int, int]]] = {}
        for t, i in run.host:
            b = int(np.searchsorted(run.t_tick, t, side="right")) - 1
            host.setdefault(int(run.t_tick[b]) if b >= 0 else t, []).append((t, i))
        answers: dict[int, list] = {}
        last_gs = None
        prev_name = prev_tick = None
        for rep in run.reports:
            t, i, name, sig = rep
            data = run.frame(i)[2]
            if name in ("FW_STATUS", "FW_COUNTERS"):
                s = int(np.searchsorted(run.t_tick, t))
                points.append((t, 2, i, ("step", s, rep)))
            elif name == "GOAL_STATUS":
                st, reason = int(sig["GS_STATUS"]), int(sig["GS_REASON"])
                if prev_name == "FW_STATUS" and prev_tick == t and data == last_gs:
                    pass                            # the heartbeat's repeat of the last status
                elif st == _GS["reached"] or (st == _GS["aborted"] and reason in
                                              (_REASON["timeout"], _REASON["fault"])) or (
                        st == _GS["rejected"] and reason == _REASON["fault"]):
                    # a step's: reached, the goal timeout, a fault's end of
                    # the goal or of a line's check
                    s = int(np.searchsorted(run.t_tick, t, side="right"))   # the next step's, before its torque
                    tk = int(run.t_tick[s]) if s < len(run.t_tick) else t + 1
                    points.append((tk, 0, i, ("step", s, rep)))
                else:
                    answers.setdefault(t, []).append(rep)
                last_gs = data
            else:
                answers.setdefault(t, []).append(rep)
            prev_name, prev_tick = name, t
        self.pool = {t: [[a, False] for a in lst] for t, lst in answers.items()}
        for t in set(host) | set(answers):
            points.append((t, 3, 0, ("host", host.get(t, []))))
        points.sort(key=lambda p: (p[0], p[1], p[2]))
        k = 0
        n = len(run.t_tick)
        for t, phase, _, payload in points:
            if payload[0] == "step":
                s = payload[1]
                end = min(s + 1, n)
            else:
                end = int(np.searchsorted(run.t_tick, t, side="right"))
            if end > k:
                self.span(k, end)
                k = end
            self.steps_done = k
            if payload[0] == "step":
                self.report(payload[2], payload[1], phase)
            else:
                self.host_frames(t, payload[1])
        if k < n:
            self.span(k, n)
        self.steps_done = n

    def span(self, a: int, b: int) -> None:
        """Steps a..b-1 with no report in between: torque checks, watchdogs,
        fault onsets; the state changes at most once (ENABLED -> FAULT)."""
        run = self.run
        if a >= b:
            return
        self.line_overdue(a)
        ln = self.line
        if ln is not None and ln.get("fault_at") is not None and ln["fault_at"] < a:
            self.bad("every_request_answered_once", int(run.t_tick[ln["fault_at"]]),
                     f"{self.line_words(ln)} was being checked when the arm stopped, and no "
                     "GOAL_STATUS (rejected, fault) answered it", ln["frame"],
                     int(run.t_idx[ln["fault_at"]]))
            self.line = None
        g = self.goal
        if g is not None and g.get("fault_at") is not None and g["fault_at"] < a:
            self.bad("one_final_status_per_goal", int(run.t_tick[g["fault_at"]]),
                     f"goal {g['id']} (accepted at tick {g['tick']}) was under way when the arm "
                     "stopped, and no final GOAL_STATUS (aborted, fault) ended it", g["frame"],
                     int(run.t_idx[g["fault_at"]]))
            self.goal = None
        brake = run.t_brake[a:b]
        both = brake & np.any(run.t_wire[a:b] != 0, axis=1)
        if both.any():
            m = a + int(np.argmax(both))
            self.bad("brake_means_zero_torque", int(run.t_tick[m]),
                     f"TORQUE_SETPOINT requests the brake with torque "
                     f"{run.t_tau[m].round(1).tolist()} N*m", int(run.t_idx[m]))
        if self.state == "BOOT":
            # the first encoder frame: BOOT -> IDLE (an e-stop before it stays latched)
            self.state = "IDLE"
            self.cause = ("the start (BOOT -> IDLE at the first encoder frame)", int(run.t_tick[a]), None)
        if self.state != "ENABLED":
            self.sat_run = 0
            self.stopped(a, b)
            return
        self.enabled_span(a, b)

    def stopped(self, a: int, b: int) -> None:
        run = self.run
        free = ~run.t_brake[a:b]
        if free.any():
            i = a + int(np.argmax(free))
            self.bad("stopped_outside_enabled", int(run.t_tick[i]),
                     f"TORQUE_SETPOINT without the brake ({run.t_tau[i].round(1).tolist()} N*m) in "
                     f"{self.state}, {int(run.t_tick[i]) - self.cause[1]} tick(s) after "
                     f"{self.cause[0]} at tick {self.cause[1]}: expected zero torque and the brake "
                     "from the next torque frame on", self.cause[2], int(run.t_idx[i]))

    def effort_wire(self) -> np.ndarray:
        eff = np.array([self.params[(_param_ids()["effort_limit"], j)] for j in range(3)], float)
        return np.rint(eff / 65536.0 / _TAU_STEP).astype(np.int64)

    def predictions(self, a: int, b: int):
        """The first step in a..b-1 at which a watchdog must stop the arm:
        (index, fault name, invariant), the highest priority first (the
        order fw ctrl.c checks them in), or None."""
        run, lim = self.run, self.lim
        found = []
        ok = run.step_ok[a:b]
        if lim.lockstep:
            g = (run.s_gap[a:b] > 1) & (run.s_gap[a:b] <= TICK_MOD // 2) & ok
            if g.any():
                found.append((a + int(np.argmax(g)), "ENCODER_SEQUENCE", "encoder_gap_stops"))
            if lim.sim_clock and lim.encoder_timeout_ticks:
                # on a bus model's clock the timer counts the ticks without an
                # encoder frame: a gap past the timeout tripped it before this step
                t = (run.s_gap[a:b] > lim.encoder_timeout_ticks) & (run.s_gap[a:b] <= TICK_MOD // 2) & ok
                if t.any():
                    found.append((a + int(np.argmax(t)), "ENCODER_TIMEOUT", "encoder_gap_stops"))
        if lim.encoder_jump_q28 > 0 and len(run.e_q28):
            e = run.s_enc[a:b]
            prev = np.maximum(e - 1, 0)
            dq = np.abs(run.e_q28[e] - run.e_q28[prev])
            gap = run.e_gap[e]
            gap = np.where((gap >= 1) & (gap <= TICK_MOD // 2), gap, 1)
            jump = (np.any(dq > lim.encoder_jump_q28 * gap[:, None] + _Q28_PER_WIRE, axis=1)
                    & (e > 0) & ok)
            if jump.any():
                found.append((a + int(np.argmax(jump)), "ENCODER_JUMP", "encoder_jump_stops"))
        q = run.s_q28[a:b]
        # the measured joint is the wire's value exactly (proto.c: raw * 4096);
        # the limit and its margin, decimals, may round one Q28 unit apart here
        # and in the firmware's parser
        lo = np.array(lim.q_min_q28) - lim.margin_q28 - _LIMIT_SLACK_Q28
        hi = np.array(lim.q_max_q28) + lim.margin_q28 + _LIMIT_SLACK_Q28
        beyond = np.any((q < lo) | (q > hi), axis=1) & ok
        if beyond.any():
            found.append((a + int(np.argmax(beyond)), "JOINT_LIMIT", "joint_limit_stops"))
        if lim.saturation_ticks:
            at = np.any(np.abs(run.t_wire[a:b]) >= self.effort_wire(), axis=1) & ~run.t_brake[a:b]
            runlen = _runs(at, self.sat_run)
            due = np.zeros(b - a, bool)          # the flag of step s-1 is counted in step s
            # + SAT_SLACK: a torque within half a wire step of its limit reads as at it
            due[1:] = runlen[:-1] >= lim.saturation_ticks + SAT_SLACK
            due[0] = self.sat_run >= lim.saturation_ticks + SAT_SLACK
            if due.any():
                found.append((a + int(np.argmax(due)), "TORQUE_SATURATION", "saturation_stops"))
        if self.streaming and self.stream_step is not None and lim.host_timeout_ticks:
            due_at = self.stream_step + lim.host_timeout_ticks + 1
            if a <= due_at < b:
                found.append((due_at, "HOST_TIMEOUT", "host_timeout_stops"))
        if not found:
            return None
        return min(found, key=lambda f: (f[0], _PRIORITY.index(f[1])))

    def enabled_span(self, a: int, b: int) -> None:
        run, lim = self.run, self.lim
        eff_nm = np.array([self.params[(_param_ids()["effort_limit"], j)] for j in range(3)]) / 65536.0
        over = np.abs(run.t_tau[a:b]) > eff_nm + _TAU_STEP / 2 + 1e-9
        if over.any():
            i = a + int(np.argmax(np.any(over, axis=1)))
            j = int(np.argmax(over[i - a]))
            self.bad("torque_within_effort_limit", int(run.t_tick[i]),
                     f"TORQUE_SETPOINT.TQ_TAU{j} = {run.t_tau[i, j]:g} N*m beyond the effort limit "
                     f"{eff_nm[j]:g} N*m of joint {j}", int(run.t_idx[i]))
        pred = self.predictions(a, b)
        braked = run.t_brake[a:b]
        m = a + int(np.argmax(braked)) if braked.any() else None
        if pred is not None and (m is None or m > pred[0]):
            p, fault, inv = pred
            self.bad(inv, int(run.t_tick[p]), f"{_watchdog_words(inv, self, p)}: expected the arm "
                     f"stopped (FAULT {fault}) in this tick's TORQUE_SETPOINT, which is "
                     f"{run.t_tau[p].round(1).tolist()} N*m without the brake",
                     int(run.t_idx[p - 1]) if p > 0 else None, int(run.t_idx[p]))
        self.advance_enabled(a, b if m is None else m + 1)
        if m is None:
            return
        # a stop the firmware decided on: a fault, which it must name
        self.cnt["faults"] += 1
        self.sat_run = 0
        self.leave("FAULT", "the fault the firmware detected", int(run.t_tick[m]), int(run.t_idx[m]))
        self.fault, self.fault_known = 0, False
        if pred is not None and pred[0] == m:
            # the watchdog due here, or one that ctrl.c checks before it and
            # that is not predicted (FOLLOWING_ERROR: the set points of
            # untraced ticks are not on the bus)
            k = _PRIORITY.index(pred[1])
            self.fault_allowed = {_FAULT_CODE[pred[1]]} | (
                {_FAULT_CODE["FOLLOWING_ERROR"]} if k > _PRIORITY.index("FOLLOWING_ERROR") else set())
        else:
            self.fault_allowed = None
        if self.goal is not None:
            self.goal["fault_at"] = m
        self.line_overdue(m)             # due at the fault's step: its check did not run
        if self.line is not None:
            self.line["fault_at"] = m
            self.line.pop("overdue", None)
        if m + 1 < b:
            self.stopped(m + 1, b)

    def advance_enabled(self, a: int, b: int) -> None:
        """ENABLED steps a..b-1 ran (b-1 may be the one that stopped)."""
        run, lim = self.run, self.lim
        if b <= a:
            return
        at = np.any(np.abs(run.t_wire[a:b]) >= self.effort_wire(), axis=1) & ~run.t_brake[a:b]
        self.sat_run = int(_runs(at, self.sat_run)[-1])
        if self.line is not None:
            s = self.line_steps(a, b)
            if s is not None:
                # the goal before counts to the step that accepted the line,
                # which ends it (superseded) and counts as the line's first
                self.goal_steps(a, s)
                self.accept_line(s)
                a = s
        self.goal_steps(a, b)

    def goal_steps(self, a: int, b: int) -> None:
        """ENABLED steps a..b-1 of the goal under way: its timeout."""
        run, lim = self.run, self.lim
        g = self.goal
        if g is None or not lim.goal_timeout_ticks or b <= a:
            return
        before = self.enabled_steps
        self.enabled_steps += b - a
        last = _timeout_step(lim)
        if before >= last or self.enabled_steps > last:
            due = a + max(last - before, 1) - 1
            self.bad("one_final_status_per_goal", int(run.t_tick[min(due, len(run.t_tick) - 1)]),
                     f"goal {g['id']} (accepted at tick {g['tick']}) has no final status "
                     f"{last} ENABLED steps after acceptance (the goal timeout of "
                     f"{lim.goal_timeout_ticks} steps of control time, counted from 0 in the "
                     "first)", g["frame"])
            self.goal = None

    # -- reports ------------------------------------------------------------------------------------
    def report(self, rep, step: int, phase: int) -> None:
        tick, i, name, s = rep
        if name == "FW_STATUS":
            self.report_state(tick, i, name, s["FS_STATE"], s["FS_FAULT"], "FW_STATUS")
            self.heartbeats.append((step, tick, i))
            self.samples.append((step, tick, i, "FW_STATUS", s, self.counts_now(step)))
        elif name == "FW_COUNTERS":
            self.pages.append((step, tick, i, int(s["FC_PAGE"])))
            self.samples.append((step, tick, i, "FW_COUNTERS", s, self.counts_now(step)))
        elif name == "GOAL_STATUS":
            self.step_final(rep, step)

    def counts_now(self, step: int) -> dict:
        """What each counter must read in the telemetry of step `step`."""
        c = dict(self.cnt)
        c["step"] = step
        return c

    def step_final(self, rep, step: int) -> None:
        """A GOAL_STATUS the firmware sent from control step `step`: REACHED,
        or ABORTED by the goal timeout or a fault."""
        tick, i, _, s = rep
        gid, st, reason = int(s["GS_GOAL_ID"]), int(s["GS_STATUS"]), int(s["GS_REASON"])
        g = self.goal
        self.report_state(tick, i, "GOAL_STATUS", s["GS_STATE"], s["GS_FAULT"], "GOAL_STATUS")
        words = f"{_GS_NAME.get(st, st)} ({_reason(reason)}) for goal {gid}"
        if st == _GS["rejected"]:
            ln = self.line
            if ln is None or ln["id"] != gid or ln.get("fault_at") is None:
                self.bad("every_request_answered_once", tick, f"GOAL_STATUS {words}, but "
                         + (f"the arm has not stopped since {self.line_words(ln)}" if ln and ln["id"] == gid
                            else "no line goal was being checked"), i)
            if ln is not None and ln["id"] == gid:
                self.line = None
            return
        if g is None or g["id"] != gid:
            self.bad("one_final_status_per_goal", tick, f"GOAL_STATUS {words}, but "
                     + (f"goal {g['id']} is the one under way" if g else "no goal is under way"), i)
            return
        if st == _GS["reached"]:
            self.check_reached(g, tick, i, s, step)
        elif reason == _REASON["fault"] and g.get("fault_at") is None:
            self.bad("one_final_status_per_goal", tick, f"GOAL_STATUS {words}, but the arm did not "
                     "stop", i)
        elif reason == _REASON["timeout"] and self.enabled_steps < _timeout_step(self.lim):
            self.bad("one_final_status_per_goal", tick, f"GOAL_STATUS {words} after "
                     f"{self.enabled_steps} ENABLED steps, before the goal timeout of "
                     f"{self.lim.goal_timeout_ticks} steps of control time (its step "
                     f"{_timeout_step(self.lim)})", g["frame"], i)
        self.goal = None

    def check_reached(self, g, tick: int, i: int, s, step: int) -> None:
        run, lim = self.run, self.lim
        k = int(run.t_tick[step]) if step < len(run.t_tick) else tick + 1
        err_mm = float(s["GS_ERROR"])
        tol_mm = lim.reach_tol_m * 1e3
        if err_mm > tol_mm + _GS_ERROR_STEP / 2 + 1e-9:
            self.bad("reached_within_tolerance", k, f"goal {g['id']} reached with GS_ERROR "
                     f"{err_mm:g} mm beyond the reach tolerance {tol_mm:g} mm", g["frame"], i)
        if self.enabled_steps < lim.settle_ticks:
            self.bad("reached_within_tolerance", k, f"goal {g['id']} reached {self.enabled_steps} "
                     f"control steps after its acceptance at tick {g['tick']}, before the settle "
                     f"time of {lim.settle_ticks} steps", g["frame"], i)
        row = int(np.searchsorted(run.truth_tick, k))
        if row < len(run.truth_tick) and run.truth_tick[row] == k:
            tip = run.truth_tip[row]
            d = float(np.linalg.norm(tip - np.asarray(g["xyz"])))
            # the encoder's resolution (and noise) over the arm's reach, on all three joints
            allow = 3 * sum(lim.links_m[1:]) * (_Q_STEP + 6 * lim.encoder_noise_rad)
            if d > lim.reach_tol_m + allow:
                self.bad("reached_within_tolerance", k, f"goal {g['id']} {list(g['xyz'])} called "
                         f"reached, but the plant's true tip {np.round(tip, 5).tolist()} is "
                         f"{d * 1e3:.3f} mm from it (reach tolerance {tol_mm:g} mm)", g["frame"], i)

    # -- what is checked at the end: counters, heartbeats -------------------------------------------
    def finish(self) -> None:
        run, lim = self.run, self.lim
        n = len(run.t_tick)
        self.line_overdue(n)
        self.unasked()
        # heartbeats and trace where the step count says
        # (the last step's telemetry may still be on its way when a bus rig stops)
        want = np.flatnonzero((np.arange(n - 1) + 1) % lim.status_divider == 0)
        got = np.array([s for s, _, _ in self.heartbeats if s < n - 1], np.int64)
        if not np.array_equal(np.unique(got), want) or len(got) != len(want):
            extra = sorted(set(got.tolist()) - set(want.tolist()))
            missing = sorted(set(want.tolist()) - set(got.tolist()))
            dup = len(got) - len(set(got.tolist()))
            k = (extra or missing or [int(got[0]) if len(got) else 0])[0]
            self.bad("heartbeat_every_period", int(run.t_tick[min(k, n - 1)]) if n else 0,
                     f"FW_STATUS after steps {[x + 1 for x in extra[:3]]} (not a multiple of "
                     f"{lim.status_divider})" if extra else
                     f"no FW_STATUS after step {k + 1} (every {lim.status_divider} steps)" if missing
                     else f"{dup} FW_STATUS frames repeated in one step")
        pages = [p for _, _, _, p in self.pages]
        for n_, (s, t, i, p) in enumerate(self.pages):
            if p != n_ % _PAGES:
                self.bad("heartbeat_every_period", t, f"FW_COUNTERS page {p} in heartbeat {n_ + 1}; "
                         f"the pages go in turn 0..{_PAGES - 1}, so page {n_ % _PAGES} was due", i)
                break
        if abs(len(self.pages) - len(self.heartbeats)) > 1 or (
                len(self.pages) != len(self.heartbeats) and self.heartbeats[-1][0] < n - 1):
            self.bad("heartbeat_every_period", int(run.t_tick[-1]) if n else 0,
                     f"{len(self.pages)} FW_COUNTERS pages for {len(self.heartbeats)} heartbeats")
        if lim.trace_divider:
            want_t = run.t_tick[:n - 1][(np.arange(n - 1) + 1) % lim.trace_divider == 0]
            got_t = np.sort(run.trace_tick)
            got_t = got_t[got_t < (run.t_tick[-1] if n else 0)]
            if not np.array_equal(got_t, want_t):
                diff = sorted(set(got_t.tolist()) ^ set(want_t.tolist()))
                self.bad("heartbeat_every_period", diff[0] if diff else 0,
                         f"SETPOINT_TRACE not every {lim.trace_divider} steps (first difference at "
                         f"tick {diff[0] if diff else '?'})")
        self.check_counters()

    def check_counters(self) -> None:
        run, lim = self.run, self.lim
        series: dict[str, list] = {}
        lost = np.where((run.e_gap > 1) & (run.e_gap <= TICK_MOD // 2), run.e_gap - 1, 0)
        lost_cum = np.cumsum(lost)
        exact = lim.frame_loss == 0
        for step, tick, i, kind, s, c in self.samples:
            t = int(run.t_tick[step]) if step < len(run.t_tick) else tick
            ne = int(np.searchsorted(run.e_tick, t, side="right"))
            rx = ne + int(np.searchsorted(run.delivered_other_tick, t, side="left"))
            enc_lost = int(lost_cum[ne - 1]) if ne else 0
            rejected = sum(c[k] for k in ("bad_length", "unknown_id", "bad_value", "wrong_state",
                                          "bad_sequence"))
            want = {"frames_rx": rx, "frames_rejected": rejected, "encoder_lost": enc_lost,
                    "bad_format": 0, **{k: c[k] for k in ("bad_length", "unknown_id", "bad_value",
                                                          "wrong_state", "bad_sequence", "faults")}}
            fields = (_FS_FIELDS if kind == "FW_STATUS" else
                      {k: v for k, v in _FC_FIELDS.items() if _COUNTER_PAGE[k][0] == int(s["FC_PAGE"])})
            for sig, (name, width) in fields.items():
                v = int(s[sig])
                series.setdefault(sig, []).append((tick, i, v, width))
                if exact and name in want and v != want[name] % (1 << width):
                    self.bad("rejections_counted_by_cause", tick,
                             f"{kind}.{sig} = {v}, but {want[name]} frames of that cause reached the "
                             f"firmware before it (modulo 2^{width})", i)
        for sig, rows in series.items():
            for (t0, i0, v0, w), (t1, i1, v1, _) in zip(rows, rows[1:]):
                if (v1 - v0) % (1 << w) >= 1 << (w - 1):
                    self.bad("counters_never_decrease", t1, f"{sig} went from {v0} (tick {t0}) to "
                             f"{v1} (width {w} bits)", i0, i1)
                    break

    # -- host frames --------------------------------------------------------------------------------
    def taker(self, tick: int) -> Callable:
        """take(kind, match): the first answer of `tick`'s block not taken
        yet that is a `kind` frame whose signals match, now taken; or None.
        A block holds the answers to its host frames and what the next step
        sent before its torque."""
        answers = self.pool.get(tick, [])

        def take(kind, match) -> tuple | None:
            for slot in answers:
                a = slot[0]
                if not slot[1] and a[2] == kind and match(a[3]):
                    slot[1] = True
                    return a
            return None

        return take

    def host_frames(self, tick: int, frames: list[tuple[int, int]]) -> None:
        """The host's frames (tick, index) answered in the block of `tick`, in
        sending order, against the firmware's answers in that block (the
        steps of the block took theirs: a line goal's answer)."""
        take = self.taker(tick)
        self.line_overdue(self.steps_done)
        for t, i in frames:
            self.host_frame(t, i, take)

    def unasked(self) -> None:
        """Answers nothing took: to no request of their block, nor a step's
        (a line's answer, taken by the step after its block)."""
        for tick in sorted(self.pool):
            for a, used in self.pool[tick]:
                if not used:
                    t, i, kind, s = a
                    self.bad("every_request_answered_once", t, f"{kind} {_answer_words(kind, s)} "
                             "answers no request of this tick (or answers one twice)", i)

    def host_frame(self, tick: int, i: int, take) -> None:
        _, fid, data = self.run.frame(i)
        base = fid & ~NODE_MASK
        if base not in _BASE:
            self.cnt["unknown_id"] += 1
            return
        if base not in _HANDLED:
            return                             # a frame this firmware sends, or telemetry: ignored
        if len(data) != _LEN[base]:
            self.cnt["bad_length"] += 1
            return
        name = _BASE[base].name
        d = decode_fields(fid, data, None)
        s = d[1] if d else {}
        getattr(self, "on_" + name.lower())(tick, i, s, take)

    def expect_ack(self, tick, i, take, kind, key, words, want: dict) -> tuple | None:
        a = take(kind, key)
        if a is None:
            self.missing(tick, f"{words}: no {kind} in this tick", i)
            return None
        return a

    def abort_goal(self, tick, i, take, reason: str, state: str) -> None:
        """The goal under way ends (ABORTED) as the host's frame is applied."""
        g = self.goal
        if g is None:
            return
        a = take("GOAL_STATUS", lambda s: int(s["GS_GOAL_ID"]) == g["id"]
                 and int(s["GS_STATUS"]) == _GS["aborted"])
        if a is None:
            self.bad("one_final_status_per_goal", tick, f"goal {g['id']} (accepted at tick "
                     f"{g['tick']}) was not ended (ABORTED, {reason}) when it was {reason}", g["frame"], i)
        else:
            if int(a[3]["GS_REASON"]) != _REASON[{"superseded": "none"}.get(reason, "wrong_state")]:
                self.bad("one_final_status_per_goal", tick, f"goal {g['id']} ended as "
                         f"{_reason(int(a[3]['GS_REASON']))} when it was {reason}", i, a[1])
            self.report_state(a[0], a[1], "GOAL_STATUS", a[3]["GS_STATE"], a[3]["GS_FAULT"],
                              "GOAL_STATUS (aborted)")
        self.goal = None

    def on_estop(self, tick, i, s, take) -> None:
        if int(s.get("ESTOP_REQUEST", 0)) != 1:
            self.cnt["bad_value"] += 1
            return
        self.leave("ESTOP", "ESTOP", tick, i)
        self.end_line(tick, i, take, "stopped by ESTOP")
        self.abort_goal(tick, i, take, "stopped by ESTOP", "ESTOP")
        a = self.expect_ack(tick, i, take, "COMMAND_ACK", lambda x: int(x["CA_CODE"]) == _CA_CODE["estop"],
                            "ESTOP", {})
        if a is not None:
            self.check_command_ack(tick, i, a, "ESTOP", _CA["ok"])

    def check_command_ack(self, tick, i, a, words, result: int) -> None:
        got = int(a[3]["CA_RESULT"])
        if got != result:
            rn = {v: k for k, v in _CA.items()}
            self.bad("commands_answered_by_the_machine", tick,
                     f"{words} answered {rn.get(got, got)}; the state machine says {rn.get(result, result)}",
                     i, a[1])
        self.report_state(a[0], a[1], "COMMAND_ACK", a[3]["CA_STATE"], None, f"COMMAND_ACK of {words}")

    def on_command(self, tick, i, s, take) -> None:
        code, seq = int(s["CMD_CODE"]), int(s["CMD_SEQ"])
        st = self.state
        result = _CA["ok"]
        if code == _CMD["enable"]:
            if st == "IDLE":
                self.leave("ENABLED", "ENABLE", tick, i)
                self.streaming = False
                self.stream_step = None
                self.sat_run = 0
            elif st != "ENABLED":
                result = _CA["wrong_state"]
        elif code == _CMD["disable"]:
            if st == "ENABLED":
                self.leave("IDLE", "DISABLE", tick, i)
                self.end_line(tick, i, take, "disabled")
                self.abort_goal(tick, i, take, "disabled", "IDLE")
            elif st != "IDLE":
                result = _CA["wrong_state"]
        elif code == _CMD["clear_fault"]:
            if st in ("FAULT", "ESTOP"):
                self.fault, self.fault_known = 0, True
                # BOOT again if no encoder frame was ever seen
                self.leave("IDLE" if self.steps_done else "BOOT", "CLEAR_FAULT", tick, i)
            elif st != "IDLE":
                result = _CA["wrong_state"]
        else:
            result = _CA["unknown_command"]
        if result == _CA["wrong_state"]:
            self.cnt["wrong_state"] += 1
        elif result != _CA["ok"]:
            self.cnt["bad_value"] += 1
        words = f"COMMAND {({v: k for k, v in _CMD.items()}).get(code, code)} (seq {seq}) in {st}"
        a = self.expect_ack(tick, i, take, "COMMAND_ACK",
                            lambda x: int(x["CA_SEQ"]) == seq and int(x["CA_CODE"]) == code, words, {})
        if a is not None:
            self.check_command_ack(tick, i, a, words, result)

    def goal_answer(self, tick, i, take, gid: int, words: str, line: bool = False):
        """The goal's own answer in this block. A line that arrives in ENABLED
        is not refused for a state by its own frame: a REJECTED wrong_state or
        fault of its id is a later frame's (a disable or e-stop in the same
        tick ends its check: end_line) or a step's."""
        stop = (_REASON["wrong_state"], _REASON["fault"]) if line else ()
        return take("GOAL_STATUS", lambda x: int(x["GS_GOAL_ID"]) == gid and (
            int(x["GS_STATUS"]) == _GS["accepted"] or
            (int(x["GS_STATUS"]) == _GS["rejected"] and int(x["GS_REASON"]) not in stop)))

    def refuse_goal(self, tick, i, take, gid: int, words: str, cause: str, reason: int,
                    why: str) -> None:
        """A goal the firmware must refuse in its own tick: counted under
        cause, and its answer in this block REJECTED with reason."""
        self.cnt[cause] += 1
        a = self.goal_answer(tick, i, take, gid, words)
        if a is None:
            self.missing(tick, f"{words}: no GOAL_STATUS in this tick", i)
        else:
            self.refused(tick, i, a, words, reason, why)

    def refused(self, tick, i, a, words, reason: int | None, why: str) -> None:
        """The answer a must be REJECTED with `reason` (None: any kinematic reason)."""
        s = a[3]
        st, r = int(s["GS_STATUS"]), int(s["GS_REASON"])
        if st == _GS["accepted"]:
            inv = "motion_only_when_enabled" if reason == _REASON["wrong_state"] else "every_request_answered_once"
            self.bad(inv, tick, f"{words} accepted {why}", i, a[1])
        elif reason is not None and r != reason:
            inv = ("motion_only_when_enabled" if _REASON["wrong_state"] in (r, reason)
                   else "every_request_answered_once")
            self.bad(inv, tick, f"{words} refused as {_reason(r)}; expected {_reason(reason)} ({why})",
                     i, a[1])
        self.report_state(a[0], a[1], "GOAL_STATUS", s["GS_STATE"], s["GS_FAULT"], "GOAL_STATUS (rejected)")

    # -- a line goal's check: its answer comes from the steps after it -----------------------
    def line_words(self, ln: dict) -> str:
        return (f"line goal {ln['id']} {[round(v, 4) for v in ln['xyz']]} (sent at tick "
                f"{ln['tick']})")

    def end_line(self, tick: int, i: int, take, how: str) -> None:
        """The line whose check is under way ends before its answer: ABORTED
        when a newer goal is accepted ("superseded"), REJECTED wrong_state
        when the host stops the arm (a fault's REJECTED is a step's:
        step_final)."""
        ln = self.line
        if ln is None:
            return
        self.line = None
        st = _GS["aborted"] if how == "superseded" else _GS["rejected"]
        reason = _REASON["none"] if how == "superseded" else _REASON["wrong_state"]
        a = take("GOAL_STATUS", lambda x: int(x["GS_GOAL_ID"]) == ln["id"]
                 and int(x["GS_STATUS"]) == st)
        words = f"{self.line_words(ln)}, its check under way"
        if a is None:
            self.missing(tick, f"{words}, got no {_GS_NAME[st]} ({_reason(reason)}) when it was "
                         f"{how}", i)
            return
        if int(a[3]["GS_REASON"]) != reason:
            self.bad("every_request_answered_once", tick, f"{words}, ended as {_GS_NAME[st]} "
                     f"({_reason(int(a[3]['GS_REASON']))}) when it was {how}", i, a[1])
        self.report_state(a[0], a[1], "GOAL_STATUS", a[3]["GS_STATE"], a[3]["GS_FAULT"],
                          f"GOAL_STATUS ({_GS_NAME[st]})")

    def line_steps(self, a: int, b: int) -> int | None:
        """ENABLED steps a..b-1 check the pending line's samples from its
        first step on (the first whose torque frame follows the goal's): the
        step whose answer ACCEPTED it, the last of its _LINE_STEPS, or None
        (a REJECTED with a kinematic reason from one of them, or no answer yet)."""
        ln, run = self.line, self.run
        due = ln["first"] + _LINE_STEPS - 1
        words = self.line_words(ln)
        for s in range(max(a, ln["first"]), min(b, due + 1)):
            t = int(run.t_tick[s])
            ans = self.taker(int(run.t_tick[s - 1]) if s else 0)("GOAL_STATUS", lambda x: int(x["GS_GOAL_ID"]) == ln["id"] and int(
                x["GS_STATUS"]) in (_GS["accepted"], _GS["rejected"]))
            if ans is None:
                continue
            done = s - ln["first"] + 1
            st, r = int(ans[3]["GS_STATUS"]), int(ans[3]["GS_REASON"])
            self.report_state(ans[0], ans[1], "GOAL_STATUS", ans[3]["GS_STATE"], ans[3]["GS_FAULT"],
                              "GOAL_STATUS (answer)")
            if st == _GS["rejected"]:
                self.line = None
                self.cnt["bad_value"] += 1
                if r not in _KIN_REASONS:
                    self.bad("every_request_answered_once", t, f"{words} refused as {_reason(r)} "
                             f"by step {done} of its check", ln["frame"], ans[1])
                return None
            if done != _LINE_STEPS:
                self.bad("every_request_answered_once", t, f"{words} accepted by step {done} of "
                         f"its check, which takes {_LINE_STEPS} steps", ln["frame"], ans[1])
            ln["answer"] = ans
            return s
        if b > due:
            ln["overdue"] = due          # unless the arm stopped before that step's check ran
        return None

    def line_overdue(self, before: int) -> None:
        """A line whose last step of checking, before step `before`, gave no answer."""
        ln = self.line
        if ln is None or ln.get("overdue") is None or ln["overdue"] >= before:
            return
        self.line = None
        self.missing(int(self.run.t_tick[ln["overdue"]]), f"{self.line_words(ln)}: no GOAL_STATUS "
                     f"(accepted or rejected) by the last of the {_LINE_STEPS} steps of its check",
                     ln["frame"])

    def supersede(self, tick: int, i: int, take) -> None:
        """A goal accepted: the line being checked and the goal under way end (ABORTED)."""
        self.end_line(tick, i, take, "superseded")
        if self.goal is not None:
            self.abort_goal(tick, i, take, "superseded", "ENABLED")

    def accept_line(self, s: int) -> None:
        """Step s accepted the pending line: the goal under way ends, the line's starts."""
        ln, run = self.line, self.run
        self.line = None
        t = int(run.t_tick[s])
        if self.goal is not None:
            self.abort_goal(t, ln["frame"], self.taker(int(run.t_tick[s - 1]) if s else 0),
                            "superseded", "ENABLED")
        if not _reachable(self.lim, ln["xyz"]):
            self.bad("accepted_goal_reachable", t, f"{self.line_words(ln)} accepted, but it is "
                     f"outside the workspace of the configured arm (links {list(self.lim.links_m)}, "
                     f"floor {self.lim.floor_m:g} m, joint limits) by more than 1 mm", ln["frame"],
                     ln["answer"][1])
        self.goal = {"id": ln["id"], "xyz": ln["xyz"], "tick": t, "frame": ln["frame"]}
        self.enabled_steps = 0

    def on_cart_goal(self, tick, i, s, take) -> None:
        gid, branch = int(s["GOAL_ID"]), int(s["GOAL_BRANCH"])
        xyz = (float(s["GOAL_X"]), float(s["GOAL_Y"]), float(s["GOAL_Z"]))
        words = f"CART_GOAL {gid} {[round(v, 4) for v in xyz]}"
        if self.state != "ENABLED":
            self.refuse_goal(tick, i, take, gid, words,
                             "wrong_state", _REASON["wrong_state"], f"in {self.state}")
            return
        if branch not in _BRANCHES.values():
            self.refuse_goal(tick, i, take, gid, words,
                             "bad_value", _REASON["bad_value"], f"with branch code {branch}")
            return
        line = int(s.get("GOAL_LINE", 0)) == 1
        # an accepted goal first ends the one under way (ABORTED, superseded)
        a = self.goal_answer(tick, i, take, gid, words, line=line)
        if a is None and line:
            # its end has a solution: the line's samples are checked over the
            # next steps, which answer it (line_steps); a line checked before it ends
            self.end_line(tick, i, take, "superseded")
            self.line = {"id": gid, "xyz": xyz, "tick": tick, "frame": i, "first": self.steps_done}
            return
        if a is None:
            self.missing(tick, f"{words}: no GOAL_STATUS in this tick", i)
            return
        st, r = int(a[3]["GS_STATUS"]), int(a[3]["GS_REASON"])
        self.report_state(a[0], a[1], "GOAL_STATUS", a[3]["GS_STATE"], a[3]["GS_FAULT"],
                          "GOAL_STATUS (answer)")
        if st == _GS["rejected"]:
            self.cnt["bad_value"] += 1
            if r not in _KIN_REASONS:
                inv = "motion_only_when_enabled" if r == _REASON["wrong_state"] else "every_request_answered_once"
                self.bad(inv, tick, f"{words} refused as {_reason(r)} in ENABLED", i, a[1])
            return
        if line:
            self.bad("every_request_answered_once", tick, f"{words}, a line, accepted in the tick "
                     f"it arrived; its check takes {_LINE_STEPS} steps", i, a[1])
        self.supersede(tick, i, take)
        if not _reachable(self.lim, xyz):
            self.bad("accepted_goal_reachable", tick, f"{words} accepted, but it is outside the "
                     f"workspace of the configured arm (links {list(self.lim.links_m)}, floor "
                     f"{self.lim.floor_m:g} m, joint limits) by more than 1 mm", i, a[1])
        self.goal = {"id": gid, "xyz": xyz, "tick": tick, "frame": i}
        self.enabled_steps = 0

    def on_joint_target(self, tick, i, s, take) -> None:
        seq, mode = int(s["JT_SEQ"]), int(s["JT_MODE"])
        gid = _JT_ID_BASE + seq % _JT_SEQ_MOD
        q28 = [int(round(float(s[f"JT_Q{j}"]) / _Q_STEP)) * _Q28_PER_WIRE for j in range(3)]
        mode_name = {v: k for k, v in _JT_MODE.items()}.get(mode, f"mode {mode}")
        words = f"JOINT_TARGET {mode_name} seq {seq}"
        stream = mode == _JT_MODE["stream"]
        if self.state != "ENABLED":
            self.refuse_goal(tick, i, take, gid, words,
                             "wrong_state", _REASON["wrong_state"], f"in {self.state}")
            return
        if mode not in _JT_MODE.values():
            self.refuse_goal(tick, i, take, gid, words,
                             "bad_value", _REASON["bad_value"], "with an unknown mode")
            return
        lim = self.lim
        out = [q28[j] < lim.q_min_q28[j] or q28[j] > lim.q_max_q28[j] for j in range(3)]
        near = [min(abs(q28[j] - lim.q_min_q28[j]), abs(q28[j] - lim.q_max_q28[j])) <= 2 * _Q28_PER_WIRE
                for j in range(3)]
        if any(o and not n for o, n in zip(out, near)):
            self.refuse_goal(tick, i, take, gid, words,
                             "bad_value", _REASON["joint_limit"], "beyond the joint limits")
            return
        if any(near):
            # at a limit to the wire's resolution: either answer is right; follow the firmware
            a = self.goal_answer(tick, i, take, gid, words)
            if a is not None and int(a[3]["GS_STATUS"]) == _GS["rejected"]:
                self.cnt["bad_value"] += 1
                return
            if stream and a is None:
                self.stream_step = None        # accepted or not: the timeout is not predicted
                self.streaming = True
                self.stream_seq = seq
            self.supersede(tick, i, take)
            return
        if stream:
            gap = (seq - self.stream_seq) % _JT_SEQ_MOD
            if self.streaming and (gap == 0 or gap > _JT_SEQ_MOD // 2):
                self.cnt["bad_sequence"] += 1
                return                          # refused in silence: an alive counter that did not move on
            self.streaming, self.stream_seq = True, seq
            self.stream_step = self.steps_done - 1
            self.supersede(tick, i, take)
            return
        self.streaming = False
        self.stream_step = None
        self.supersede(tick, i, take)
        a = self.goal_answer(tick, i, take, gid, words)
        if a is None:
            self.missing(tick, f"{words}: no GOAL_STATUS in this tick", i)
            return
        if int(a[3]["GS_STATUS"]) != _GS["accepted"]:
            self.bad("every_request_answered_once", tick, f"{words} within the joint limits in "
                     f"ENABLED refused as {_reason(int(a[3]['GS_REASON']))}", i, a[1])
        self.report_state(a[0], a[1], "GOAL_STATUS", a[3]["GS_STATE"], a[3]["GS_FAULT"],
                          "GOAL_STATUS (answer)")

    def param_result(self, joint: int, param: int, v: int) -> int:
        """fw_param_check (fw/params.h) as a host reads the table."""
        from armhil import fwcore

        row = _param_table().get(param)
        if row is None:
            return _PA["unknown_param"]
        if row.per_joint and joint > 2:
            return _PA["bad_joint"]
        j = joint if row.per_joint else 0
        f = row.flags
        eff_id, icl_id = _param_ids()["effort_limit"], _param_ids()["i_clamp"]
        ok = row.min_q16 <= v <= row.max_q16
        ok = ok and (not f & fwcore.PARAM_F_FLAG or v in (0, 65536))
        ok = ok and (not f & fwcore.PARAM_F_WHOLE or v & 0xFFFF == 0)
        ok = ok and (not f & fwcore.PARAM_F_MAX_EFFORT or v <= self.params[(eff_id, j)])
        ok = ok and (not f & fwcore.PARAM_F_MAX_CEILING or v <= self.lim.effort_ceiling_q16[j])
        ok = ok and (not f & fwcore.PARAM_F_MIN_I_CLAMP or v >= self.params[(icl_id, j)])
        ok = ok and (not f & fwcore.PARAM_F_MAX_NYQUIST or (v >> 16) <= self.lim.rate_hz // 2)
        return _PA["ok"] if ok else _PA["out_of_range"]

    def in_force(self, joint: int, param: int) -> int:
        row = _param_table().get(param)
        if row is None or (row.per_joint and joint > 2):
            return 0
        return self.params[(param, joint if row.per_joint else 0)]

    def on_param_set(self, tick, i, s, take) -> None:
        seq, joint, param = int(s["PS_SEQ"]), int(s["PS_JOINT"]), int(s["PS_PARAM"])
        v = int(round(float(s["PS_VALUE"]) * 65536))
        want = self.param_result(joint, param, v)
        if want == _PA["ok"]:
            row = _param_table()[param]
            self.params[(param, joint if row.per_joint else 0)] = (v >> 16) << 16 if row.flags & 0x02 else v
        else:
            self.cnt["bad_value"] += 1
        self.param_ack(tick, i, take, seq, joint, param, want, f"PARAM_SET {_pname(param)} of joint "
                       f"{joint} = {v / 65536:g}")

    def on_param_get(self, tick, i, s, take) -> None:
        seq, joint, param = int(s["PG_SEQ"]), int(s["PG_JOINT"]), int(s["PG_PARAM"])
        row = _param_table().get(param)
        want = (_PA["unknown_param"] if row is None else
                _PA["bad_joint"] if row.per_joint and joint > 2 else _PA["ok"])
        if want != _PA["ok"]:
            self.cnt["bad_value"] += 1
        self.param_ack(tick, i, take, seq, joint, param, want, f"PARAM_GET {_pname(param)} of joint {joint}")

    def param_ack(self, tick, i, take, seq, joint, param, want, words) -> None:
        a = take("PARAM_ACK", lambda x: int(x["PA_SEQ"]) == seq and int(x["PA_PARAM"]) == param
                 and int(x["PA_JOINT"]) == joint & _PA_JOINT_MASK)
        if a is None:
            self.missing(tick, f"{words}: no PARAM_ACK in this tick", i)
            return
        got = int(a[3]["PA_RESULT"])
        rn = {v: k for k, v in _PA.items()}
        if got != want:
            self.bad("params_read_back", tick, f"{words} answered {rn.get(got, got)}; the parameter "
                     f"table says {rn.get(want, want)}", i, a[1])
            if got == _PA["ok"] and want != _PA["unknown_param"] and want != _PA["bad_joint"]:
                row = _param_table()[param]
                self.params[(param, joint if row.per_joint else 0)] = int(round(float(a[3]["PA_VALUE"]) * 65536))
            return
        value = int(round(float(a[3]["PA_VALUE"]) * 65536))
        expect_v = self.in_force(joint, param)
        if value != expect_v:
            self.bad("params_read_back", tick, f"{words}: PARAM_ACK says {value / 65536:g} is in "
                     f"force; the last value acknowledged is {expect_v / 65536:g}", i, a[1])
            row = _param_table().get(param)
            if row is not None and not (row.per_joint and joint > 2):
                self.params[(param, joint if row.per_joint else 0)] = value



def _runs(b: np.ndarray, carry: int) -> np.ndarray:
    """Lengths of the runs of True ending at each element, the first run
    continuing one of length carry."""
    n = len(b)
    if n == 0:
        return np.zeros(0, np.int64)
    pos = np.arange(n)
    last_false = np.maximum.accumulate(np.where(~b, pos, -1))
    r = np.where(last_false >= 0, pos - last_false, pos + 1 + carry)
    return np.where(b, r, 0)


def _timeout_step(lim: Limits) -> int:
    """The ENABLED step after acceptance (the first is 1) in which the goal
    timeout ends a goal: GS_ELAPSED, the control time, is 0 in the first
    step, and the timeout is due when it reaches goal_timeout_ticks."""
    return lim.goal_timeout_ticks + 1


def _reason(code: int) -> str:
    return {v: k for k, v in _REASON.items()}.get(code, f"reason {code}")


def _pname(param: int) -> str:
    return {v: k for k, v in _param_ids().items()}.get(param, f"parameter {param}")


def _answer_words(kind: str, s) -> str:
    if kind == "GOAL_STATUS":
        return f"{_GS_NAME.get(int(s['GS_STATUS']), s['GS_STATUS'])} for goal {int(s['GS_GOAL_ID'])}"
    if kind == "COMMAND_ACK":
        return f"code {int(s['CA_CODE'])} seq {int(s['CA_SEQ'])}"
    return f"{_pname(int(s['PA_PARAM']))} seq {int(s['PA_SEQ'])}"


def _watchdog_words(inv: str, w: _Walk, p: int) -> str:
    run, lim = w.run, w.lim
    k = int(run.t_tick[p])
    if inv == "encoder_gap_stops":
        return f"the encoder frame of tick {k} follows a gap of {int(run.s_gap[p]) - 1} lost tick(s)"
    if inv == "encoder_jump_stops":
        return f"the encoder frame of tick {k} moved a joint by more than {lim.encoder_jump_q28 / 2**28:g} rad per tick"
    if inv == "joint_limit_stops":
        return (f"the measured joints {np.round(run.s_q28[p] / 2**28, 4).tolist()} rad at tick {k} are "
                f"beyond a joint limit and its margin of {lim.margin_q28 / 2**28:g} rad")
    if inv == "saturation_stops":
        return (f"a joint has been at its effort limit for {lim.saturation_ticks + SAT_SLACK} steps by "
                f"tick {k} (saturation_ms {lim.saturation_ticks} ticks, + {SAT_SLACK} for the wire's "
                "resolution)")
    return (f"the last streamed set point came {lim.host_timeout_ticks + 1} control steps before tick "
            f"{k} (host timeout {lim.host_timeout_ticks} steps)")


def _reachable(lim: Limits, xyz, tol_m: float = 1e-3, tol_rad: float = 1e-3) -> bool:
    """Could the configured arm put its tip at xyz (to tol_m, joint limits to tol_rad)?"""
    from armhil.geometry import ik_solutions

    l0, l1, l2 = lim.links_m
    p = np.asarray(xyz, float)
    rho = float(np.linalg.norm(p - np.array([0.0, 0.0, l0])))
    if not abs(l1 - l2) - tol_m <= rho <= l1 + l2 + tol_m or p[2] < lim.floor_m - tol_m:
        return False
    q = ik_solutions(lim.links_m, p)
    qmin = np.array(lim.q_min_q28) / 2**28 - tol_rad
    qmax = np.array(lim.q_max_q28) / 2**28 + tol_rad
    within = np.all((q >= qmin) & (q <= qmax), axis=1)
    elbow_z = l0 + l1 * np.sin(q[:, 1])
    return bool(np.any(within & (elbow_z >= lim.floor_m - tol_m)))


# ---- the checks --------------------------------------------------------------------------------

def _degraded(rec) -> bool:
    from armproto.ticks import DT_S

    dt = round(DT_S * 1e9)
    if rec.errors or rec.bus_states:
        return True
    return any(end - submitted > dt for _, _, _, submitted, _, _, end, *_ in rec.bus)


class Violations(list):
    """check()'s answer: the violations kept (KEEP of each invariant, in the
    order of INVARIANTS) and how many more of each there were (more)."""

    more: dict[str, int]

    def error(self) -> InvariantViolation:
        return InvariantViolation(list(self), self.more)


def check_skip(skip: Mapping[str, str] | None) -> dict[str, str]:
    """A {name: reason} of invariants to leave out, checked: every name must
    exist and every reason be a non-empty sentence."""
    out = {}
    for name, why in dict(skip or {}).items():
        if name not in NAMES:
            raise InvariantError(f"no invariant {name!r} to skip (have: {', '.join(NAMES)})")
        if not isinstance(why, str) or not why.strip():
            raise InvariantError(f"skipping invariant {name!r} needs a reason (a non-empty string)")
        out[name] = why
    return out


def check(target, *, skip: Mapping[str, str] | None = None, limits: Limits | None = None) -> Violations:
    """Every invariant but those in skip ({name: reason}) over a run: a Rig
    (started or closed: its recording and its configuration), or a
    Recording with its Limits. Returns the violations, [] when all hold."""
    skip = check_skip(skip)
    rec = getattr(target, "run_data", target)
    if limits is None:
        if not hasattr(target, "run_data"):
            raise InvariantError("a Recording is checked with limits=Limits(...) (a Rig knows its own)")
        limits = limits_of(target)
    out = Violations()
    out.more = {}
    if len(rec) == 0:
        return out
    run = _Run(rec, limits)
    w = _Walk(run, limits)
    w.drive()
    w.finish()
    if getattr(rec, "modelled", False) and _degraded(rec):
        # error frames, a controller that left error-active, or frames that
        # waited more than a tick: what reached the firmware's receive FIFO
        # is not what the bus carried, nor every step's heartbeat on time
        skip.setdefault("rejections_counted_by_cause", "a degraded bus: the firmware's receive "
                        "FIFO may have dropped frames the bus carried")
        skip.setdefault("heartbeat_every_period", "a degraded bus: a step's frames may arrive "
                        "after the next step's")
    if limits.frame_loss > 0:
        # a lost torque frame moves the rest of its step's frames into the
        # block before, and the plant's resends reach the firmware unrecorded
        skip.setdefault("rejections_counted_by_cause", "frame loss: the plant's resends are "
                        "counted by the firmware, not recorded")
        skip.setdefault("heartbeat_every_period", "frame loss: a lost torque frame's step "
                        "is recorded in the tick before")
    for inv in INVARIANTS:
        if inv.name in skip:
            continue
        out.extend(w.out.get(inv.name, []))
        if inv.name in w.more:
            out.more[inv.name] = w.more[inv.name]
    return out


def assert_hold(target, *, skip: Mapping[str, str] | None = None, limits: Limits | None = None) -> None:
    """check(), raising InvariantViolation (an AssertionError) when one fails."""
    __tracebackhide__ = True
    bad = check(target, skip=skip, limits=limits)
    if bad:
        raise bad.error()


def markdown_table() -> str:
    """INVARIANTS as docs/invariants.md's table (a test keeps the page equal to it)."""
    rows = ["| invariant | why it must hold | reads |", "|---|---|---|"]
    for inv in INVARIANTS:
        rows.append(f"| `{inv.name}` | {inv.reason} | {', '.join(inv.reads)} |")
    return "\n".join(rows) + "\n"


def states_and_faults(rec) -> tuple[list[str], set[str]]:
    """The run's sequence of states as its frames showed them (FW_STATUS, COMMAND_ACK,
    a new GOAL_STATUS; consecutive repeats merged), in the order the firmware
    made them (frames_as_made: on a modelled bus a heartbeat that lost
    arbitration to an answer would show its older state after the answer's),
    and the faults named: what make coverage counts (scripts/coverage_report.py,
    armctl explore --states)."""
    from armproto.dbc import names

    state_names = names("FW_STATUS", "FS_STATE")
    fault_names = names("FW_STATUS", "FS_FAULT")
    seq: list[str] = []
    faults: set[str] = set()
    last_goal: dict[int, int] = {}
    for _, fid, data in frames_as_made(rec, rec.node):
        d = decode_fields(fid, data, rec.node)
        if d is None:
            continue
        name, s = d
        state = fault = None
        if name == "FW_STATUS":
            state, fault = s["FS_STATE"], s["FS_FAULT"]
        elif name == "COMMAND_ACK":
            state = s["CA_STATE"]
        elif name == "GOAL_STATUS":
            key = int(s["GS_GOAL_ID"])
            if last_goal.get(key) == int(s["GS_STATUS"]):
                continue                         # the heartbeat's repeat of an old status
            last_goal[key] = int(s["GS_STATUS"])
            state, fault = s["GS_STATE"], s["GS_FAULT"]
        if state is not None:
            st = state_names.get(int(state), f"STATE_{int(state)}")
            if not seq or st != seq[-1]:
                seq.append(st)
        if fault:
            faults.add(fault_names.get(int(fault), f"FAULT_{int(fault)}"))
    return seq, faults
