"""Precomputed codecs for the DBC's plain messages: the hot path of every frame.

Why not cantools per frame: at lockstep speed every process handles tens of
thousands of frames a second, and cantools' general path (bitstruct formats
for both byte orders, a dict merge, a conversion call per signal) costs
1.5-2.5 us a frame. A message whose signals are all little-endian integers
without multiplexing is one integer read as little-endian bytes, each signal
a shift and a mask, so its decoder is generated here once, from the signals
cantools loaded from dbc/arm.dbc (positions, widths, signedness, scale and
offset are read from the library, never restated), as straight-line Python
code. The encoder is generated the same way: per signal the arithmetic of
cantools' numeric_scaled_to_raw for its conversion (the same operations in
the same order, so the same rounding), the range check, a mask and a shift.
`pack(*values)` / `unpack(data)` are the same codec with the values
positional, in the DBC's signal order (the plant's per-tick frames: no dict
built or read).

Equivalence (tests/protocol/test_codec.py, on random and edge values of every
message): decode(data) equals cantools' Message.decode(data,
decode_choices=False, scaling=True) (what armproto.dbc.decode asks for:
codes, not value-table names) value for value, type for type and in
the same key order; encode(values) equals Message.encode(values,
scaling=True, strict=False) byte for byte, and raises OverflowError where
cantools does (a raw value outside the signal's width). Messages with
anything else (multiplexing, big-endian or float signals, containers) get no
codec here (`for_message` returns None) and stay with cantools.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import cantools

from . import dbc as _dbc


class FrameCodec:
    """Decoder and encoder of one message (see the module docstring)."""

    def __init__(self, message: cantools.database.can.Message) -> None:
        self.name: str = message.name
        self.frame_id: int = message.frame_id
        self.length: int = message.length
        self.signal_names: tuple[str, ...] = tuple(s.name for s in message.signals)
        self.decode: Callable[[bytes], dict] = _make_decoder(message)
        #: unpack(data) -> the values as a tuple, in signal order
        self.unpack: Callable[[bytes], tuple] = _make_decoder(message, as_tuple=True)
        #: pack(v0, v1, ...) -> payload, the values in signal order
        self.pack: Callable[..., bytes] = _make_encoder(message)
        #: encode(values) -> payload: `values` by signal name (numbers in
        #: physical units; value-table names are not taken here), as cantools
        #: encodes it with scaling=True, strict=False. OverflowError for a raw
        #: value that does not fit its signal.
        self.encode: Callable[[dict], bytes] = _make_encoder(message, from_dict=True)


_PLAIN = ("IdentityConversion", "LinearIntegerConversion", "LinearConversion")


def _numeric(conversion):
    """The conversion cantools applies with decode_choices=False: a signal
    with a value table (NamedSignalConversion) delegates to its numeric one."""
    if type(conversion).__name__ == "NamedSignalConversion":
        return conversion._conversion
    return conversion


def _supported(message) -> bool:
    if message.is_container or message.is_multiplexed() or message.length > 64:
        return False
    for s in message.signals:
        conv = _numeric(s.conversion)
        if (s.byte_order != "little_endian" or conv.is_float or s.multiplexer_ids
                or s.is_multiplexer or type(conv).__name__ not in _PLAIN):
            return False
    return True


def _make_decoder(message, as_tuple: bool = False) -> Callable[[bytes], dict]:
    """Straight-line code: one int.from_bytes, then per signal a shift, a
    mask, a sign extension and cantools' raw_to_scaled (raw * scale + offset;
    the raw value itself for an identity conversion)."""
    env: dict = {"_from_bytes": int.from_bytes}
    lines = ["def decode(data):", "    w = _from_bytes(data, 'little')"]
    items = []
    for k, s in enumerate(message.signals):
        mask = (1 << s.length) - 1
        expr = f"(w >> {s.start}) & {mask:#x}" if s.start else f"w & {mask:#x}"
        lines.append(f"    v{k} = {expr}")
        if s.is_signed:
            sign = 1 << (s.length - 1)
            lines.append(f"    v{k} = (v{k} ^ {sign:#x}) - {sign:#x}")
        conv = _numeric(s.conversion)
        value = f"v{k}"
        if type(conv).__name__ != "IdentityConversion":
            env[f"_s{k}"], env[f"_o{k}"] = conv.scale, conv.offset
            value = f"v{k} * _s{k} + _o{k}"
        items.append(value if as_tuple else f"{s.name!r}: {value}")
    lines.append("    return (" + ", ".join(items) + ",)" if as_tuple
                 else "    return {" + ", ".join(items) + "}")
    exec(compile("\n".join(lines), f"<armproto.codec {message.name}>", "exec"), env)
    return env["decode"]


def _make_encoder(message, from_dict: bool = False) -> Callable[..., bytes]:
    """Straight-line code: per signal cantools' numeric_scaled_to_raw for its
    conversion, written out (Identity: round(v); LinearInteger: the exact
    divmod path; Linear: round((v - offset) / scale)), the range check with
    cantools' OverflowError, then mask, shift and or; one int.to_bytes."""
    env: dict = {"_round": round, "_divmod": divmod}
    args = [f"v{k}" for k in range(len(message.signals))]
    if from_dict:
        lines = ["def encode(values):"]
        lines += [f"    v{k} = values[{s.name!r}]" for k, s in enumerate(message.signals)]
    else:
        lines = [f"def pack({', '.join(args)}):"]
    lines.append("    w = 0")
    for k, s in enumerate(message.signals):
        conv = _numeric(s.conversion)
        kind = type(conv).__name__
        if kind == "IdentityConversion":
            lines.append(f"    r = _round(v{k})")
        elif kind == "LinearIntegerConversion":
            env[f"_s{k}"], env[f"_o{k}"] = conv.scale, conv.offset
            lines += [f"    r = v{k} - _o{k}",
                      f"    q, rem = _divmod(r, _s{k})",
                      "    if rem == 0:",
                      "        r = q",
                      "    else:",
                      f"        r /= _s{k}",
                      "    r = _round(r)"]
        else:
            env[f"_s{k}"], env[f"_o{k}"] = conv.scale, conv.offset
            lines.append(f"    r = _round((v{k} - _o{k}) / _s{k})")
        if s.is_signed:
            lo, hi = -(1 << (s.length - 1)), (1 << (s.length - 1))
            lines += [f"    if not {lo} <= r < {hi}:",
                      "        raise OverflowError(f'Signed integer value {r} out of range.')",
                      f"    r &= {(1 << s.length) - 1:#x}"]
        else:
            lines += [f"    if not 0 <= r < {1 << s.length}:",
                      "        raise OverflowError(f'Unsigned integer value {r} out of range.')"]
        lines.append(f"    w |= r << {s.start}" if s.start else "    w |= r")
    lines.append(f"    return w.to_bytes({message.length}, 'little')")
    exec(compile("\n".join(lines), f"<armproto.codec {message.name} encode>", "exec"), env)
    return env["encode" if from_dict else "pack"]


@lru_cache(maxsize=None)
def for_message(name: str) -> FrameCodec | None:
    """The codec of a message by name; None where cantools must do it."""
    m = _dbc.db().get_message_by_name(name)
    return FrameCodec(m) if _supported(m) else None


@lru_cache(maxsize=1)
def by_base_id() -> dict[int, tuple[str, int, FrameCodec | None]]:
    """Base id -> (name, length, codec or None) for every message of the DBC."""
    return {m.frame_id: (m.name, m.length, for_message(m.name)) for m in _dbc.db().messages}
