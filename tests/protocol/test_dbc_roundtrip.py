"""The generated C codec (cantools generate_c_source, in build/libfwcore.so)
and cantools in Python pack the same signal values into the same bytes, and
each decodes the other's bytes back to the same values."""

from __future__ import annotations

import ctypes
import random
import re

import cantools
import pytest

from helpers import ROOT

pytestmark = pytest.mark.unit

BUILD = ROOT / "build"

CTYPE = {"uint8_t": ctypes.c_uint8, "int8_t": ctypes.c_int8, "uint16_t": ctypes.c_uint16,
         "int16_t": ctypes.c_int16, "uint32_t": ctypes.c_uint32, "int32_t": ctypes.c_int32,
         "uint64_t": ctypes.c_uint64, "int64_t": ctypes.c_int64}

DB = cantools.database.load_file(str(ROOT / "dbc" / "arm.dbc"))


def c_structs() -> dict[str, type]:
    """ctypes mirrors of the generated structs, read from build/gen/arm.h."""
    text = (BUILD / "gen" / "arm.h").read_text()
    out = {}
    for name, body in re.findall(r"struct arm_(\w+)_t \{(.*?)\};", text, re.S):
        fields = [(f, CTYPE[t]) for t, f in re.findall(r"^\s*(u?int\d+_t) (\w+);", body, re.M)]
        out[name] = type(name, (ctypes.Structure,), {"_fields_": fields})
    return out


STRUCTS = c_structs()


def snake(name: str) -> str:
    return name.lower()


def raw_range(sig):
    lo = -(1 << (sig.length - 1)) if sig.is_signed else 0
    hi = (1 << (sig.length - 1)) - 1 if sig.is_signed else (1 << sig.length) - 1
    return lo, hi


@pytest.mark.parametrize("msg", DB.messages, ids=lambda m: m.name)
def test_c_and_cantools_agree(libfwcore, msg):
    struct = STRUCTS[snake(msg.name)]
    pack = getattr(libfwcore, f"arm_{snake(msg.name)}_pack")
    unpack = getattr(libfwcore, f"arm_{snake(msg.name)}_unpack")
    rng = random.Random(msg.frame_id)
    mux = next((sig for sig in msg.signals if sig.is_multiplexer), None)
    for _ in range(500):
        raw = {}
        page = rng.choice(list(mux.choices or range(int(mux.maximum) + 1))) if mux else None
        for sig in msg.signals:
            if mux is not None and sig is not mux and page not in (sig.multiplexer_ids or []):
                continue          # a multiplexed signal of another page
            lo, hi = raw_range(sig)
            raw[sig.name] = page if sig is mux else rng.choice([lo, hi, 0, rng.randint(lo, hi)])
        py_bytes = msg.encode(raw, scaling=False, strict=False)
        s = struct(**{snake(k): v for k, v in raw.items()})
        buf = (ctypes.c_uint8 * msg.length)()
        assert pack(buf, ctypes.byref(s), ctypes.c_size_t(msg.length)) == msg.length
        assert bytes(buf) == py_bytes, raw
        back = struct()
        assert unpack(ctypes.byref(back), (ctypes.c_uint8 * msg.length)(*py_bytes),
                      ctypes.c_size_t(msg.length)) == 0
        assert {k: getattr(back, snake(k)) for k in raw} == raw
        assert msg.decode(bytes(buf), scaling=False, decode_choices=False) == raw


def test_resolution_meets_the_spec():
    """The wire's resolution: joint angle <= 2.5e-5 rad, torque <= 0.1 N*m over
    >= +-3000 N*m, goal <= 0.1 mm."""
    enc = DB.get_message_by_name("ENCODER_FEEDBACK")
    tq = DB.get_message_by_name("TORQUE_SETPOINT")
    goal = DB.get_message_by_name("CART_GOAL")
    for j in range(3):
        s = enc.get_signal_by_name(f"ENC_Q{j}")
        assert s.scale <= 2.5e-5 and s.minimum <= -3.1416 and s.maximum >= 3.1416
        t = tq.get_signal_by_name(f"TQ_TAU{j}")
        lo, hi = raw_range(t)
        assert t.scale <= 0.1 and lo * t.scale <= -3000 and hi * t.scale >= 3000
    for axis in "XYZ":
        assert goal.get_signal_by_name(f"GOAL_{axis}").scale <= 1e-4
