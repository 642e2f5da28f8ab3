"""armproto.codec's precomputed codecs against cantools, on the same frames:
decode gives cantools' values (and types, and key order), encode cantools'
bytes, for every message of the DBC it covers; what it does not cover stays
with cantools; armproto.dbc.decode gives cantools' answer either way."""

from __future__ import annotations

import random

import can
import pytest

from armproto import codec
from armproto import dbc as protocol

pytestmark = pytest.mark.unit

DB = protocol.db()
COVERED = [m for m in DB.messages if codec.for_message(m.name) is not None]


def raw_range(sig):
    lo = -(1 << (sig.length - 1)) if sig.is_signed else 0
    hi = (1 << (sig.length - 1)) - 1 if sig.is_signed else (1 << sig.length) - 1
    return lo, hi


def random_payloads(msg, n, seed):
    rng = random.Random(seed)
    out = [bytes(msg.length), b"\xff" * msg.length]
    out += [bytes(rng.getrandbits(8) for _ in range(msg.length)) for _ in range(n)]
    return out


def test_it_covers_the_hot_frames_and_leaves_the_multiplexed_one():
    names = {m.name for m in COVERED}
    assert {"ENCODER_FEEDBACK", "TORQUE_SETPOINT", "SETPOINT_TRACE", "PLANT_EE",
            "PLANT_STATUS"} <= names
    assert codec.for_message("FW_COUNTERS") is None       # multiplexed: cantools


@pytest.mark.parametrize("msg", COVERED, ids=lambda m: m.name)
def test_decode_equals_cantools(msg):
    fast = codec.for_message(msg.name)
    for data in random_payloads(msg, 2000, msg.frame_id):
        want = msg.decode(data, decode_choices=False, scaling=True)
        got = fast.decode(data)
        assert list(got) == list(want)                    # same keys, same order
        for k in want:
            assert got[k] == want[k] and type(got[k]) is type(want[k]), (msg.name, k, data.hex())
        assert fast.decode(bytearray(data)) == want       # what can.Message.data holds


@pytest.mark.parametrize("msg", COVERED, ids=lambda m: m.name)
def test_encode_equals_cantools_byte_for_byte(msg):
    fast = codec.for_message(msg.name)
    rng = random.Random(msg.frame_id + 1)
    for k in range(2000):
        values = {}
        for sig in msg.signals:
            lo, hi = raw_range(sig)
            pick = rng.random()
            raw = lo if pick < 0.05 else hi if pick < 0.1 else rng.randint(lo, hi)
            phys = raw * sig.scale + sig.offset
            if k % 3 == 0 and sig.scale != 1:            # off-grid values: cantools' rounding
                phys += rng.uniform(-0.5, 0.5) * sig.scale
                phys = min(max(phys, lo * sig.scale + sig.offset), hi * sig.scale + sig.offset)
            values[sig.name] = phys
        assert fast.encode(values) == msg.encode(values, scaling=True, strict=False), values


@pytest.mark.parametrize("msg", COVERED, ids=lambda m: m.name)
def test_encode_refuses_what_cantools_refuses(msg):
    fast = codec.for_message(msg.name)
    base = {s.name: s.offset for s in msg.signals}
    for sig in msg.signals:
        lo, hi = raw_range(sig)
        for raw in (lo - 1, hi + 1):
            values = dict(base, **{sig.name: raw * sig.scale + sig.offset})
            with pytest.raises(OverflowError):
                msg.encode(values, scaling=True, strict=False)
            with pytest.raises(OverflowError):
                fast.encode(values)


@pytest.mark.parametrize("msg", DB.messages, ids=lambda m: m.name)
def test_armproto_decode_gives_cantools_answer(msg):
    for data in random_payloads(msg, 200, msg.frame_id + 2):
        if msg.is_multiplexed():
            data = bytes([data[0] % 4]) + data[1:]        # a page the DBC defines
        frame = can.Message(arbitration_id=msg.frame_id | 3, data=data, is_extended_id=False)
        assert protocol.decode(frame, 3) == (msg.name, msg.decode(data, decode_choices=False,
                                                                  scaling=True))
        assert protocol.decode(frame, 4) is None          # another node's
        short = can.Message(arbitration_id=msg.frame_id | 3, data=data[:-1], is_extended_id=False)
        assert protocol.decode(short, 3) is None          # wrong length
        ext = can.Message(arbitration_id=msg.frame_id | 3, data=data, is_extended_id=True)
        assert protocol.decode(ext, 3) is None


@pytest.mark.parametrize("msg", COVERED, ids=lambda m: m.name)
def test_positional_pack_and_unpack_equal_cantools(msg):
    """pack(*values) / unpack(data), the plant's per-tick forms: the same bytes
    and values as cantools, in signal order."""
    fast = codec.for_message(msg.name)
    names = [s.name for s in msg.signals]
    for data in random_payloads(msg, 1000, msg.frame_id + 7):
        want = msg.decode(data, decode_choices=False, scaling=True)
        got = fast.unpack(data)
        assert list(got) == [want[n] for n in names]
        assert [type(v) for v in got] == [type(want[n]) for n in names]
        assert fast.pack(*got) == msg.encode(want, scaling=True, strict=False)
    for sig in msg.signals:
        lo, hi = raw_range(sig)
        values = [s.offset for s in msg.signals]
        values[names.index(sig.name)] = (hi + 1) * sig.scale + sig.offset
        with pytest.raises(OverflowError):
            fast.pack(*values)
