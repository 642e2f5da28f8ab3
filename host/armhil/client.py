"""Talking to the firmware over a bus. Every function takes a can.BusABC."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import can

from . import ArmhilError
from .protocol import db, decode, encode

STATUS_NAMES = {0: "none", 1: "accepted", 2: "rejected", 3: "reached", 4: "aborted"}
STATE_NAMES = {0: "BOOT", 1: "IDLE", 2: "ENABLED", 3: "FAULT", 4: "ESTOP"}
BRANCHES = {"nearest": 0, "a": 1, "b": 2}


def reason_name(code: int) -> str:
    sig = db().get_message_by_name("GOAL_STATUS").get_signal_by_name("GS_REASON")
    return str(sig.choices.get(code, f"REASON_{code}")).lower() if sig.choices else str(code)


def fault_name(code: int) -> str:
    sig = db().get_message_by_name("FW_STATUS").get_signal_by_name("FS_FAULT")
    return str(sig.choices.get(code, f"FAULT_{code}")) if sig.choices else str(code)


@dataclass
class GoalEvent:
    goal_id: int
    status: str           # accepted | rejected | reached | aborted
    reason: str | None
    error_mm: float | None
    elapsed_s: float | None
    wall_time: float


GOAL_RANGE_M = 3.2767


def goal_frame(node: int, goal_id: int, xyz, branch: str = "nearest",
               move_time_s: float = 0.0) -> can.Message:
    for axis, v in zip("xyz", xyz):
        if not math.isfinite(v):
            raise ArmhilError(f"goal {axis} must be a finite number, got {v}")
        if abs(v) > GOAL_RANGE_M:
            raise ArmhilError(f"goal {axis}={v} m is outside the protocol's range "
                              f"(|{axis}| <= {GOAL_RANGE_M} m)")
    if branch not in BRANCHES:
        raise ArmhilError(f"branch must be one of {', '.join(BRANCHES)}, got {branch!r}")
    if not 0.0 <= move_time_s <= 6.3:
        raise ArmhilError(f"move time must be 0..6.3 s, got {move_time_s}")
    return encode("CART_GOAL", node, GOAL_X=round(xyz[0], 4), GOAL_Y=round(xyz[1], 4),
                  GOAL_Z=round(xyz[2], 4), GOAL_ID=goal_id & 0xFF,
                  GOAL_BRANCH=BRANCHES[branch], GOAL_MOVE_TIME=round(move_time_s, 1))


def goal_event(sig: dict) -> GoalEvent:
    status = STATUS_NAMES.get(int(sig["GS_STATUS"]), str(sig["GS_STATUS"]))
    reason = int(sig["GS_REASON"])
    final = status in ("reached", "aborted")
    return GoalEvent(
        goal_id=int(sig["GS_GOAL_ID"]), status=status,
        reason=reason_name(reason) if reason else None,
        error_mm=float(sig["GS_ERROR"]) if final else None,
        elapsed_s=float(sig["GS_ELAPSED"]) if final else None,
        wall_time=time.monotonic())


class GoalWaiter:
    """Collects GOAL_STATUS events of one goal id from a stream of frames."""

    def __init__(self, goal_id: int):
        self.goal_id = goal_id & 0xFF
        self.events: list[GoalEvent] = []

    def feed(self, name: str, sig: dict) -> GoalEvent | None:
        if name != "GOAL_STATUS" or int(sig["GS_GOAL_ID"]) != self.goal_id:
            return None
        ev = goal_event(sig)
        if self.events and self.events[-1].status == ev.status:
            return None  # the firmware repeats the last status with its heartbeat
        self.events.append(ev)
        return ev

    @property
    def final(self) -> GoalEvent | None:
        for ev in self.events:
            if ev.status in ("rejected", "reached", "aborted"):
                return ev
        return None


def send_goal(bus: can.BusABC, node: int, xyz, *, goal_id: int, branch: str = "nearest",
              move_time_s: float = 0.0, wait: bool = False, timeout_s: float = 15.0,
              on_event=None) -> GoalWaiter:
    """Send a Cartesian goal and wait for its answer (and, with wait, its end)."""
    msg = goal_frame(node, goal_id, xyz, branch, move_time_s)
    waiter = GoalWaiter(goal_id)
    bus.send(msg)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        rx = bus.recv(timeout=min(0.1, max(0.0, deadline - time.monotonic())))
        if rx is None:
            continue
        d = decode(rx, node)
        if d is None:
            continue
        ev = waiter.feed(*d)
        if ev is None:
            continue
        if on_event:
            on_event(ev)
        if ev.status != "accepted" or not wait:
            return waiter
    return waiter


def read_status(bus: can.BusABC, node: int, timeout_s: float = 1.0) -> dict | None:
    """The next FW_STATUS heartbeat of a node, decoded, or None."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        rx = bus.recv(timeout=max(0.0, deadline - time.monotonic()))
        if rx is None:
            break
        d = decode(rx, node)
        if d and d[0] == "FW_STATUS":
            s = d[1]
            return {
                "state": STATE_NAMES.get(int(s["FS_STATE"]), str(s["FS_STATE"])),
                "mode": "lockstep" if int(s["FS_MODE"]) == 1 else "realtime",
                "fault": fault_name(int(s["FS_FAULT"])),
                "frames_rx": int(s["FS_FRAMES_RX"]),
                "frames_rejected": int(s["FS_FRAMES_REJECTED"]),
                "encoder_lost": int(s["FS_ENCODER_LOST"]),
                "deadline_misses": int(s["FS_DEADLINE_MISSES"]),
            }
    return None
