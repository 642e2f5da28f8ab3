"""The plant's CAN loop: encoder frames out, torque frames in (dbc/arm.dbc, v1).

`run_bridge(bus, plant, ...)` takes an open `can.BusABC` and a `Plant`; only the
CLI opens a bus. Frames (arbitration id = base id | node id):

- sends ENCODER_FEEDBACK (tick 0..127, wrapping; q0..q2 in rad, Q16 on the
  wire) every physics tick, and PLANT_EE (tip position, ground truth;
  seq 0..15 wrapping) every `ee_divider` ticks (configs/rates.toml);
- receives TORQUE_SETPOINT (TQ_TICK, TQ_TAU0..2 in N*m, TQ_BRAKE) and applies it.
  Every other frame is ignored (our own frames come back on udp_multicast).

Two modes, matching the firmware's:

lockstep (`lockstep=True`)
    send ENCODER(k); wait for TORQUE_SETPOINT with TQ_TICK == k (others are
    stale: counted, ignored); apply it, step 1 ms, k+1, send ENCODER(k+1).
    No answer within `resend_timeout_s` (wall) -> send ENCODER(k) again (the
    firmware answers a repeated tick with its last torque frame, so this is
    idempotent). Until the first answer the plant repeats tick 0 every
    `startup_resend_s`, which is how it waits for a firmware started later.
    Simulated time advances only with answers: deterministic, as fast as the
    loop allows.

real time (default)
    A 1 kHz loop on time.monotonic() with absolute deadlines t0 + k*dt, so
    lateness never accumulates into drift: a late tick is followed by
    back-to-back ticks until the loop is on schedule again (each tick that
    starts more than one period late counts as an overrun). If it falls more
    than `max_lag_s` behind (process suspended, say), it drops the backlog
    and restarts the schedule from now (counted in `resyncs`).
    Each tick applies the latest torque frame received, whatever its tick
    (the drive holds its last command). If no torque frame arrived for more
    than `torque_timeout_s` (50 ms), the plant applies zero torque -- what a
    real drive does when its command stream stops; the brake stays as last
    commanded (a braked arm stays braked), and the first new frame resumes.
    Before the first torque frame the arm is held by the brake (a drive
    powers up braked; `brake_until_first_torque=False` lets it sag instead).

Order of one tick, both modes: step with the torque, then send ENCODER of the
new state (and PLANT_EE on every `ee_divider`-th tick), then wait/collect
torques for the next tick.
"""

from __future__ import annotations

import threading
import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import can
import numpy as np

from armhil import protocol

from .plant import Plant

#: The DBC's ranges: values are clamped into them before encoding so a joint
#: beyond +-4 rad (impossible inside the URDF's limits) cannot crash the loop.
Q_MIN_RAD, Q_MAX_RAD = -4.0, 3.99998474121
EE_MIN_M, EE_MAX_M = -5.24288, 5.24287
TICK_MOD = 128
EE_SEQ_MOD = 16


@dataclass
class BridgeStats:
    """Counters of one run (they only grow)."""

    ticks: int = 0                 # physics steps taken
    encoder_sent: int = 0          # ENCODER_FEEDBACK frames sent (resends included)
    ee_sent: int = 0               # PLANT_EE frames sent
    torque_rx: int = 0             # TORQUE_SETPOINT frames for our node received
    torque_applied: int = 0        # lockstep: frames that advanced the plant
    stale_torque: int = 0          # lockstep: TQ_TICK != the tick awaited
    resends: int = 0               # lockstep: encoder frames sent again after a timeout
    overruns: int = 0              # real time: ticks started > 1 period late
    resyncs: int = 0               # real time: schedule restarted after > max_lag_s
    torque_timeouts: int = 0       # real time: times the command stream went silent
    brake_ticks: int = 0           # ticks stepped with the brake on
    send_errors: int = 0           # bus.send failures (the loop carries on)
    wall_s: float = 0.0            # wall time of the run
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)


class _Codec:
    """The three frames of the plant, encoded/decoded with cantools from the DBC."""

    def __init__(self, node: int) -> None:
        db = protocol.db()
        self.node = node
        self.enc_msg = db.get_message_by_name("ENCODER_FEEDBACK")
        self.ee_msg = db.get_message_by_name("PLANT_EE")
        self.tq_msg = db.get_message_by_name("TORQUE_SETPOINT")
        self.enc_id = protocol.frame_id("ENCODER_FEEDBACK", node)
        self.ee_id = protocol.frame_id("PLANT_EE", node)
        self.tq_id = protocol.frame_id("TORQUE_SETPOINT", node)

    def encoder(self, tick: int, q: np.ndarray) -> can.Message:
        qc = np.clip(q, Q_MIN_RAD, Q_MAX_RAD)
        data = self.enc_msg.encode({"ENC_TICK": tick, "ENC_Q0": float(qc[0]), "ENC_Q1": float(qc[1]),
                                    "ENC_Q2": float(qc[2])}, scaling=True, strict=True)
        return can.Message(arbitration_id=self.enc_id, data=data, is_extended_id=False)

    def ee(self, seq: int, xyz: np.ndarray) -> can.Message:
        c = np.clip(xyz, EE_MIN_M, EE_MAX_M)
        data = self.ee_msg.encode({"EE_X": float(c[0]), "EE_Y": float(c[1]), "EE_Z": float(c[2]),
                                   "EE_SEQ": seq}, scaling=True, strict=True)
        return can.Message(arbitration_id=self.ee_id, data=data, is_extended_id=False)

    def torque(self, msg: can.Message) -> dict | None:
        """Signals of a TORQUE_SETPOINT for our node, or None for any other frame."""
        if (msg.arbitration_id != self.tq_id or msg.is_extended_id or msg.is_remote_frame
                or msg.is_error_frame or len(msg.data) != self.tq_msg.length):
            return None
        return self.tq_msg.decode(bytes(msg.data), decode_choices=False, scaling=True)


def _tau(sig: dict) -> tuple[list[float], bool]:
    return [sig["TQ_TAU0"], sig["TQ_TAU1"], sig["TQ_TAU2"]], bool(sig["TQ_BRAKE"])


def run_bridge(bus: can.BusABC, plant: Plant, *, node: int = 1, lockstep: bool = False,
               duration_s: float | None = None, ee_divider: int = 10,
               stop: threading.Event | None = None,
               resend_timeout_s: float = 0.5, startup_resend_s: float = 0.1,
               torque_timeout_s: float = 0.05, max_lag_s: float = 1.0,
               brake_until_first_torque: bool = True,
               on_tick: Callable[[Plant, BridgeStats], None] | None = None) -> BridgeStats:
    """Run the plant on `bus` until `duration_s` simulated seconds or `stop` is set.

    Returns the counters. `on_tick(plant, stats)` runs after every physics
    step (tests, tracing). The bus is not closed here.
    """
    if ee_divider < 1:
        raise ValueError(f"ee_divider must be >= 1, got {ee_divider}")
    stop = stop or threading.Event()
    codec = _Codec(node)
    stats = BridgeStats()
    max_ticks = None if duration_s is None else int(round(duration_s / plant.dt_s))
    t_start = time.monotonic()
    try:
        if lockstep:
            _lockstep(bus, plant, codec, stats, stop, max_ticks, ee_divider,
                      resend_timeout_s, startup_resend_s, on_tick)
        else:
            _realtime(bus, plant, codec, stats, stop, max_ticks, ee_divider,
                      torque_timeout_s, max_lag_s, brake_until_first_torque, on_tick)
    finally:
        stats.wall_s = time.monotonic() - t_start
    return stats


class _Sender:
    def __init__(self, bus: can.BusABC, plant: Plant, codec: _Codec, stats: BridgeStats, ee_divider: int):
        self.bus, self.plant, self.codec, self.stats, self.ee_divider = bus, plant, codec, stats, ee_divider
        self.ee_seq = 0

    def _send(self, msg: can.Message) -> bool:
        try:
            self.bus.send(msg)
            return True
        except can.CanError:
            self.stats.send_errors += 1
            return False

    def encoder(self, tick: int) -> None:
        if self._send(self.codec.encoder(tick, self.plant.joint_positions())):
            self.stats.encoder_sent += 1

    def after_step(self, tick: int) -> None:
        """ENCODER of the new state, PLANT_EE every ee_divider-th tick."""
        self.encoder(tick)
        if self.stats.ticks % self.ee_divider == 0:
            if self._send(self.codec.ee(self.ee_seq, self.plant.ee_position())):
                self.stats.ee_sent += 1
            self.ee_seq = (self.ee_seq + 1) % EE_SEQ_MOD


def _lockstep(bus, plant, codec, stats, stop, max_ticks, ee_divider,
              resend_timeout_s, startup_resend_s, on_tick) -> None:
    tx = _Sender(bus, plant, codec, stats, ee_divider)
    tick = 0
    answered = False
    tx.encoder(tick)
    last_tx = time.monotonic()
    while not stop.is_set() and (max_ticks is None or stats.ticks < max_ticks):
        wait = resend_timeout_s if answered else startup_resend_s
        remaining = last_tx + wait - time.monotonic()
        if remaining <= 0:
            tx.encoder(tick)
            last_tx = time.monotonic()
            if answered:
                stats.resends += 1
            continue
        msg = bus.recv(timeout=min(remaining, 0.1))  # 0.1 s: stop stays responsive
        if msg is None:
            continue
        sig = codec.torque(msg)
        if sig is None:
            continue
        stats.torque_rx += 1
        if sig["TQ_TICK"] != tick:
            stats.stale_torque += 1
            continue
        answered = True
        tau, brake = _tau(sig)
        plant.step(tau, brake)
        stats.ticks += 1
        stats.torque_applied += 1
        stats.brake_ticks += brake
        tick = (tick + 1) % TICK_MOD
        tx.after_step(tick)
        last_tx = time.monotonic()
        if on_tick is not None:
            on_tick(plant, stats)


def _realtime(bus, plant, codec, stats, stop, max_ticks, ee_divider,
              torque_timeout_s, max_lag_s, brake_until_first_torque, on_tick) -> None:
    tx = _Sender(bus, plant, codec, stats, ee_divider)
    dt = plant.dt_s
    tick = 0
    # Until the first torque frame the brake holds the arm (a drive powers up
    # braked), so a plant started before its firmware does not sag.
    tau, brake = [0.0, 0.0, 0.0], bool(brake_until_first_torque)
    last_rx = None              # monotonic time of the last torque frame
    timed_out = False           # becomes True when an established stream stops
    tx.encoder(tick)
    t0 = time.monotonic()
    k = 0                       # ticks since t0 (the schedule)
    while not stop.is_set() and (max_ticks is None or stats.ticks < max_ticks):
        deadline = t0 + (k + 1) * dt
        # Collect torque frames until this tick's deadline (latest wins).
        drained = 0
        while True:
            now = time.monotonic()
            remaining = deadline - now
            msg = bus.recv(timeout=max(0.0, remaining)) if remaining > 0 else bus.recv(timeout=0.0)
            if msg is None:
                if remaining <= 0 or time.monotonic() >= deadline:
                    break
                continue
            sig = codec.torque(msg)
            drained += 1
            if drained > 1000:  # a flood cannot starve the physics
                break
            if sig is not None:
                stats.torque_rx += 1
                tau, brake = _tau(sig)
                last_rx = time.monotonic()
                timed_out = False
        now = time.monotonic()
        if now - deadline > dt:
            stats.overruns += 1
            if now - deadline > max_lag_s:
                stats.resyncs += 1
                t0, k = now - (k + 1) * dt, k  # restart the schedule at now
        if not timed_out and last_rx is not None and now - last_rx > torque_timeout_s:
            timed_out = True
            stats.torque_timeouts += 1
        plant.step([0.0, 0.0, 0.0] if timed_out else tau, brake)
        stats.ticks += 1
        stats.brake_ticks += brake
        k += 1
        tick = (tick + 1) % TICK_MOD
        tx.after_step(tick)
        if on_tick is not None:
            on_tick(plant, stats)
