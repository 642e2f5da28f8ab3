"""DBC signals decoded column-wise: many payloads of one message at once, with numpy.

The tracer sees tens of thousands of frames a second in lockstep; cantools
decodes one frame per call (microseconds each), which alone would take a core.
Here a message's payloads are stacked as little-endian 64-bit words and each
signal is shifted, masked, sign-extended and scaled for the whole batch. The
signal layout (start bit, length, sign, scale, offset) is read from the DBC
through cantools, so nothing about the wire format is repeated here;
tests/host/test_tracer_unit.py checks the result against cantools frame by frame.

Only what armhil's DBC uses is supported: little-endian signals in frames of
up to 8 bytes, without multiplexing (FW_COUNTERS is decoded by cantools).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from armproto import ArmhilError
from armproto.dbc import db


@dataclass(frozen=True)
class _Field:
    name: str
    shift: int
    mask: int
    sign_bit: int        # 0 for unsigned
    scale: float
    offset: float


@lru_cache(maxsize=None)
def _layout(message: str) -> tuple[int, tuple[_Field, ...]]:
    m = db().get_message_by_name(message)
    if m.length > 8 or m.is_multiplexed():
        raise ArmhilError(f"{message}: column decoding needs an unmultiplexed frame of <= 8 bytes")
    fields = []
    for s in m.signals:
        if s.byte_order != "little_endian":
            raise ArmhilError(f"{message}.{s.name}: column decoding needs little-endian signals")
        fields.append(_Field(s.name, s.start, (1 << s.length) - 1,
                             (1 << (s.length - 1)) if s.is_signed else 0,
                             float(s.scale), float(s.offset)))
    return m.length, tuple(fields)


def words(payloads: bytes | bytearray, length: int) -> np.ndarray:
    """Concatenated payloads of `length` bytes each as little-endian uint64 words."""
    n = len(payloads) // length
    raw = np.frombuffer(bytes(payloads), dtype=np.uint8, count=n * length).reshape(n, length)
    if length < 8:
        raw = np.hstack([raw, np.zeros((n, 8 - length), dtype=np.uint8)])
    return np.ascontiguousarray(raw).view("<u8").reshape(n)


def decode_columns(message: str, payloads: bytes | bytearray,
                   signals: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """Physical values (float64 arrays) of `signals` (default: all) of a
    message, from its payloads concatenated in arrival order."""
    length, fields = _layout(message)
    w = words(payloads, length)
    out = {}
    for f in fields:
        if signals is not None and f.name not in signals:
            continue
        raw = ((w >> np.uint64(f.shift)) & np.uint64(f.mask)).astype(np.int64)
        if f.sign_bit:
            raw = np.where(raw & f.sign_bit, raw - (f.mask + 1), raw)
        out[f.name] = raw * f.scale + f.offset
    return out


def raw_field(message: str, signal: str) -> tuple[int, int]:
    """(shift, mask) of an unsigned signal, for reading it from one frame in
    plain Python (the tick of every trace frame is read on arrival)."""
    for f in _layout(message)[1]:
        if f.name == signal:
            if f.sign_bit or f.scale != 1.0 or f.offset != 0.0:
                raise ArmhilError(f"{message}.{signal} is not a plain unsigned integer")
            return f.shift, f.mask
    raise ArmhilError(f"{message} has no signal {signal}")
