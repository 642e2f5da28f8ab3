"""The plant's CAN loop: encoder frames out, torque frames in (dbc/arm.dbc, v1).

`run_bridge(bus, plant, ...)` takes an open `can.BusABC` and a `Plant`; only the
CLI opens a bus. Frames (arbitration id = base id | node id):

- sends ENCODER_FEEDBACK (tick 0..127, wrapping; q0..q2 in rad, Q16 on the
  wire) every physics tick, and PLANT_EE (tip position, ground truth;
  seq 0..15 wrapping) every `ee_divider` ticks (configs/rates.toml);
- receives TORQUE_SETPOINT (TQ_TICK, TQ_TAU0..2 in N*m, TQ_BRAKE) and applies it.
  Every other frame is ignored (our own frames come back on udp_multicast;
  on python-can's udp_multicast bus the plant speaks its socket directly,
  with a kernel filter that keeps only its torque frames: see _UdpPort).

Three timing modes (PL_MODE in PLANT_STATUS):

lockstep (`lockstep=True`, `rtf=None`)
    send ENCODER(k); wait for TORQUE_SETPOINT with TQ_TICK == k (others are
    stale: counted, ignored); apply it, step 1 ms, k+1, send ENCODER(k+1).
    No answer within `resend_timeout_s` (wall) -> send ENCODER(k) again (the
    firmware answers a repeated tick with its last torque frame, so this is
    idempotent). Until the first answer the plant repeats tick 0 every
    `startup_resend_s`, which is how it waits for a firmware started later.
    Simulated time advances only with answers: deterministic, as fast as the
    loop allows.

paced lockstep (`lockstep=True`, `rtf=R`)
    lockstep, and ENCODER(k) is not sent before its slot t0 + k*dt/R of the
    wall clock: simulated time runs at R times real time, and the loop is
    still closed every tick with the firmware's answer to that tick. A busy
    machine makes a tick late (PL_LATE); once the loop is more than
    `max_lag_s` behind it restarts the schedule from now instead of
    catching up (PL_SLIPS): simulated time stretches, it is never squeezed.
    What `make run` uses: it holds the arm as still as lockstep does, and
    the achieved factor is reported (PL_RTF).

real time (default)
    A 1 kHz loop on time.monotonic() with absolute deadlines t0 + k*dt; each
    tick applies the latest torque frame received by its deadline, whatever
    its tick (the drive holds its last command; the loop sleeps to each
    deadline and then reads what came, see REALTIME_SPIN_S), and its age
    (tick - TQ_TICK) is measured
    (PL_TORQUE_AGE_MAX): the loop delay the firmware really sees. A tick
    that starts more than one period late counts as late; one more than
    `max_lag_s` late restarts the schedule from now (a slip) rather than
    stepping the backlog back to back: a burst of physics ticks under one
    stale torque is an open-loop excursion no real arm makes, and it was
    what turned host scheduling into ENCODER_JUMP faults.
    If no torque frame arrived for more
    than `torque_timeout_s` (50 ms), the plant applies zero torque -- what a
    real drive does when its command stream stops; the brake stays as last
    commanded (a braked arm stays braked), and the first new frame resumes.
    Before the first torque frame the arm is held by the brake (a drive
    powers up braked; `brake_until_first_torque=False` lets it sag instead).

Every `status_divider` ticks the plant sends PLANT_STATUS: its mode, the
achieved real-time factor and its timing counters.

Order of one tick, every mode: step with the torque, then (paced: at the
tick's slot) send ENCODER of the new state (and PLANT_EE on every
`ee_divider`-th tick, PLANT_STATUS on every `status_divider`-th), then
wait/collect torques for the next tick.

Fault injection (`faults=FaultSpec(...)`, sim_bridge.faults): frame faults
wrap the bus; plant faults (frozen or stopped encoder, stalled joint,
restart) are applied per tick in run time (ticks since start * dt).
"""

from __future__ import annotations

import gc
import select
import socket
import threading
import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import can
from can.interfaces.udp_multicast import UdpMulticastBus
from can.interfaces.udp_multicast.utils import unpack_message as _pycan_unpack

from armproto import codec as fastcodec
from armproto import dbc as protocol
from armproto import hotpath, pycan_wire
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
    overruns: int = 0              # real time and paced: ticks started > 1 period late
    resyncs: int = 0               # real time and paced: schedule restarted after > max_lag_s
    torque_age_max: int = 0        # real time: oldest torque set point applied (ticks)
    status_sent: int = 0           # PLANT_STATUS frames sent
    torque_timeouts: int = 0       # real time: times the command stream went silent
    brake_ticks: int = 0           # ticks stepped with the brake on
    send_errors: int = 0           # bus.send failures (the loop carries on)
    undecodable: int = 0           # datagrams that are no CAN frame python-can accepts
    wall_s: float = 0.0            # wall time of the run
    t_end: float = 0.0             # time.monotonic() when it ended
    progress: list = field(default_factory=list)   # [time.monotonic(), ticks], every ~0.25 s
    mark: dict = field(default_factory=dict)       # the counters when mark_now() was last called
    missed_at: list = field(default_factory=list)  # [time.monotonic(), us late] of the first 200
                                                   # ticks > a period late (since the mark)
    extra: dict = field(default_factory=dict)
    #: real time and paced: how late each tick started after its slot, 1 us
    #: bins (the last one open-ended); as_dict() gives it as {us: ticks}.
    lateness_hist: list = field(default_factory=lambda: [0] * LATENESS_BINS, repr=False)

    def as_dict(self) -> dict:
        hist, self.lateness_hist = self.lateness_hist, []
        try:
            d = asdict(self)
        finally:
            self.lateness_hist = hist
        del d["lateness_hist"]
        d["lateness_us"] = {i: n for i, n in enumerate(hist) if n}
        return d

    def mark_now(self) -> None:
        """Start a measuring window: note the counters (mark) and empty the
        lateness histogram (a benchmark's SIGUSR1, sim_bridge.__main__)."""
        self.mark = {"t": time.monotonic(), "ticks": self.ticks, "overruns": self.overruns,
                     "resyncs": self.resyncs, "encoder_sent": self.encoder_sent,
                     "ee_sent": self.ee_sent, "status_sent": self.status_sent,
                     "torque_rx": self.torque_rx}
        self.lateness_hist = [0] * LATENESS_BINS
        self.missed_at = []


LATENESS_BINS = 20000


class _Codec:
    """The plant's four frames, as (arbitration id, payload): armproto.codec's
    precomputed codecs, equal to cantools' byte for byte and value for value
    (tests/protocol/test_codec.py); cantools itself with ARMHIL_OLD_PATHS=codec."""

    def __init__(self, node: int) -> None:
        db = protocol.db()
        self.node = node
        slow = hotpath.old("codec")

        def enc(name):
            fast = None if slow else fastcodec.for_message(name)
            if fast is not None:
                return fast.encode
            m = db.get_message_by_name(name)
            return lambda values: m.encode(values, scaling=True, strict=False)

        tq = db.get_message_by_name("TORQUE_SETPOINT")
        fast_tq = None if slow else fastcodec.for_message("TORQUE_SETPOINT")
        self._tq_decode = (fast_tq.decode if fast_tq is not None else
                           lambda data: tq.decode(bytes(data), decode_choices=False, scaling=True))
        self.tq_len = tq.length
        self._enc, self._ee, self._st = enc("ENCODER_FEEDBACK"), enc("PLANT_EE"), enc("PLANT_STATUS")
        self.st_id = protocol.frame_id("PLANT_STATUS", node)
        self.modes = protocol.codes("PLANT_STATUS", "PL_MODE")
        self.enc_id = protocol.frame_id("ENCODER_FEEDBACK", node)
        self.ee_id = protocol.frame_id("PLANT_EE", node)
        self.tq_id = protocol.frame_id("TORQUE_SETPOINT", node)

    # Values are clamped into the DBC's ranges here, so cantools' per-signal
    # range check (strict=True, a third of the encode time) is not needed.
    def encoder(self, tick: int, q) -> tuple[int, bytes]:
        return self.enc_id, self._enc({"ENC_TICK": tick, "ENC_Q0": _clamp(q[0], Q_MIN_RAD, Q_MAX_RAD),
                                       "ENC_Q1": _clamp(q[1], Q_MIN_RAD, Q_MAX_RAD),
                                       "ENC_Q2": _clamp(q[2], Q_MIN_RAD, Q_MAX_RAD)})

    def ee(self, seq: int, xyz) -> tuple[int, bytes]:
        return self.ee_id, self._ee({"EE_X": _clamp(xyz[0], EE_MIN_M, EE_MAX_M),
                                     "EE_Y": _clamp(xyz[1], EE_MIN_M, EE_MAX_M),
                                     "EE_Z": _clamp(xyz[2], EE_MIN_M, EE_MAX_M), "EE_SEQ": seq})

    def status(self, mode: str, rtf: float, late: int, slips: int, age_max: int,
               resends: int) -> tuple[int, bytes]:
        return self.st_id, self._st({"PL_MODE": self.modes[mode], "PL_RTF": _clamp(rtf, 0.0, 65.535),
                                     "PL_LATE": late % 65536, "PL_SLIPS": slips % 256,
                                     "PL_TORQUE_AGE_MAX": min(age_max, 255),
                                     "PL_RESENDS": resends % 256})

    def torque(self, frame: tuple) -> dict | None:
        """Signals of a TORQUE_SETPOINT for our node, or None for any other
        frame (arbitration id, not a plain standard data frame, payload)."""
        fid, odd, data = frame
        if fid != self.tq_id or odd or len(data) != self.tq_len:
            return None
        return self._tq_decode(data)


class _BusPort:
    """Frames through python-can's bus.send/bus.recv: any interface, and the
    fault-injecting wrapper."""

    def __init__(self, bus) -> None:
        self.bus = bus
        self.undecodable = 0

    def send(self, fid: int, data: bytes) -> None:
        self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))

    def recv(self, timeout_s: float) -> tuple | None:
        msg = self.bus.recv(timeout=timeout_s)
        if msg is None:
            return None
        return (msg.arbitration_id, msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame,
                msg.data)

    def close(self) -> None:
        pass


class _UdpPort:
    """python-can's own udp_multicast socket (bound, joined, TTL and loop set
    by python-can), spoken directly. Why: python-can's per-frame path
    (select, recvmsg and its timestamp, a msgpack dict, can.Message with
    checks) was a third of the plant's time, and every process gets every
    frame of the bus. Instead:
      - a kernel BPF filter (armproto.pycan_wire) keeps only this node's
        TORQUE_SETPOINT frames (and anything it cannot read): our own
        encoder frames, the firmware's traces and the host's traffic no
        longer wake the plant;
      - a datagram waiting is read without a select();
      - armproto.pycan_wire packs and unpacks python-can's exact bytes
        (tests/protocol/test_pycan_wire.py), falling back to python-can's
        unpack_message for anything unusual.
    The filter is removed when the bridge returns (the bus is the caller's)."""

    def __init__(self, bus, tq_id: int) -> None:
        mc = bus._multicast
        self.sock: socket.socket = mc._socket
        self.dest = mc._send_destination
        self.max_buffer = mc.max_buffer
        self.undecodable = 0
        self.filtered = False
        if not hotpath.old("plant_filter"):
            pycan_wire.attach_filter(self.sock, pycan_wire.id_filter_program([(tq_id, 0x7FF)]))
            self.filtered = True

    def send(self, fid: int, data: bytes) -> None:
        try:
            self.sock.sendto(pycan_wire.pack(fid, data), self.dest)
        except OSError as e:
            raise can.CanOperationError(f"failed to send via socket: {e}") from e

    def recv(self, timeout_s: float, _dontwait=socket.MSG_DONTWAIT) -> tuple | None:
        sock = self.sock
        try:
            d = sock.recv(self.max_buffer, _dontwait)
        except BlockingIOError:
            if timeout_s <= 0 or not select.select((sock,), (), (), timeout_s)[0]:
                return None
            try:
                d = sock.recv(self.max_buffer, _dontwait)
            except BlockingIOError:
                return None
        f = pycan_wire.unpack(d)
        if f is not None:
            return f
        try:
            m = _pycan_unpack(d, check=True)
        except Exception:  # python-can would raise CanOperationError: count it, carry on
            self.undecodable += 1
            return (-1, True, b"")
        return (m.arbitration_id, m.is_extended_id or m.is_remote_frame or m.is_error_frame
                or m.is_fd, m.data)

    def close(self) -> None:
        if self.filtered:
            pycan_wire.detach_filter(self.sock)


#: Real time: the plant sleeps to REALTIME_SPIN_S before each deadline and
#: polls the clock for the rest. A sleeping CPU takes ~50-200 us to wake here
#: (in a VM, a halted vCPU); polling the last 100 us took the plant's jitter
#: p99 from ~230 to ~110 us for ~4 % more of a core (make bench, realtime).
REALTIME_SPIN_S = 100e-6


def _port(bus, codec: _Codec):
    if not isinstance(bus, UdpMulticastBus) or hotpath.old("plant_socket"):
        return _BusPort(bus)
    return _UdpPort(bus, codec.tq_id)


def _clamp(x, lo: float, hi: float) -> float:
    x = float(x)
    if not x == x:          # NaN: cannot happen from PyBullet; encode as 0, never crash
        return 0.0
    return lo if x < lo else hi if x > hi else x


def _tau(sig: dict) -> tuple[list[float], bool]:
    return [sig["TQ_TAU0"], sig["TQ_TAU1"], sig["TQ_TAU2"]], bool(sig["TQ_BRAKE"])


def run_bridge(bus: can.BusABC, plant: Plant, *, node: int = 1, lockstep: bool = False,
               rtf: float | None = None, duration_s: float | None = None, ee_divider: int = 10,
               status_divider: int = 100, stop: threading.Event | None = None,
               resend_timeout_s: float = 0.5, startup_resend_s: float = 0.1,
               torque_timeout_s: float = 0.05, max_lag_s: float | None = None,
               brake_until_first_torque: bool = True,
               faults: FaultSpec | None = None,
               on_tick: Callable[[Plant, BridgeStats], None] | None = None) -> BridgeStats:
    """Run the plant on `bus` until `duration_s` simulated seconds or `stop` is set.

    `rtf` paces lockstep to that real-time factor (None: as fast as the loop
    runs). `max_lag_s` is how far behind its schedule a paced or real-time
    loop may fall before it restarts the schedule (default: 20 ms paced, one
    period in real time). Returns the counters. `faults` injects frame and
    plant faults (sim_bridge.faults). `on_tick(plant, stats)` runs after every
    physics step (tests, tracing). The bus is not closed here.
    """
    if ee_divider < 1 or status_divider < 1:
        raise ValueError(f"ee_divider and status_divider must be >= 1, got {ee_divider}, {status_divider}")
    if rtf is not None and not (rtf > 0 and lockstep):
        raise ValueError(f"rtf paces lockstep and must be > 0, got {rtf} (lockstep={lockstep})")
    if faults is not None and faults.stop_encoder and lockstep:
        raise ValueError("stop_encoder needs real-time mode: in lockstep nothing would advance")
    mode = "realtime" if not lockstep else "lockstep" if rtf is None else "paced"
    timed = mode != "lockstep" and not hotpath.old("plant_gc")
    if timed:
        # A full collection walks every object the process holds (PyBullet's,
        # numpy's, cantools' database: tens of milliseconds): long enough to
        # miss ticks. The loop's own garbage is acyclic and freed by reference
        # counting, so move what exists now out of the collector's way.
        gc.collect()
        gc.freeze()
    loop = _Loop(bus, plant, node, ee_divider, status_divider, stop or threading.Event(),
                 duration_s, faults, on_tick, mode)
    t_start = time.monotonic()
    try:
        if lockstep:
            lag = 0.02 if max_lag_s is None else max_lag_s
            loop.lockstep(resend_timeout_s, startup_resend_s, rtf, lag)
        else:
            lag = plant.dt_s if max_lag_s is None else max_lag_s
            loop.realtime(torque_timeout_s, lag, brake_until_first_torque)
    finally:
        if timed:
            gc.unfreeze()
        loop.port.close()
        loop.stats.undecodable = loop.port.undecodable
        loop.stats.t_end = time.monotonic()
        loop.stats.wall_s = loop.stats.t_end - t_start
        if faults is not None:
            loop.stats.extra["faults"] = loop.fault_counters.as_dict()
    return loop.stats


class _Schedule:
    """Wall-clock slots t0 + k * period for the ticks of a paced or real-time
    loop; falling more than max_lag_s behind restarts it from now (a slip)."""

    def __init__(self, period_s: float, max_lag_s: float, stats: BridgeStats):
        self.period, self.max_lag, self.stats = period_s, max_lag_s, stats
        self.restart(0)

    def restart(self, k: int) -> None:
        self.t0 = time.monotonic() - k * self.period

    def slot(self, k: int) -> float:
        return self.t0 + k * self.period

    def check(self, k: int, now: float) -> None:
        """Count tick k late if it started more than a period after its slot."""
        behind = now - self.slot(k)
        i = int(behind * 1e6)
        self.stats.lateness_hist[0 if i < 0 else i if i < LATENESS_BINS else LATENESS_BINS - 1] += 1
        if behind > self.period:
            if len(self.stats.missed_at) < 200:
                self.stats.missed_at.append([round(now, 6), i])
            self.stats.overruns += 1
            if behind > self.max_lag:
                self.stats.resyncs += 1
                self.restart(k)


class _Loop:
    """State shared by the modes: the plant, the bus, the tick counter, faults."""

    def __init__(self, bus, plant: Plant, node: int, ee_divider: int, status_divider: int,
                 stop: threading.Event, duration_s: float | None, faults: FaultSpec | None,
                 on_tick, mode: str) -> None:
        self.plant, self.stop, self.on_tick, self.ee_divider = plant, stop, on_tick, ee_divider
        self.status_divider, self.mode = status_divider, mode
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
        self.port = _port(bus, self.codec)
        self.tick = 0
        self.ee_seq = 0
        self.age_max = 0                 # this heartbeat period's oldest torque (real time)
        self.status_wall = self.t_start = self.progress_wall = time.monotonic()
        self.sched: _Schedule | None = None

    # -- helpers ---------------------------------------------------------------------------
    def running(self) -> bool:
        return not self.stop.is_set() and (self.max_ticks is None or self.stats.ticks < self.max_ticks)

    @property
    def run_t(self) -> float:
        return self.stats.ticks * self.plant.dt_s

    def _send(self, frame: tuple[int, bytes]) -> bool:
        try:
            self.port.send(*frame)
            return True
        except can.CanError:
            self.stats.send_errors += 1
            return False

    def send_encoder(self) -> None:
        q = self.plant.joint_angles()
        if self.pf is not None:
            q = self.pf.encoder_q(self.run_t, q)
            if q is None:
                return
        if self._send(self.codec.encoder(self.tick, q)):
            self.stats.encoder_sent += 1

    def step(self, tau, brake: bool) -> None:
        """One physics tick (no frames: see publish)."""
        if self.pf is not None:
            stalled = self.pf.stalled(self.run_t)
            if stalled != self.plant.stalled:
                self.plant.set_stalled(stalled)
            self.fault_counters.stall_ticks += bool(stalled)
        self.plant.step(tau, brake)
        self.stats.ticks += 1
        self.stats.brake_ticks += brake
        self.tick = (self.tick + 1) % TICK_MOD

    def publish(self) -> None:
        """The frames of the state just stepped to: ENCODER, and PLANT_EE /
        PLANT_STATUS on their dividers."""
        self.send_encoder()
        n = self.stats.ticks
        if n % self.ee_divider == 0:
            if self._send(self.codec.ee(self.ee_seq, self.plant.ee_position())):
                self.stats.ee_sent += 1
            self.ee_seq = (self.ee_seq + 1) % EE_SEQ_MOD
        if n % self.status_divider == 0:
            now = time.monotonic()
            wall, self.status_wall = now - self.status_wall, now
            rtf = self.status_divider * self.plant.dt_s / wall if wall > 0 else 0.0
            st = self.stats
            if self._send(self.codec.status(self.mode, rtf, st.overruns, st.resyncs,
                                            self.age_max, st.resends)):
                st.status_sent += 1
            self.age_max = 0
            if now - self.progress_wall >= 0.25:
                self.progress_wall = now
                st.progress.append([round(now, 6), st.ticks])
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
            self.port.recv(min(0.05, max(0.0, end - time.monotonic())))  # frames into the void
        self.plant.reset()
        self.tick, self.ee_seq = 0, 0
        return True

    # -- lockstep, paced or not -----------------------------------------------------------
    def lockstep(self, resend_timeout_s: float, startup_resend_s: float,
                 rtf: float | None, max_lag_s: float) -> None:
        stats, codec = self.stats, self.codec
        sched = self.sched = None if rtf is None else _Schedule(self.plant.dt_s / rtf, max_lag_s, stats)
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
            frame = self.port.recv(min(remaining, 0.1))  # 0.1 s: stop stays responsive
            if frame is None:
                continue
            sig = codec.torque(frame)
            if sig is None:
                continue
            stats.torque_rx += 1
            if sig["TQ_TICK"] != self.tick:
                stats.stale_torque += 1
                continue
            if not answered and sched is not None:
                sched.restart(stats.ticks)      # the schedule starts with the first answer
            answered = True
            tau, brake = _tau(sig)
            stats.torque_applied += 1
            self.age_max = stats.torque_age_max = 1   # each tick's own answer
            self.step(tau, brake)
            if sched is not None:
                slot = sched.slot(stats.ticks)
                if (ahead := slot - time.monotonic()) > 0:
                    time.sleep(ahead)
                sched.check(stats.ticks, time.monotonic())
            self.publish()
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
        tq_tick = None              # TQ_TICK of the torque in force
        last_rx = None              # monotonic time of the last torque frame
        timed_out = False           # becomes True when an established stream stops
        # python-can's path (and fault injection, which sends delayed frames
        # from inside recv) keeps waiting on the bus
        sleep_first = isinstance(self.port, _UdpPort) and not hotpath.old("plant_rt_wait")
        self.send_encoder()
        sched = self.sched = _Schedule(dt, max_lag_s, stats)
        k = 0                       # ticks since the schedule's start
        while self.running():
            deadline = sched.slot(k + 1)
            if sleep_first:
                # Our own socket: sleep to (just before) the deadline, then
                # take what came meanwhile (latest wins below) -- one wake-up
                # a tick instead of one more for each torque frame.
                ahead = deadline - time.monotonic() - REALTIME_SPIN_S
                if ahead > 0:
                    time.sleep(ahead)
                while time.monotonic() < deadline:
                    pass
            # Collect torque frames until this tick's deadline (latest wins).
            drained = 0
            while True:
                remaining = deadline - time.monotonic()
                frame = self.port.recv(max(0.0, remaining))
                if frame is None:
                    if remaining <= 0 or time.monotonic() >= deadline:
                        break
                    continue
                drained += 1
                sig = codec.torque(frame)
                if sig is not None:
                    stats.torque_rx += 1
                    tau, brake = _tau(sig)
                    tq_tick = int(sig["TQ_TICK"])
                    last_rx = time.monotonic()
                    timed_out = False
                if drained > 1000:  # a flood cannot starve the physics
                    break
            now = time.monotonic()
            if not timed_out and last_rx is not None and now - last_rx > torque_timeout_s:
                timed_out = True
                stats.torque_timeouts += 1
            if tq_tick is not None and not timed_out:
                # the set point answers encoder tick tq_tick; it acts on tick self.tick
                age = (self.tick - tq_tick) % TICK_MOD + 1
                self.age_max = max(self.age_max, age)
                stats.torque_age_max = max(stats.torque_age_max, age)
            self.step([0.0, 0.0, 0.0] if timed_out else tau, brake)
            self.publish()
            k += 1
            sched.check(k, now)
            if self.maybe_restart():
                tau, brake = [0.0, 0.0, 0.0], bool(brake_until_first_torque)
                tq_tick, last_rx, timed_out = None, None, False
                self.send_encoder()
                sched.restart(0)
                k = 0
