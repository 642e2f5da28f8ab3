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

Fault injection (`faults=FaultSpec(...)`, sim_bridge.faults): frame faults
wrap the bus; plant faults (frozen or stopped encoder, stalled joint,
restart) are applied per tick in run time (ticks since start * dt).
"""

from __future__ import annotations

import threading
import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import can

from armproto import dbc as protocol
from armproto.ticks import TICK_MOD

from .faults import FaultCounters, FaultSpec, FaultyBus, PlantFaults
from .plant import Plant

#: The DBC's ranges: values are clamped into them before encoding so a joint
#: beyond +-4 rad (impossible inside the URDF's limits) cannot crash the loop.
Q_MIN_RAD = protocol.signal("ENCODER_FEEDBACK", "ENC_Q0").minimum
Q_MAX_RAD = protocol.signal("ENCODER_FEEDBACK", "ENC_Q0").maximum
EE_MIN_M = protocol.signal("PLANT_EE", "EE_X").minimum
EE_MAX_M = protocol.signal("PLANT_EE", "EE_X").maximum
EE_SEQ_MOD = 1 << protocol.signal("PLANT_EE", "EE_SEQ").length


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

    # Values are clamped into the DBC's ranges here, so cantools' per-signal
    # range check (strict=True, a third of the encode time) is not needed.
    def encoder(self, tick: int, q) -> can.Message:
        data = self.enc_msg.encode({"ENC_TICK": tick, "ENC_Q0": _clamp(q[0], Q_MIN_RAD, Q_MAX_RAD),
                                    "ENC_Q1": _clamp(q[1], Q_MIN_RAD, Q_MAX_RAD),
                                    "ENC_Q2": _clamp(q[2], Q_MIN_RAD, Q_MAX_RAD)},
                                   scaling=True, strict=False)
        return can.Message(arbitration_id=self.enc_id, data=data, is_extended_id=False)

    def ee(self, seq: int, xyz) -> can.Message:
        data = self.ee_msg.encode({"EE_X": _clamp(xyz[0], EE_MIN_M, EE_MAX_M),
                                   "EE_Y": _clamp(xyz[1], EE_MIN_M, EE_MAX_M),
                                   "EE_Z": _clamp(xyz[2], EE_MIN_M, EE_MAX_M), "EE_SEQ": seq},
                                  scaling=True, strict=False)
        return can.Message(arbitration_id=self.ee_id, data=data, is_extended_id=False)

    def torque(self, msg: can.Message) -> dict | None:
        """Signals of a TORQUE_SETPOINT for our node, or None for any other frame."""
        if (msg.arbitration_id != self.tq_id or msg.is_extended_id or msg.is_remote_frame
                or msg.is_error_frame or len(msg.data) != self.tq_msg.length):
            return None
        return self.tq_msg.decode(bytes(msg.data), decode_choices=False, scaling=True)


def _clamp(x, lo: float, hi: float) -> float:
    x = float(x)
    if not x == x:          # NaN: cannot happen from PyBullet; encode as 0, never crash
        return 0.0
    return lo if x < lo else hi if x > hi else x


def _tau(sig: dict) -> tuple[list[float], bool]:
    return [sig["TQ_TAU0"], sig["TQ_TAU1"], sig["TQ_TAU2"]], bool(sig["TQ_BRAKE"])


def run_bridge(bus: can.BusABC, plant: Plant, *, node: int = 1, lockstep: bool = False,
               duration_s: float | None = None, ee_divider: int = 10,
               stop: threading.Event | None = None,
               resend_timeout_s: float = 0.5, startup_resend_s: float = 0.1,
               torque_timeout_s: float = 0.05, max_lag_s: float = 1.0,
               brake_until_first_torque: bool = True,
               faults: FaultSpec | None = None,
               on_tick: Callable[[Plant, BridgeStats], None] | None = None) -> BridgeStats:
    """Run the plant on `bus` until `duration_s` simulated seconds or `stop` is set.

    Returns the counters. `faults` injects frame and plant faults
    (sim_bridge.faults). `on_tick(plant, stats)` runs after every physics
    step (tests, tracing). The bus is not closed here.
    """
    if ee_divider < 1:
        raise ValueError(f"ee_divider must be >= 1, got {ee_divider}")
    if faults is not None and faults.stop_encoder and lockstep:
        raise ValueError("stop_encoder needs real-time mode: in lockstep nothing would advance")
    loop = _Loop(bus, plant, node, ee_divider, stop or threading.Event(), duration_s, faults, on_tick)
    t_start = time.monotonic()
    try:
        if lockstep:
            loop.lockstep(resend_timeout_s, startup_resend_s)
        else:
            loop.realtime(torque_timeout_s, max_lag_s, brake_until_first_torque)
    finally:
        loop.stats.wall_s = time.monotonic() - t_start
        if faults is not None:
            loop.stats.extra["faults"] = loop.fault_counters.as_dict()
    return loop.stats


class _Loop:
    """State shared by the two modes: the plant, the bus, the tick counter, faults."""

    def __init__(self, bus, plant: Plant, node: int, ee_divider: int, stop: threading.Event,
                 duration_s: float | None, faults: FaultSpec | None, on_tick) -> None:
        self.plant, self.stop, self.on_tick, self.ee_divider = plant, stop, on_tick, ee_divider
        self.codec = _Codec(node)
        self.stats = BridgeStats()
        self.max_ticks = None if duration_s is None else int(round(duration_s / plant.dt_s))
        self.fault_counters = FaultCounters()
        self.pf = None
        if faults is not None and faults.frame_faults:
            bus = FaultyBus(bus, faults, self.fault_counters)
        if faults is not None and faults.any:
            self.pf = PlantFaults(faults, self.fault_counters)
        self.bus = bus
        self.tick = 0
        self.ee_seq = 0

    # -- helpers ---------------------------------------------------------------------------
    def running(self) -> bool:
        return not self.stop.is_set() and (self.max_ticks is None or self.stats.ticks < self.max_ticks)

    @property
    def run_t(self) -> float:
        return self.stats.ticks * self.plant.dt_s

    def _send(self, msg: can.Message) -> bool:
        try:
            self.bus.send(msg)
            return True
        except can.CanError:
            self.stats.send_errors += 1
            return False

    def send_encoder(self) -> None:
        q = self.plant.joint_positions()
        if self.pf is not None:
            q = self.pf.encoder_q(self.run_t, q)
            if q is None:
                return
        if self._send(self.codec.encoder(self.tick, q)):
            self.stats.encoder_sent += 1

    def step(self, tau, brake: bool) -> None:
        """One physics tick, then ENCODER (and PLANT_EE every ee_divider-th tick)."""
        if self.pf is not None:
            stalled = self.pf.stalled(self.run_t)
            if stalled != self.plant.stalled:
                self.plant.set_stalled(stalled)
            self.fault_counters.stall_ticks += bool(stalled)
        self.plant.step(tau, brake)
        self.stats.ticks += 1
        self.stats.brake_ticks += brake
        self.tick = (self.tick + 1) % TICK_MOD
        self.send_encoder()
        if self.stats.ticks % self.ee_divider == 0:
            if self._send(self.codec.ee(self.ee_seq, self.plant.ee_position())):
                self.stats.ee_sent += 1
            self.ee_seq = (self.ee_seq + 1) % EE_SEQ_MOD
        if self.on_tick is not None:
            self.on_tick(self.plant, self.stats)

    def maybe_restart(self) -> bool:
        """Fault injection: a plant restart due now? Then go silent, come back at home."""
        if self.pf is None:
            return False
        gap = self.pf.restart_gap(self.run_t)
        if gap is None:
            return False
        end = time.monotonic() + gap
        while time.monotonic() < end and not self.stop.is_set():
            self.bus.recv(timeout=min(0.05, max(0.0, end - time.monotonic())))  # frames into the void
        self.plant.reset()
        self.tick, self.ee_seq = 0, 0
        return True

    # -- lockstep --------------------------------------------------------------------------
    def lockstep(self, resend_timeout_s: float, startup_resend_s: float) -> None:
        stats, codec = self.stats, self.codec
        answered = False
        self.send_encoder()
        last_tx = time.monotonic()
        while self.running():
            wait = resend_timeout_s if answered else startup_resend_s
            remaining = last_tx + wait - time.monotonic()
            if remaining <= 0:
                self.send_encoder()
                last_tx = time.monotonic()
                if answered:
                    stats.resends += 1
                continue
            msg = self.bus.recv(timeout=min(remaining, 0.1))  # 0.1 s: stop stays responsive
            if msg is None:
                continue
            sig = codec.torque(msg)
            if sig is None:
                continue
            stats.torque_rx += 1
            if sig["TQ_TICK"] != self.tick:
                stats.stale_torque += 1
                continue
            answered = True
            tau, brake = _tau(sig)
            stats.torque_applied += 1
            self.step(tau, brake)
            if self.maybe_restart():
                answered = False
                self.send_encoder()
            last_tx = time.monotonic()

    # -- real time -------------------------------------------------------------------------
    def realtime(self, torque_timeout_s: float, max_lag_s: float, brake_until_first_torque: bool) -> None:
        stats, codec, dt = self.stats, self.codec, self.plant.dt_s
        # Until the first torque frame the brake holds the arm (a drive powers up
        # braked), so a plant started before its firmware does not sag.
        tau, brake = [0.0, 0.0, 0.0], bool(brake_until_first_torque)
        last_rx = None              # monotonic time of the last torque frame
        timed_out = False           # becomes True when an established stream stops
        self.send_encoder()
        t0 = time.monotonic()
        k = 0                       # ticks since t0 (the schedule)
        while self.running():
            deadline = t0 + (k + 1) * dt
            # Collect torque frames until this tick's deadline (latest wins).
            drained = 0
            while True:
                remaining = deadline - time.monotonic()
                msg = self.bus.recv(timeout=max(0.0, remaining))
                if msg is None:
                    if remaining <= 0 or time.monotonic() >= deadline:
                        break
                    continue
                drained += 1
                sig = codec.torque(msg)
                if sig is not None:
                    stats.torque_rx += 1
                    tau, brake = _tau(sig)
                    last_rx = time.monotonic()
                    timed_out = False
                if drained > 1000:  # a flood cannot starve the physics
                    break
            now = time.monotonic()
            if now - deadline > dt:
                stats.overruns += 1
                if now - deadline > max_lag_s:
                    stats.resyncs += 1
                    t0 = now - (k + 1) * dt  # restart the schedule at now
            if not timed_out and last_rx is not None and now - last_rx > torque_timeout_s:
                timed_out = True
                stats.torque_timeouts += 1
            self.step([0.0, 0.0, 0.0] if timed_out else tau, brake)
            k += 1
            if self.maybe_restart():
                tau, brake = [0.0, 0.0, 0.0], bool(brake_until_first_torque)
                last_rx, timed_out = None, False
                self.send_encoder()
                t0, k = time.monotonic(), 0
