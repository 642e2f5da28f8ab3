"""The C codec for python-can's udp_multicast datagrams
(firmware/port/linux/pycan_msgpack.c) against python-can 4.x itself:
python-can's pack_message() is the oracle for the wire format and
Message(check=True) the oracle for validity."""

from __future__ import annotations

import ctypes
import random
import struct
import subprocess
import time

import can
import msgpack
import pytest
from can.interfaces.udp_multicast.utils import pack_message, unpack_message

from helpers.link import (FLAG_ERROR, FLAG_EXTENDED, FLAG_FD, FLAG_REMOTE, PROBE_ASAN, FwCanFrame,
                          flags_of)

pytestmark = pytest.mark.unit

# fw_pycan_result_t (pycan_msgpack.h)
OK, E_TRUNCATED, E_NOT_MAP, E_KEY, E_TYPE, E_MISSING, E_RANGE, E_FLAGS, E_TRAILING, \
    E_FORMAT, E_NOSPACE = 0, -2, -3, -4, -5, -6, -7, -8, -9, -10, -11

KEYS = ("timestamp", "arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame",
        "channel", "dlc", "data", "is_fd", "bitrate_switch", "error_state_indicator")


def decode(codec, blob: bytes):
    """(rc, frame) with frame as (id, flags, len, data) on success."""
    f = FwCanFrame()
    rc = codec.fw_pycan_decode(blob, len(blob), ctypes.byref(f))
    if rc != OK:
        return rc, None
    n = 0 if f.flags & FLAG_REMOTE else f.len
    return rc, (f.id, f.flags, f.len, bytes(f.data[:n]))


def encode(codec, can_id: int, flags: int, data: bytes, length: int | None = None,
           timestamp: float = 0.0, cap: int = 256):
    f = FwCanFrame(id=can_id, flags=flags, len=len(data) if length is None else length)
    for i, b in enumerate(data):
        f.data[i] = b
    out = ctypes.create_string_buffer(cap)
    rc = codec.fw_pycan_encode(ctypes.byref(f), timestamp, out, cap)
    return (rc, out.raw[:rc]) if rc > 0 else (rc, None)


def sample_messages() -> list[can.Message]:
    msgs = []
    for dlc in range(9):
        data = bytes(range(0x10, 0x10 + dlc))
        msgs.append(can.Message(arbitration_id=0x123, is_extended_id=False, data=data))
        msgs.append(can.Message(arbitration_id=0x1ABCDEF0 + dlc, is_extended_id=True, data=data))
        msgs.append(can.Message(arbitration_id=0x7FF, is_extended_id=False, is_remote_frame=True, dlc=dlc))
    for can_id in (0, 1, 0x7F, 0x80, 0xFF, 0x100, 0x7FF):
        msgs.append(can.Message(arbitration_id=can_id, is_extended_id=False, data=b"\xff" * 8))
    for can_id in (0, 0xFFFF, 0x10000, 0x1FFFFFFF):
        msgs.append(can.Message(arbitration_id=can_id, is_extended_id=True, data=b"\x00"))
    for n in (0, 1, 8, 12, 13, 16, 20, 24, 32, 48, 64):
        msgs.append(can.Message(arbitration_id=0x321, is_extended_id=False, is_fd=True,
                                data=bytes((7 * i) & 0xFF for i in range(n))))
    msgs.append(can.Message(arbitration_id=0x1FFFFFFF, is_fd=True, bitrate_switch=True,
                            error_state_indicator=True, data=b"\x01" * 64))
    msgs.append(can.Message(arbitration_id=0x4, is_extended_id=False, is_error_frame=True, data=b"\0" * 8))
    msgs.append(can.Message(arbitration_id=0x20, is_extended_id=True, is_error_frame=True, is_fd=True,
                            data=b""))
    # channel and timestamp as python-can's own buses fill them in
    msgs.append(can.Message(arbitration_id=0x10, is_extended_id=False, data=b"ab", channel="vcan0",
                            timestamp=time.time()))
    msgs.append(can.Message(arbitration_id=0x10, is_extended_id=False, data=b"ab", channel=3,
                            timestamp=12345.678))
    msgs.append(can.Message(arbitration_id=0x10, is_extended_id=False, data=b"ab",
                            channel="x" * 300))
    return msgs


def as_tuple(msg: can.Message):
    return (msg.arbitration_id, flags_of(msg), msg.dlc, bytes(msg.data))


@pytest.mark.parametrize("msg", sample_messages(), ids=lambda m: repr(as_tuple(m))[:60])
def test_decodes_what_python_can_packs(codec, msg):
    rc, frame = decode(codec, pack_message(msg))
    assert rc == OK, codec.fw_pycan_strerror(rc)
    assert frame == as_tuple(msg)


@pytest.mark.parametrize("msg", sample_messages(), ids=lambda m: repr(as_tuple(m))[:60])
def test_encodes_what_python_can_unpacks(codec, msg):
    ts = 1700000000.123456
    rc, blob = encode(codec, msg.arbitration_id, flags_of(msg), bytes(msg.data),
                      length=msg.dlc, timestamp=ts)
    assert rc > 0, codec.fw_pycan_strerror(rc)
    back = unpack_message(blob, check=True)
    # The firmware frame carries neither BRS/ESI nor a channel: sent as false/nil.
    expect = can.Message(timestamp=ts, arbitration_id=msg.arbitration_id,
                         is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame,
                         is_error_frame=msg.is_error_frame, dlc=msg.dlc, data=msg.data,
                         is_fd=msg.is_fd, channel=None)
    assert back.equals(expect, timestamp_delta=None, check_channel=True, check_direction=False)
    assert back.timestamp == ts
    assert type(back.timestamp) is float
    # Same bytes as python-can's own encoder for the same message.
    assert blob == pack_message(expect)


@pytest.mark.parametrize("can_id,flags,data,length,why", [
    (0x800, 0, b"", None, E_RANGE),                       # standard id >= 2^11
    (0x20000000, FLAG_EXTENDED, b"", None, E_RANGE),      # extended id >= 2^29
    (0x1, 0, bytes(9), None, E_RANGE),                    # classic len 9
    (0x1, FLAG_FD, bytes(64), 65, E_RANGE),               # FD len 65
    (0x1, FLAG_REMOTE, b"", 9, E_RANGE),                  # RTR dlc 9
    (0x1, FLAG_REMOTE | FLAG_FD, b"", 0, E_FLAGS),
    (0x1, FLAG_REMOTE | FLAG_ERROR, b"", 0, E_FLAGS),
    (0x1, 0x10, b"", None, E_FLAGS),                      # unknown flag bit
])
def test_encoder_refuses_what_python_can_would_reject(codec, can_id, flags, data, length, why):
    assert encode(codec, can_id, flags, data, length)[0] == why


def test_encoder_checks_timestamp_and_space(codec):
    for ts in (float("nan"), float("inf"), -1.0):
        assert encode(codec, 1, 0, b"", timestamp=ts)[0] < 0
    rc, blob = encode(codec, 0x1FFFFFFF, FLAG_EXTENDED | FLAG_FD, bytes(64))
    assert rc == len(blob) > 0
    assert encode(codec, 0x1FFFFFFF, FLAG_EXTENDED | FLAG_FD, bytes(64), cap=rc)[0] == rc
    assert encode(codec, 0x1FFFFFFF, FLAG_EXTENDED | FLAG_FD, bytes(64), cap=rc - 1)[0] == E_NOSPACE


# ---------------------------------------------------------------- rejects

def good_dict(**over):
    d = dict(timestamp=0.0, arbitration_id=0x123, is_extended_id=False, is_remote_frame=False,
             is_error_frame=False, channel=None, dlc=2, data=b"\x01\x02", is_fd=False,
             bitrate_switch=False, error_state_indicator=False)
    d.update(over)
    return {k: v for k, v in d.items() if v is not DROP}


DROP = object()


def packd(d) -> bytes:
    return msgpack.packb(d, use_bin_type=True)


@pytest.mark.parametrize("over,why", [
    (dict(dlc=3), E_RANGE),                                     # data length != dlc
    (dict(dlc=9, data=bytes(9)), E_RANGE),                      # classic > 8
    (dict(dlc=65, data=bytes(65), is_fd=True), E_RANGE),        # FD > 64
    (dict(arbitration_id=0x800), E_RANGE),
    (dict(arbitration_id=0x20000000, is_extended_id=True), E_RANGE),
    (dict(arbitration_id=-1), E_RANGE),
    (dict(dlc=-1), E_RANGE),
    (dict(arbitration_id=2**64 - 1), E_RANGE),
    (dict(is_remote_frame=True, is_fd=True), E_FLAGS),
    (dict(is_remote_frame=True, is_error_frame=True), E_FLAGS),
    (dict(bitrate_switch=True), E_FLAGS),                       # BRS on a classic frame
    (dict(error_state_indicator=True), E_FLAGS),
    (dict(arbitration_id="0x123"), E_TYPE),
    (dict(arbitration_id=1.0), E_TYPE),
    (dict(dlc=2.0), E_TYPE),
    (dict(data="\x01\x02"), E_TYPE),                            # str, not bin
    (dict(data=[1, 2]), E_TYPE),
    (dict(is_fd=1), E_TYPE),
    (dict(is_extended_id=None), E_TYPE),
    (dict(timestamp="now"), E_TYPE),
    (dict(channel=["can0"]), E_TYPE),
    (dict(channel={"a": 1}), E_TYPE),
    (dict(channel=msgpack.ExtType(5, b"x")), E_TYPE),
    (dict(arbitration_id=DROP), E_MISSING),
    (dict(is_extended_id=DROP), E_MISSING),
    (dict(dlc=DROP), E_MISSING),
    (dict(data=DROP), E_MISSING),
])
def test_rejects_invalid_fields(codec, over, why):
    blob = packd(good_dict(**over))
    assert decode(codec, blob)[0] == why


def test_accepts_tolerated_variants(codec):
    base = (0x123, 0, 2, b"\x01\x02")
    variants = [
        good_dict(channel="can0"), good_dict(channel=7), good_dict(channel=-7),
        good_dict(channel=b"raw"), good_dict(channel=1.5), good_dict(channel=True),
        good_dict(timestamp=5), good_dict(timestamp=-3), good_dict(timestamp=float("nan")),
        good_dict(some_future_key=[1, {"x": [2, 3]}], other=None),
        {k: v for k, v in reversed(list(good_dict().items()))},            # any key order
        good_dict(timestamp=DROP, channel=DROP, is_remote_frame=DROP, is_error_frame=DROP,
                  is_fd=DROP, bitrate_switch=DROP, error_state_indicator=DROP),
    ]
    for d in variants:
        assert decode(codec, packd(d)) == (OK, base), d
    assert decode(codec, packd(good_dict(data=None, dlc=0))) == (OK, (0x123, 0, 0, b""))
    # RTR: python-can discards the data of a remote frame, so does the codec.
    assert decode(codec, packd(good_dict(is_remote_frame=True, dlc=8, data=b"\x01")))[1] == \
        (0x123, FLAG_REMOTE, 8, b"")
    # float32 timestamp and int of every msgpack width for the ints.
    blob = packd(good_dict())
    f32 = blob.replace(b"\xa9timestamp\xcb" + struct.pack(">d", 0.0), b"\xa9timestamp\xca" + struct.pack(">f", 1.5))
    assert f32 != blob and decode(codec, f32) == (OK, base)
    for enc in (b"\xcd\x01\x23", b"\xce\x00\x00\x01\x23", b"\xcf" + (0x123).to_bytes(8, "big"),
                b"\xd1\x01\x23", b"\xd2\x00\x00\x01\x23", b"\xd3" + (0x123).to_bytes(8, "big")):
        v = blob.replace(b"\xaearbitration_id\xcd\x01\x23", b"\xaearbitration_id" + enc)
        assert decode(codec, v) == (OK, base), enc.hex()
    for enc in (b"\xcc\x02", b"\xd0\x02", b"\xcd\x00\x02", b"\xd3" + (2).to_bytes(8, "big")):
        v = blob.replace(b"\xa3dlc\x02", b"\xa3dlc" + enc)
        assert v != blob and decode(codec, v) == (OK, base), enc.hex()
    # map16/map32 headers and str8/bin16 forms
    m16 = b"\xde\x00\x0b" + blob[1:]
    m32 = b"\xdf\x00\x00\x00\x0b" + blob[1:]
    b16 = blob.replace(b"\xa4data\xc4\x02", b"\xa4data\xc5\x00\x02")
    s8 = blob.replace(b"\xa3dlc", b"\xd9\x03dlc")
    for v in (m16, m32, b16, s8):
        assert decode(codec, v) == (OK, base), v.hex()


def test_rejects_malformed_structure(codec):
    blob = packd(good_dict())
    assert decode(codec, b"") == (E_TRUNCATED, None)
    for n in range(len(blob)):                                     # every truncation
        assert decode(codec, blob[:n])[0] in (E_TRUNCATED, E_MISSING), n
    assert decode(codec, blob + b"\x00")[0] == E_TRAILING
    assert decode(codec, blob + blob)[0] == E_TRAILING
    assert decode(codec, packd([1, 2, 3]))[0] == E_NOT_MAP
    assert decode(codec, packd(5))[0] == E_NOT_MAP
    assert decode(codec, b"\xc1")[0] == E_FORMAT
    assert decode(codec, b"\x81\xa1x\xc1")[0] == E_FORMAT
    # duplicate key (python's dict would silently keep the last one)
    dup = b"\x8c" + blob[1:] + b"\xa3dlc\x02"
    assert decode(codec, dup)[0] == E_KEY
    # non-str keys
    assert decode(codec, packd({1: 2, **good_dict()}))[0] == E_KEY
    assert decode(codec, packd({b"dlc": 2, **good_dict()}))[0] == E_KEY
    # counts far larger than the datagram
    assert decode(codec, b"\xdf\xff\xff\xff\xff" + blob[1:])[0] == E_TRUNCATED
    assert decode(codec, packd(good_dict()).replace(b"\xc4\x02", b"\xc6\xff\xff\xff\xff"))[0] == E_TRUNCATED
    assert decode(codec, packd(good_dict(x=None)).replace(b"\xa1x\xc0", b"\xa1x\xdd\xff\xff\xff\xff"))[0] \
        == E_TRUNCATED
    # invalid UTF-8 (msgpack-python refuses it) in a key and in channel
    assert decode(codec, b"\x81\xa2\xc3\x28\xc0")[0] == E_FORMAT
    assert decode(codec, packd(good_dict(channel="ab")).replace(b"\xa2ab", b"\xa2\xed\xa0"))[0] == E_FORMAT
    # nesting in unknown keys: up to the limit skipped, deeper refused
    deep_ok = good_dict(x=[[[[[[[1]]]]]]])
    assert decode(codec, packd(deep_ok))[0] == OK
    deep_bad = good_dict(x=[[[[[[[[[[1]]]]]]]]]])
    assert decode(codec, packd(deep_bad))[0] == E_FORMAT
    assert decode(codec, b"\x81\xa1x" + b"\x91" * 100000)[0] in (E_FORMAT, E_TRUNCATED)
    # nested map keys must be str or bin (msgpack-python's strict_map_key)
    assert decode(codec, packd(good_dict(x={1: 2})))[0] == E_KEY


# ------------------------------------------------ differential fuzz smoke

def python_can_view(blob: bytes):
    """What a python-can receiver makes of a datagram, restricted to the
    subset the C codec must accept: None when it is rejected or outside it."""
    try:
        pairs = msgpack.unpackb(blob, raw=False, object_pairs_hook=list)
    except Exception:
        return "reject"
    if not isinstance(pairs, list) or any(not isinstance(p, tuple) for p in pairs):
        return "reject"
    keys = [k for k, _ in pairs]
    if any(not isinstance(k, str) for k in keys):
        return "reject"
    d = {k: v for k, v in pairs if k in KEYS}
    try:
        msg = can.Message(check=True, **{**d, "timestamp": 1.0})
    except Exception:
        return "reject"
    strict = (len(set(keys)) == len(keys) and set(keys) <= set(KEYS)
              and {"arbitration_id", "is_extended_id", "dlc", "data"} <= set(keys)
              and all(type(d[k]) is bool for k in KEYS if k in d and k.startswith(("is_", "bit", "err")))
              and all(type(d[k]) is int for k in ("arbitration_id", "dlc"))
              and (d["data"] is None or type(d["data"]) is bytes)
              and type(d.get("timestamp", 0.0)) in (int, float)
              and type(d.get("channel")) in (type(None), bool, int, float, str, bytes))
    return (as_tuple(msg), strict)


def mutants(seed: int, count: int):
    rnd = random.Random(seed)
    seeds = [pack_message(m) for m in sample_messages()]
    for _ in range(count):
        b = bytearray(rnd.choice(seeds))
        for _ in range(rnd.randint(1, 4)):
            op = rnd.random()
            i = rnd.randrange(len(b)) if b else 0
            if op < 0.5 and b:
                b[i] = rnd.randrange(256)
            elif op < 0.7 and b:
                b[i] ^= 1 << rnd.randrange(8)
            elif op < 0.85:
                del b[i:i + rnd.randint(1, 4)]
            else:
                b[i:i] = bytes(rnd.randrange(256) for _ in range(rnd.randint(1, 3)))
        yield bytes(b)


def test_differential_against_python_can(codec):
    """Random mutations of real python-can datagrams: whatever the C codec
    accepts, python-can accepts as the same frame (unknown keys dropped); what
    python-can accepts in the strict subset, the C codec accepts."""
    accepted = rejected = 0
    for blob in mutants(seed=2, count=20000):
        rc, frame = decode(codec, blob)
        view = python_can_view(blob)
        if rc == OK:
            accepted += 1
            assert view != "reject", blob.hex()
            assert frame == view[0], blob.hex()
        else:
            rejected += 1
            assert view == "reject" or not view[1], (rc, blob.hex())
    assert accepted > 500 and rejected > 500, (accepted, rejected)


def test_decoder_under_asan_ubsan(port_builds):
    """The same mutants plus hostile inputs through an ASan/UBSan build, each
    decoded from an exact-size heap buffer: any over-read aborts the probe."""
    lines = [b.hex() or "-" for b in mutants(seed=3, count=20000)]
    rnd = random.Random(4)
    lines += [bytes(rnd.randrange(256) for _ in range(rnd.randint(0, 40))).hex() or "-"
              for _ in range(5000)]
    for head in (b"\x81\xa1x", b"\x8b", b"\xdf\x7f\xff\xff\xff", b"\x81\xa7channel"):
        for tail in (b"\xdb\xff\xff\xff\xff", b"\xc6\xff\xff\xff", b"\xcf\x01", b"\xd3", b"\xde\xff",
                     b"\x91" * 20, b"\xd9", b"\xa5abc", b"\xf4\x90"):
            lines.append((head + tail).hex())
    r = subprocess.run([str(PROBE_ASAN), "decode"], input="\n".join(lines) + "\n",
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    out = r.stdout.splitlines()
    assert len(out) == len(lines)
    assert all(o.startswith(("frame ", "reject ")) for o in out)


# ---------------------------------------------------- property: round trip

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@st.composite
def valid_frames(draw):
    ext = draw(st.booleans())
    kind = draw(st.sampled_from(["data", "remote", "fd", "error"]))
    can_id = draw(st.integers(0, (1 << 29) - 1 if ext else (1 << 11) - 1))
    flags = FLAG_EXTENDED if ext else 0
    if kind == "remote":
        return can_id, flags | FLAG_REMOTE, b"", draw(st.integers(0, 8))
    if kind == "fd":
        return can_id, flags | FLAG_FD, draw(st.binary(max_size=64)), None
    if kind == "error":
        flags |= FLAG_ERROR | (draw(st.sampled_from([0, FLAG_FD])))
    return can_id, flags, draw(st.binary(max_size=8)), None


@settings(max_examples=400, deadline=None)
@given(frame=valid_frames(), ts=st.floats(0, 4e9, allow_nan=False))
def test_round_trip_property(codec, frame, ts):
    can_id, flags, data, length = frame
    rc, blob = encode(codec, can_id, flags, data, length, timestamp=ts)
    assert rc > 0
    n = len(data) if length is None else length
    assert decode(codec, blob) == (OK, (can_id, flags, n, data))
    msg = unpack_message(blob, check=True)
    assert as_tuple(msg) == (can_id, flags, n, data) and msg.timestamp == ts
    assert decode(codec, pack_message(msg)) == (OK, (can_id, flags, n, data))
