"""The protocol: dbc/arm.dbc loaded with cantools, plus the node-id rule.

Arbitration id = base id (as in the DBC) | node id (low 4 bits).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from functools import lru_cache

import can
import cantools

from . import ROOT, ArmhilError

DBC_PATH = ROOT / "dbc" / "arm.dbc"
NODE_MASK = 0x00F


@lru_cache(maxsize=1)
def db() -> cantools.database.can.Database:
    return cantools.database.load_file(str(DBC_PATH))


def frame_id(name: str, node: int) -> int:
    if not 0 <= node <= NODE_MASK:
        raise ArmhilError(f"node id must be 0..{NODE_MASK}, got {node}")
    return db().get_message_by_name(name).frame_id | node


def encode(name: str, node: int, **signals) -> can.Message:
    m = db().get_message_by_name(name)
    data = m.encode(signals, scaling=True, strict=True)
    return can.Message(arbitration_id=m.frame_id | node, data=data, is_extended_id=False)


def decode(msg: can.Message, node: int | None = None) -> tuple[str, dict] | None:
    """(message name, signals) for a frame of ours, or None for anything else.

    With `node`, frames of other nodes are ignored. Malformed frames (wrong
    length, extended id, RTR) are ignored too: the host only listens.
    """
    if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
        return None
    if node is not None and (msg.arbitration_id & NODE_MASK) != node:
        return None
    try:
        m = db().get_message_by_frame_id(msg.arbitration_id & ~NODE_MASK)
    except KeyError:
        return None
    if len(msg.data) != m.length:
        return None
    return m.name, m.decode(bytes(msg.data), decode_choices=False, scaling=True)


def frames(bus: can.BusABC, node: int | None, timeout_s: float,
           poll_s: float = 0.1) -> Iterator[tuple[str, dict]]:
    """The decoded frames of `node` (see decode) as they arrive, until
    timeout_s of wall time has passed."""
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        rx = bus.recv(timeout=min(poll_s, left))
        if rx is not None and (d := decode(rx, node)) is not None:
            yield d
