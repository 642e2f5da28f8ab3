"""The trace tests' traced run, and reading armhil recordings and CAN logs
back independently of the tracer: Rerun's own RRD reader, python-can's
LogReader, cantools."""

from __future__ import annotations

import subprocess
import time
import warnings
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np

from armproto.dbc import NODE_MASK, db

# the traced run (traced_run below; tests/host/conftest.py shares one per session)
GOALS = ((1.2, 0.5, 1.4), (3.0, 1.0, 1.0), (0.5, -1.0, 1.8))   # the middle one is unreachable
GAIN = (1, "p", 2000.0)
#: The traced stack is paced at this real-time factor: at full lockstep speed
#: (~80 000 frames/s) a Python reader on a loaded machine falls behind for good
#: and its socket drops frames, which would be the machine's failure, not the
#: tracer's (the checks need every frame on both sockets).
TRACED_RTF = 2.0


@dataclass
class TracedRun:
    rrd: Path
    canlog: Path
    tracer: object
    counter: object
    node: int
    interface: str
    channel: str
    events: list


def rerun_bin() -> str:
    import rerun_cli
    return str(Path(rerun_cli.__file__).parent / "rerun")


def verify(rrd: Path):
    r = subprocess.run([rerun_bin(), "rrd", "verify", str(rrd)], capture_output=True, text=True,
                       env={"RERUN_APP_ONLY": "true", "PATH": "/usr/bin:/bin"}, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


def read_rrd(rrd: Path) -> dict[str, dict[str, list]]:
    """entity path -> column name -> values, temporal rows sorted by sim_time
    (static rows under the key 'static:' + column)."""
    from rerun.chunk import RrdReader

    rows: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    with warnings.catch_warnings():   # a gRPC sink's file has no footer; a full scan is fine here
        warnings.simplefilter("ignore")
        chunks = RrdReader(str(rrd)).stream().to_chunks()
    for chunk in chunks:
        rb = chunk.to_record_batch()
        for name in rb.schema.names:
            if name == "rerun.controls.RowId":
                continue
            key = ("static:" + name) if chunk.is_static else name
            rows[chunk.entity_path][key].extend(rb.column(name).to_pylist())
    out = {}
    for entity, cols in rows.items():
        if "sim_time" in cols:
            order = np.argsort(np.asarray([t for t in cols["sim_time"]], dtype="timedelta64[ns]")
                               .astype(np.int64), kind="stable")
            cols = {k: ([v[i] for i in order] if len(v) == len(order) else v) for k, v in cols.items()}
        out[entity] = dict(cols)
    return out


def blueprint_count(rrd: Path) -> int:
    from rerun.chunk import RrdReader
    return len(RrdReader(str(rrd)).blueprints())


def series(rec: dict, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time in ns, scalar values) of a Scalars entity."""
    cols = rec[entity]
    t = np.asarray(cols["sim_time"], dtype="timedelta64[ns]").astype(np.int64)
    v = np.asarray([x[0] for x in cols["Scalars:scalars"]], dtype=np.float64)
    return t, v


def log_frames(path: Path, node: int) -> list[can.Message]:
    """The node's frames in a CAN log (python-can's reader for the suffix)."""
    with can.LogReader(str(path)) as reader:
        return [m for m in reader if not m.is_error_frame and not m.is_extended_id
                and m.arbitration_id & NODE_MASK == node]


def decoded(frames: list[can.Message], message: str) -> list[dict]:
    """cantools' decoding (frame by frame) of the frames of one message."""
    m = db().get_message_by_name(message)
    return [m.decode(bytes(f.data), decode_choices=False) for f in frames
            if f.arbitration_id & ~NODE_MASK == m.frame_id]


class Counter(can.Listener):
    """Counts every frame by message name (an independent witness of the bus)."""

    def __init__(self, node: int):
        self.node, self.by_name = node, defaultdict(int)
        self.ids = {m.frame_id: m.name for m in db().messages}

    def on_message_received(self, msg):
        if not msg.is_extended_id and msg.arbitration_id & NODE_MASK == self.node:
            name = self.ids.get(msg.arbitration_id & ~NODE_MASK)
            if name:
                self.by_name[name] += 1


def traced_run(out: Path) -> TracedRun:
    """Firmware + plant in (paced) lockstep, GOALS sent one after the other
    and GAIN set; on two more buses the tracer (to out/run.rrd) and the
    independent witnesses, a CAN log (out/run.blf) and a Counter. The stack is
    stopped before the listeners close, so each has seen every frame."""
    from armhil.canlog import CanLog, Tap
    from armhil.client import send_goal, set_param
    from armhil.trace import Tracer
    from armproto.bus import open_bus

    from .bus import ANSWER_S, WAIT_S, channel_for_test
    from .stack import running_stack

    interface, channel = channel_for_test()
    node = 1
    tracer_bus = open_bus(interface, channel)
    witness_bus = open_bus(interface, channel)
    tracer = Tracer(out / "run.rrd", node=node)
    log, counter = CanLog(out / "run.blf"), Counter(node)
    taps = [Tap(tracer_bus, [tracer]), Tap(witness_bus, [log, counter])]
    events = []
    try:
        with running_stack(out, interface, channel, lockstep=True, rtf=TRACED_RTF) as (stack, bus):
            assert stack.node == node
            for k, xyz in enumerate(GOALS):
                w = send_goal(bus, node, xyz, goal_id=k + 1, wait=True, timeout_s=WAIT_S)
                events.append([e.status for e in w.events])
            a = set_param(bus, node, GAIN[0], GAIN[1], GAIN[2], timeout_s=ANSWER_S)
            assert a["result"] == "ok"
        time.sleep(1.0)               # the stack has stopped: every listener drains
    finally:
        for tap in taps:
            tap.close()
        tracer_bus.shutdown()
        witness_bus.shutdown()
    return TracedRun(out / "run.rrd", out / "run.blf", tracer, counter, node, interface, channel,
                     events)
