"""Fault injection for the plant: what a real bus and a real arm do wrong.

Two kinds, both seeded (`seed`) so a failing run can be repeated:

Frame faults (`FaultyBus`, wrapping the bus `run_bridge` uses)
    on every frame the plant sends, independently: ``drop`` (probability),
    ``corrupt`` (one random bit of the payload flipped; the CAN CRC would
    normally catch this, so it stands for a sender with a bug or a CRC
    collision), ``duplicate`` (sent twice), ``delay`` (held back `delay_s`
    of wall time and sent later, so it arrives out of order); and on every
    frame received, ``rx_drop`` (lost before the plant sees it).
    Wall time, because that is what a bus delays by; in lockstep the plant
    stands still meanwhile.

Plant faults (`PlantFaults`, driven by run_bridge once per tick)
    in *run* time, the simulated seconds since the bridge started
    (`ticks * dt`, not reset by a restart):
    ``freeze_encoder`` (T0, T1): encoder frames keep coming, tick counting,
    but carry the joint angles of T0 (a stuck sensor);
    ``stop_encoder`` (T0, T1): no ENCODER_FEEDBACK at all (a cut cable; real
    time only, since in lockstep nothing would move);
    ``stall`` (J, T0, T1): joint J mechanically blocked (Plant.set_stalled);
    ``restart`` (T, GAP): the plant process "restarts" at T: silent for GAP
    wall seconds, then back at home pose, tick 0, velocities 0, EE seq 0,
    and (lockstep) start-up again / (real time) braked until a torque frame;
    ``encoder_noise`` (sigma, rad): seeded Gaussian noise on every encoder
    reading, drawn by run tick, so a resent frame carries the same reading.

Counters go to ``BridgeStats.extra["faults"]``.
"""

from __future__ import annotations

import heapq
import itertools
import random
import time
from dataclasses import asdict, dataclass, field

import can


@dataclass
class FaultSpec:
    """What to inject. All rates are probabilities per frame (0..1)."""

    drop: float = 0.0
    corrupt: float = 0.0
    duplicate: float = 0.0
    delay: float = 0.0
    delay_s: float = 0.005
    rx_drop: float = 0.0
    freeze_encoder: list[tuple[float, float]] = field(default_factory=list)
    stop_encoder: list[tuple[float, float]] = field(default_factory=list)
    stall: list[tuple[int, float, float]] = field(default_factory=list)
    restart: list[tuple[float, float]] = field(default_factory=list)
    encoder_noise: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("drop", "corrupt", "duplicate", "delay", "rx_drop"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"fault rate {name} must be in 0..1, got {v}")
        if not 0.0 <= self.encoder_noise <= 0.05:
            raise ValueError(f"encoder noise must be 0..0.05 rad, got {self.encoder_noise}")
        if not self.delay_s >= 0.0:
            raise ValueError(f"delay must be >= 0 s, got {self.delay_s}")
        for t0, t1 in self.freeze_encoder + self.stop_encoder:
            if not 0.0 <= t0 < t1:
                raise ValueError(f"fault window must satisfy 0 <= start < end, got {t0}:{t1}")
        for j, t0, t1 in self.stall:
            if j not in (0, 1, 2) or not 0.0 <= t0 < t1:
                raise ValueError(f"stall needs joint 0..2 and 0 <= start < end, got {j}:{t0}:{t1}")
        for t, gap in self.restart:
            if not (t > 0.0 and gap >= 0.0):
                raise ValueError(f"restart needs time > 0 and gap >= 0, got {t}:{gap}")

    @property
    def frame_faults(self) -> bool:
        return any((self.drop, self.corrupt, self.duplicate, self.delay, self.rx_drop))

    @property
    def any(self) -> bool:
        return self.frame_faults or any((self.freeze_encoder, self.stop_encoder, self.stall, self.restart,
                                         self.encoder_noise))


@dataclass
class FaultCounters:
    dropped: int = 0
    corrupted: int = 0
    duplicated: int = 0
    delayed: int = 0
    rx_dropped: int = 0
    frozen_frames: int = 0
    stopped_frames: int = 0
    stall_ticks: int = 0
    restarts: int = 0

    def as_dict(self) -> dict:
        return asdict(self)


class FaultyBus:
    """A bus that loses, corrupts, duplicates and delays the frames it carries.

    Duck-types the part of can.BusABC that run_bridge uses (send, recv,
    shutdown); anything else is passed through to the wrapped bus.
    """

    def __init__(self, bus: can.BusABC, spec: FaultSpec, counters: FaultCounters,
                 rng: random.Random | None = None) -> None:
        self.bus, self.spec, self.counters = bus, spec, counters
        self.rng = rng or random.Random(spec.seed)
        self._later: list[tuple[float, int, can.Message]] = []
        self._seq = itertools.count()

    def __getattr__(self, name):
        return getattr(self.bus, name)

    def _flush(self) -> None:
        now = time.monotonic()
        while self._later and self._later[0][0] <= now:
            _, _, msg = heapq.heappop(self._later)
            self.bus.send(msg)

    def _corrupt(self, msg: can.Message) -> can.Message:
        data = bytearray(msg.data)
        if data:
            bit = self.rng.randrange(8 * len(data))
            data[bit // 8] ^= 1 << (bit % 8)
        return can.Message(arbitration_id=msg.arbitration_id, data=bytes(data),
                           is_extended_id=msg.is_extended_id, dlc=msg.dlc)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._flush()
        s, rng, c = self.spec, self.rng, self.counters
        if s.drop and rng.random() < s.drop:
            c.dropped += 1
            return
        if s.corrupt and rng.random() < s.corrupt:
            msg = self._corrupt(msg)
            c.corrupted += 1
        copies = 1
        if s.duplicate and rng.random() < s.duplicate:
            copies = 2
            c.duplicated += 1
        if s.delay and rng.random() < s.delay:
            c.delayed += 1
            for _ in range(copies):
                heapq.heappush(self._later, (time.monotonic() + s.delay_s, next(self._seq), msg))
            return
        for _ in range(copies):
            self.bus.send(msg, timeout)

    def recv(self, timeout: float | None = None) -> can.Message | None:
        end = None if timeout is None else time.monotonic() + timeout
        while True:
            self._flush()
            now = time.monotonic()
            wait = None if end is None else max(0.0, end - now)
            if self._later:
                due = max(0.0, self._later[0][0] - now)
                wait = due if wait is None else min(wait, due)
            msg = self.bus.recv(timeout=wait)
            if msg is not None:
                if self.spec.rx_drop and self.rng.random() < self.spec.rx_drop:
                    self.counters.rx_dropped += 1
                else:
                    return msg
            if end is not None and time.monotonic() >= end:
                self._flush()
                return None

    def shutdown(self) -> None:
        self.bus.shutdown()


class PlantFaults:
    """The time-windowed plant faults of a FaultSpec, asked once per tick by run_bridge."""

    #: encoder noise is drawn this many ticks at a time
    NOISE_CHUNK = 4096

    def __init__(self, spec: FaultSpec, counters: FaultCounters, dt_s: float = 1e-3) -> None:
        self.spec, self.counters, self.dt_s = spec, counters, dt_s
        self._frozen_q = None
        self._restarts_done: set[int] = set()
        self._noise = None
        self._rng = None

    def _noise_at(self, run_t: float):
        import numpy as np

        k = int(round(run_t / self.dt_s))
        if self._rng is None:
            self._rng = np.random.default_rng(self.spec.seed)
            self._noise = np.empty((0, 3))
        while k >= len(self._noise):
            self._noise = np.vstack([self._noise, self._rng.normal(0.0, self.spec.encoder_noise,
                                                                   (self.NOISE_CHUNK, 3))])
        return self._noise[k]

    @staticmethod
    def _inside(windows, t: float) -> bool:
        return any(t0 <= t < t1 for t0, t1 in windows)

    def encoder_q(self, run_t: float, q):
        """The angles the encoder frame carries at run time `run_t`; None: send nothing."""
        if self._inside(self.spec.stop_encoder, run_t):
            self.counters.stopped_frames += 1
            return None
        if self._inside(self.spec.freeze_encoder, run_t):
            if self._frozen_q is None:
                self._frozen_q = list(q)
            self.counters.frozen_frames += 1
            return self._frozen_q
        self._frozen_q = None
        if self.spec.encoder_noise > 0.0:
            n = self._noise_at(run_t)
            return q[0] + float(n[0]), q[1] + float(n[1]), q[2] + float(n[2])
        return q

    def stalled(self, run_t: float) -> frozenset:
        return frozenset(j for j, t0, t1 in self.spec.stall if t0 <= run_t < t1)

    def restart_gap(self, run_t: float) -> float | None:
        """GAP seconds when a restart is due at `run_t` (once each), else None."""
        for i, (t, gap) in enumerate(self.spec.restart):
            if i not in self._restarts_done and run_t >= t:
                self._restarts_done.add(i)
                self.counters.restarts += 1
                return gap
        return None


# -- command-line syntax (sim_bridge.__main__) --------------------------------------------
def _floats(text: str, n: int, what: str) -> list[float]:
    parts = text.split(":")
    if len(parts) != n:
        raise ValueError(f"{what}: expected {n} values separated by ':', got {text!r}")
    try:
        return [float(x) for x in parts]
    except ValueError:
        raise ValueError(f"{what}: not a number in {text!r}") from None


def add_arguments(ap) -> None:
    g = ap.add_argument_group("fault injection (times in simulated seconds of the run)")
    g.add_argument("--drop", type=float, default=0.0, metavar="P", help="drop sent frames with probability P")
    g.add_argument("--corrupt", type=float, default=0.0, metavar="P", help="flip one payload bit, probability P")
    g.add_argument("--duplicate", type=float, default=0.0, metavar="P", help="send frames twice, probability P")
    g.add_argument("--delay", metavar="P:S", help="delay sent frames by S wall seconds, probability P")
    g.add_argument("--rx-drop", type=float, default=0.0, metavar="P", help="lose received frames, probability P")
    g.add_argument("--freeze-encoder", action="append", default=[], metavar="T0:T1",
                   help="encoder angles stuck from T0 to T1 (repeatable)")
    g.add_argument("--stop-encoder", action="append", default=[], metavar="T0:T1",
                   help="no encoder frames from T0 to T1 (real time only; repeatable)")
    g.add_argument("--stall", action="append", default=[], metavar="J:T0:T1",
                   help="joint J blocked from T0 to T1 (repeatable)")
    g.add_argument("--restart-at", action="append", default=[], metavar="T[:GAP]",
                   help="plant restarts at T after GAP wall seconds of silence (default 0.1; repeatable)")
    g.add_argument("--fault-seed", type=int, default=0, metavar="N", help="random seed of the frame faults")


def spec_from_args(args) -> FaultSpec:
    delay, delay_s = (0.0, 0.005)
    if args.delay:
        delay, delay_s = _floats(args.delay, 2, "--delay")
    restarts = []
    for r in args.restart_at:
        restarts.append(tuple(_floats(r, 2, "--restart-at")) if ":" in r
                        else (_floats(r, 1, "--restart-at")[0], 0.1))
    stalls = []
    for s in args.stall:
        j, t0, t1 = _floats(s, 3, "--stall")
        if j != int(j):
            raise ValueError(f"--stall: joint must be 0, 1 or 2, got {s!r}")
        stalls.append((int(j), t0, t1))
    return FaultSpec(drop=args.drop, corrupt=args.corrupt, duplicate=args.duplicate, delay=delay,
                     delay_s=delay_s, rx_drop=args.rx_drop,
                     freeze_encoder=[tuple(_floats(w, 2, "--freeze-encoder")) for w in args.freeze_encoder],
                     stop_encoder=[tuple(_floats(w, 2, "--stop-encoder")) for w in args.stop_encoder],
                     stall=stalls, restart=restarts, seed=args.fault_seed)
