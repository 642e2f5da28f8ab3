"""CAN logs in the formats other CAN tools read, with python-can's own writers,
readers and player timing; and the tap that hangs a tracer and a logger on a bus.

The format follows the file's suffix, as python-can's Logger/LogReader choose
it: .blf (Vector binary), .asc (Vector ASCII), .log (candump -L), .csv,
.trc (PEAK), .mf4 (ASAM MDF, through asammdf).

    log = CanLog("run.blf")                         # a can.Listener; counts frames
    tap = Tap(open_bus(...), [tracer, log])         # its own bus: every frame, the host's own too
    ...
    tap.close()                                     # stops the notifier, closes tracer and log

A log in segments (armhil.segments: a directory with one file per segment
and manifest.json) is written by SegmentedCanLog, python-can's rotating
logger (can.io.BaseRotatingLogger, whose SizedRotatingLogger splits by size
only) split by size, by duration, or when the run that owns it says so
(`armctl run` splits its CAN log where it splits its recording).

`replay(bus, path)` plays a log onto a bus at its recorded pace (or as fast as
the bus takes it); `read_log(path)` iterates a log's frames, a set's segment
after segment.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import can
from can.io.logger import BaseRotatingLogger

from armproto import ArmhilError, enable_mf4
from armproto.dbc import NODE_MASK, db

#: Suffixes python-can reads and writes whose contents armhil has checked
#: round-trip (tests/host/test_canlog_formats.py); .mf4 only where asammdf is installed.
FORMATS = (".blf", ".asc", ".log", ".csv", ".trc", ".mf4")


def check_suffix(path: str | Path) -> Path:
    p = Path(path)
    suffix = "".join(p.suffixes[-2:]) if p.suffix == ".gz" else p.suffix
    if suffix.lower() not in FORMATS:
        raise ArmhilError(f"{p}: unknown CAN log format {suffix or '(no suffix)'!r} "
                          f"(use one of {', '.join(FORMATS)})")
    if suffix.lower() == ".mf4":
        try:
            enable_mf4()
        except ImportError:
            raise ArmhilError(".mf4 logs need the asammdf package (pip install asammdf)") from None
    return p


class CanLog(can.Listener):
    """Every frame it is given, written with python-can's writer for the suffix."""

    def __init__(self, path: str | Path):
        self.path = check_suffix(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._writer = can.Logger(str(self.path))
        except (OSError, ValueError) as e:
            raise ArmhilError(f"cannot write CAN log {self.path}: {e}") from None
        self.frames = 0
        self._stopped = False

    def on_message_received(self, msg: can.Message) -> None:
        self._writer.on_message_received(msg)
        self.frames += 1

    __call__ = on_message_received

    def stop(self) -> None:
        if not self._stopped:
            self._stopped = True
            self._writer.stop()


class SegmentedCanLog(BaseRotatingLogger):
    """A CAN log as a set of segments: python-can's writer for the suffix,
    a new file per segment. It rolls over by itself once its file reaches
    max_bytes (as python-can's SizedRotatingLogger) or its frames span
    max_duration_s of their timestamps (bus time), and when roll_to() says
    (armctl run: at its recording's segment boundaries). Every finished
    segment is handed to on_closed(index, path, frames, first_ts, last_ts)."""

    _supported_formats = set(FORMATS)

    def __init__(self, path_of: Callable[[int], Path], *, max_bytes: int = 0, max_duration_s: float = 0.0,
                 on_closed: Callable[..., None] | None = None, on_opened: Callable[[int], None] | None = None,
                 on_stopped: Callable[[], None] | None = None):
        super().__init__()
        self.path_of = path_of
        self.max_bytes = int(max_bytes)
        self.max_duration_s = float(max_duration_s)
        self.on_closed = on_closed
        self.on_opened = on_opened
        self.on_stopped = on_stopped
        self.index = 0
        self.frames = 0               # every frame, all segments
        self.segment_frames = 0
        self._first_ts = self._last_ts = None
        self._checked = 0
        self._stopped = False
        self.path = check_suffix(path_of(0))
        self._writer = self._open(self.path)

    def _open(self, path: Path):
        try:
            w = self._get_new_writer(path)
        except (OSError, ValueError) as e:
            raise ArmhilError(f"cannot write CAN log {path}: {e}") from None
        if self.on_opened is not None:
            self.on_opened(self.index)
        return w

    @property
    def writer(self):
        return self._writer

    def file_size(self) -> int | None:
        """The current segment's size as its writer reports it (None: it cannot)."""
        size = getattr(self._writer, "file_size", None)
        try:
            return int(size()) if size is not None else None
        except (OSError, ValueError, AttributeError, TypeError):
            return None

    def should_rollover(self, msg: can.Message) -> bool:
        if not self.segment_frames:
            return False
        if self.max_duration_s and self._first_ts is not None and \
                msg.timestamp - self._first_ts >= self.max_duration_s:
            return True
        if self.max_bytes:
            # a text writer's tell() is not free: look once every 256 frames
            self._checked += 1
            if self._checked & 255 == 0:
                size = self.file_size()
                return size is not None and size >= self.max_bytes
        return False

    def on_message_received(self, msg: can.Message) -> None:
        super().on_message_received(msg)      # rolls over first when should_rollover() says so
        self.frames += 1
        self.segment_frames += 1
        if self._first_ts is None:
            self._first_ts = msg.timestamp
        self._last_ts = msg.timestamp

    __call__ = on_message_received

    def _close_segment(self) -> None:
        self._writer.stop()
        if self.on_closed is not None:
            self.on_closed(self.index, self.path, self.segment_frames, self._first_ts, self._last_ts)

    def do_rollover(self, index: int | None = None) -> None:
        self._close_segment()
        self.index = self.index + 1 if index is None else index
        self.segment_frames = 0
        self._first_ts = self._last_ts = None
        self.path = self.path_of(self.index)
        self._writer = self._open(self.path)

    def roll_to(self, index: int) -> None:
        """End the current segment here and start segment `index` (armctl run's boundaries)."""
        self.do_rollover(index)
        self.rollover_count += 1

    def stop(self) -> None:
        if not self._stopped:
            self._stopped = True
            self._close_segment()
            if self.on_stopped is not None:
                self.on_stopped()


def log_files(path: str | Path) -> list[Path]:
    """The files of a CAN log: itself, or a set's segments on disk in order
    (armhil.segments); an error in words when there is nothing to read."""
    from .segments import is_set, segment_files

    p = Path(path)
    if is_set(p):
        files = segment_files(p)
        for f in files:
            check_suffix(f)
        return files
    p = check_suffix(path)
    if not p.is_file():
        raise ArmhilError(f"no CAN log {p}" + (" (a directory without a manifest.json: not a set of "
                                               "segments)" if p.is_dir() else ""))
    return [p]


def read_log(path: str | Path) -> Iterator[can.Message]:
    """The frames of a CAN log, in file order (error frames included, as python-can reads them);
    of a set of segments (armhil.segments), segment after segment. A log that
    is not there, an unknown format or a reader that cannot open it is an
    ArmhilError here, at the call, before the caller opens a bus or an output;
    a malformed line or record later is one ArmhilError naming the file."""
    files = log_files(path)
    first = _reader(files[0])

    def frames():
        n = 0
        for k, f in enumerate(files):
            reader = first if k == 0 else _reader(f)
            for msg in _frames(reader, f, n):
                n += 1
                yield msg

    return frames()


def _reader(p: Path):
    try:
        return can.LogReader(str(p))
    except Exception as e:     # python-can's readers raise what their parser hits (struct.error, ...)
        raise ArmhilError(f"cannot read CAN log {p}: {_kind(e)}: {e}") from None


def _kind(e: Exception) -> str:
    t = type(e)
    return t.__qualname__ if t.__module__ == "builtins" else f"{t.__module__}.{t.__qualname__}"


def _frames(reader, p: Path, before: int) -> Iterator[can.Message]:
    n = before
    with reader:
        it = iter(reader)
        while True:
            try:
                msg = next(it)
            except StopIteration:
                return
            except Exception as e:   # a malformed line or record: one clear error, never a traceback
                raise ArmhilError(f"CAN log {p}: unreadable after {n} frames: "
                                  f"{_kind(e)}: {e}") from None
            n += 1
            yield msg


def senders_of(msg: can.Message) -> tuple[str, ...]:
    """The DBC's sender nodes of an armhil frame (FIRMWARE, PLANT, HOST), or ()."""
    if msg.is_extended_id:
        return ()
    try:
        return tuple(db().get_message_by_frame_id(msg.arbitration_id & ~NODE_MASK).senders)
    except KeyError:
        return ()


def replay(bus: can.BusABC, messages: Iterable[can.Message], *, timing: bool = True,
           only: set[str] | None = None, node: int | None = None, skip_s: float = 60.0,
           gap_s: float = 0.0001) -> int:
    """Send a log's frames onto `bus`; return how many were sent.

    timing: at the recorded pace (python-can's MessageSync, as its player does;
    pauses longer than skip_s are cut short), else gap_s apart. only: keep frames
    whose DBC sender is one of these (e.g. {"HOST"} to replay a session's
    commands against a live stack). node: keep only this node's frames."""
    def chosen():
        for m in messages:
            if m.is_error_frame:
                continue
            if node is not None and (m.is_extended_id or m.arbitration_id & NODE_MASK != node):
                continue
            if only is not None and not set(senders_of(m)) & only:
                continue
            m.channel = None         # the log's channel name means nothing on this bus
            yield m

    sent = 0
    for m in can.MessageSync(chosen(), timestamps=timing, gap=gap_s, skip=skip_s):
        try:
            bus.send(m)
        except can.CanError as e:
            raise ArmhilError(f"cannot send frame {sent + 1} of the log: {e}") from None
        sent += 1
    return sent


class Tap:
    """Listeners (tracer, CAN log, ...) on a bus of their own, fed by a
    python-can Notifier thread; close() stops it and closes the listeners."""

    def __init__(self, bus: can.BusABC, listeners: list[can.Listener], timeout_s: float = 0.1):
        self.bus = bus
        self.listeners = list(listeners)
        self.notifier = can.Notifier(bus, self.listeners, timeout=timeout_s)

    def close(self):
        self.notifier.stop()          # calls every listener's stop(): tracer.close(), log.stop()


def open_log_set(path: str | Path, policy, say=print) -> SegmentedCanLog:
    """`armctl log`'s CAN log in segments, split by its own size and
    duration (the frames' timestamps: bus time), with its manifest
    (armhil.segments) written as each segment closes; keep applied then."""
    from .segments import SegmentSet, digest, human_bytes

    p = check_suffix(path)
    suffix = "".join(p.suffixes[-2:]) if p.suffix == ".gz" else p.suffix
    cset = SegmentSet.create(p, kind="canlog", suffix=suffix, policy=policy, dt_s=None)

    def opened(index):
        cset.open(index, first_step=None)

    def closed(index, seg_path, frames, t0, t1):
        f = Path(seg_path)
        cset.closed(index, {"bytes": f.stat().st_size, "sha256": digest(f), "frames": frames,
                            "first_timestamp": t0, "last_timestamp": t1})
        for e in cset.apply_keep(policy):
            say(f"armctl log: deleted segment {e['index']} ({e['file']}, {human_bytes(e.get('bytes'))}): "
                f"--keep {e['deleted'].split(' ', 1)[1]}")

    log = SegmentedCanLog(cset.file, max_bytes=policy.max_bytes, max_duration_s=policy.max_duration_s,
                          on_closed=closed, on_opened=opened, on_stopped=cset.finish)
    log.set = cset
    return log
