"""armproto.pycan_wire (the udp_multicast datagrams' fast path) against
python-can itself, on the same frames and datagrams (no bus):

- pack() gives python-can's pack_message bytes, byte for byte;
- unpack() reads exactly the datagrams python-can reads as a classical data
  frame, the same way, and hands everything else (None) to python-can --
  also for mutated, truncated and extended datagrams;
- unpack_message() builds python-can's Message.
The same against live buses and the kernel filter: test_pycan_wire_live.py."""

from __future__ import annotations

import random
import time

import can
import pytest
from can.interfaces.udp_multicast.utils import pack_message, unpack_message

from armproto import pycan_wire
from helpers.pycan import fields

pytestmark = pytest.mark.unit


def random_frames(n: int, seed: int) -> list[can.Message]:
    rng = random.Random(seed)
    out = []
    for k in range(n):
        ext = rng.random() < 0.3
        fid = rng.choice([0, 1, 0x7F, 0x80, 0xFF, 0x100, 0x7FF, rng.randrange(0x800)]) if not ext \
            else rng.choice([0, 0x7FF, 0x800, 0xFFFF, 0x10000, 0x1FFFFFFF, rng.randrange(1 << 29)])
        data = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 8)))
        ts = rng.choice([0.0, time.time(), rng.uniform(0, 1e9)])
        out.append(can.Message(timestamp=ts, arbitration_id=fid, is_extended_id=ext, data=data))
    return out


def odd_frames() -> list[can.Message]:
    """Frames pack()/unpack() leave to python-can."""
    return [can.Message(arbitration_id=0x21, is_extended_id=False, is_remote_frame=True, dlc=3),
            can.Message(arbitration_id=0x21, is_extended_id=False, is_fd=True, data=bytes(12)),
            can.Message(arbitration_id=0x21, is_extended_id=False, is_fd=True, bitrate_switch=True,
                        data=bytes(8)),
            can.Message(arbitration_id=0x21, is_extended_id=False, is_error_frame=True),
            can.Message(arbitration_id=0x21, is_extended_id=False, channel="can0", data=b"\x01"),
            can.Message(arbitration_id=0x21, is_extended_id=False, channel=3, data=b"\x01")]


def test_pack_is_python_cans_bytes():
    for m in random_frames(3000, 1):
        assert pycan_wire.pack(m.arbitration_id, m.data, m.is_extended_id, m.timestamp) == \
            pack_message(m)
        assert pycan_wire.pack_message(m) == pack_message(m)
    for m in odd_frames():
        assert pycan_wire.pack_message(m) == pack_message(m)


def test_pack_without_a_timestamp_is_python_cans_bytes_at_zero():
    """The plant's form: no timestamp, the prefix built once per id and length."""
    for m in random_frames(3000, 11):
        m.timestamp = 0.0
        for _ in range(2):                       # built, then from the cache
            assert pycan_wire.pack(m.arbitration_id, m.data, m.is_extended_id) == pack_message(m)


def test_unpacker_for_one_id_reads_what_unpack_reads():
    """unpacker_for(id, n): the same answer as unpack() on that id's frames
    (any timestamp), on other ids and lengths, and on mutated datagrams."""
    rng = random.Random(12)
    fast = pycan_wire.unpacker_for(0x21, 8)
    frames = random_frames(1500, 13) + [
        can.Message(timestamp=rng.choice([0.0, time.time()]), arbitration_id=0x21,
                    is_extended_id=False, data=bytes(rng.getrandbits(8) for _ in range(8)))
        for _ in range(1500)]
    hits = 0
    for m in frames:
        d = pack_message(m)
        assert fast(d) == pycan_wire.unpack(d)
        hits += fast(d) is not None and m.arbitration_id == 0x21 and not m.is_extended_id
        for _ in range(3):
            b = bytearray(d)
            b[rng.randrange(len(b))] = rng.getrandbits(8)
            assert fast(bytes(b)) == pycan_wire.unpack(bytes(b)), bytes(b).hex()
        assert fast(d[:-1]) == pycan_wire.unpack(d[:-1]) and fast(d + b"\0") == pycan_wire.unpack(d + b"\0")
    assert hits >= 1500


def test_unpack_reads_what_python_can_reads():
    for m in random_frames(3000, 2):
        d = pack_message(m)
        assert pycan_wire.unpack(d) == (m.arbitration_id, m.is_extended_id, bytes(m.data))
    for m in odd_frames():
        assert pycan_wire.unpack(pack_message(m)) is None      # python-can's turn


def test_unpack_never_accepts_what_python_can_rejects_or_reads_otherwise():
    rng = random.Random(3)
    base = [pack_message(m) for m in random_frames(300, 4)]
    tried = accepted = 0
    for d in base:
        for _ in range(30):
            b = bytearray(d)
            how = rng.random()
            if how < 0.6:
                for _ in range(rng.randint(1, 3)):
                    b[rng.randrange(len(b))] = rng.getrandbits(8)
            elif how < 0.8:
                b = b[:rng.randrange(len(b))]
            else:
                b += bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 4)))
            b = bytes(b)
            tried += 1
            got = pycan_wire.unpack(b)
            try:
                want = unpack_message(b, replace={"timestamp": 1.0}, check=True)
            except Exception:
                want = None
            if got is None:
                continue
            accepted += 1
            assert want is not None, b.hex()
            assert not (want.is_remote_frame or want.is_error_frame or want.is_fd) and \
                want.channel is None, b.hex()
            assert got == (want.arbitration_id, want.is_extended_id, bytes(want.data)), b.hex()
    assert tried == 9000 and accepted > 100            # the mutations did reach the fast path


def test_unpack_message_is_python_cans_message():
    ts = 1700000000.123456
    for m in random_frames(1000, 5) + odd_frames():
        d = pack_message(m)
        want = unpack_message(d, replace={"timestamp": ts}, check=True)
        got = pycan_wire.unpack_message(d, ts)
        assert fields(got) == fields(want) and got.timestamp == want.timestamp
    with pytest.raises(ValueError):
        unpack_message(b"\x81\xa3dlc\x09", replace={"timestamp": ts}, check=True)
    with pytest.raises(ValueError):                    # DLC 9 on a classical frame: refused too
        pycan_wire.unpack_message(b"\x81\xa3dlc\x09", ts)
