"""armproto.pycan_wire and armproto.bus.FastUdpMulticastBus against
python-can itself, on the same frames and datagrams:

- pack() gives python-can's pack_message bytes, byte for byte;
- unpack() reads exactly the datagrams python-can reads as a classical data
  frame, the same way, and hands everything else (None) to python-can --
  also for mutated, truncated and extended datagrams;
- unpack_message() builds python-can's Message;
- on a live udp_multicast bus, FastUdpMulticastBus.recv() and
  armproto.dbc.frames() see what a stock python-can bus sees;
- the BPF prefilter drops only python-can-layout frames of other ids, and
  keeps everything it cannot read.
The live tests need the private namespace (make test)."""

from __future__ import annotations

import os
import random
import socket
import time

import can
import pytest
from can.interfaces.udp_multicast import UdpMulticastBus
from can.interfaces.udp_multicast.utils import pack_message, unpack_message

from armproto import dbc as protocol
from armproto import pycan_wire
from armproto.bus import FastUdpMulticastBus, open_bus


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


def fields(m: can.Message):
    return (m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.is_error_frame, m.channel,
            m.dlc, bytes(m.data), m.is_fd, m.bitrate_switch, m.error_state_indicator, m.is_rx)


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


# ---- the kernel filter and live buses ------------------------------------------

@pytest.fixture
def group_port():
    if os.environ.get("ARMHIL_NETNS") != "1":
        pytest.skip("udp_multicast tests run inside scripts/armhil-ns (make test)")
    return f"239.75.{random.randint(0, 255)}.{random.randint(1, 254)}", random.randint(20000, 40000)


def stock_bus(group, port):
    return UdpMulticastBus(channel=group, port=port, hop_limit=1, fd=True)


def raw_sender(group, port):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
    return s, (group, port)


def drain(bus, timeout=0.3):
    got = []
    while True:
        try:
            m = bus.recv(timeout)
        except can.CanOperationError:
            got.append("undecodable")
            continue
        if m is None:
            return got
        got.append(m)


STREAM_IDS = [0x21, 0x121, 0x31, 0x22, 0x7A1, 0xA1]


def stream() -> list[bytes]:
    """Datagrams: frames with ids of every int format, extended, remote, FD, garbage."""
    out = [pack_message(can.Message(arbitration_id=i, is_extended_id=False, data=bytes([k, 1, 2])))
           for k, i in enumerate(STREAM_IDS)]
    out += [pack_message(can.Message(arbitration_id=0x21, is_extended_id=True, data=b"\x05")),
            pack_message(can.Message(arbitration_id=0x1234567, is_extended_id=True, data=b"")),
            pack_message(can.Message(arbitration_id=0x31, is_extended_id=False, is_remote_frame=True,
                                     dlc=2)),
            pack_message(can.Message(arbitration_id=0x21, is_extended_id=False, is_fd=True,
                                     data=bytes(12))),
            pack_message(can.Message(arbitration_id=0x22, is_extended_id=False, channel="x",
                                     data=b"\x09")),
            b"\x00garbage", b"\x8b", b"",
            pack_message(can.Message(arbitration_id=0x21, is_extended_id=False, data=b"\x07"))]
    return out


def test_fast_bus_and_frames_see_what_python_can_sees(group_port):
    group, port = group_port
    stock, fast = stock_bus(group, port), open_bus("udp_multicast", group, port=port, fd=True,
                                                   allow_real_network=True)
    assert isinstance(fast, FastUdpMulticastBus)
    tx, dest = raw_sender(group, port)
    try:
        for d in stream():
            tx.sendto(d, dest)
        want, got = drain(stock), drain(fast)
        assert len(want) == len(stream())                  # garbage too (python-can raises)
        assert [w if w == "undecodable" else fields(w) for w in want] == \
            [g if g == "undecodable" else fields(g) for g in got]
        for w, g in zip(want, got):
            if w != "undecodable":
                assert abs(w.timestamp - g.timestamp) < 1.0
        # frames(): the decoded frames of one node, as bus.recv + decode gives them
        tiny = protocol.db().get_message_by_name("TORQUE_SETPOINT")
        frames_in = [protocol.encode("TORQUE_SETPOINT", 1, TQ_TICK=k, TQ_BRAKE=0, TQ_TAU0=k,
                                     TQ_TAU1=-1.5, TQ_TAU2=0.1) for k in range(50)]
        frames_in.insert(10, can.Message(arbitration_id=tiny.frame_id | 2, data=bytes(8),
                                         is_extended_id=False))     # another node
        for m in frames_in:
            tx.sendto(pack_message(m), dest)
        tx.sendto(b"\x00garbage", dest)
        time.sleep(0.1)
        want = [d for m in drain(stock) if m != "undecodable" and (d := protocol.decode(m, 1))]
        got = list(protocol.frames(fast, 1, 0.5))
        assert got == want and len(got) == 50
        assert fast.undecodable == 1
    finally:
        tx.close()
        stock.shutdown()
        fast.shutdown()


def test_bpf_filter_drops_only_python_can_frames_of_other_ids(group_port):
    group, port = group_port
    rx, ref = stock_bus(group, port), stock_bus(group, port)
    tx, dest = raw_sender(group, port)
    try:
        prog = pycan_wire.id_filter_program([(0x21, 0x7FF), (0x120, 0x7F0)])
        pycan_wire.attach_filter(rx._multicast._socket, prog)
        for d in stream():
            tx.sendto(d, dest)
        kept, everything = drain(rx), drain(ref)

        def dropped(m):
            """python-can's layout up to the id (every frame it sent, whatever
            comes after: remote, FD, a channel) and a standard id no filter matches."""
            return (m != "undecodable" and not m.is_extended_id and m.arbitration_id != 0x21
                    and (m.arbitration_id & 0x7F0) != 0x120)

        assert [fields(m) if m != "undecodable" else m for m in kept] == \
            [fields(m) if m != "undecodable" else m for m in everything if not dropped(m)]
        # 0x31, 0x22, 0x7A1, 0xA1, the remote 0x31 and the 0x22 with a channel
        assert sum(map(dropped, everything)) == 6
        assert sum(m == "undecodable" for m in kept) == 3  # garbage always gets through
    finally:
        tx.close()
        rx.shutdown()
        ref.shutdown()


def test_bpf_filter_drops_a_source_port(group_port):
    group, port = group_port
    rx, other = stock_bus(group, port), stock_bus(group, port)
    a, dest = raw_sender(group, port)
    b, _ = raw_sender(group, port)
    a.bind(("", 0))
    try:
        own = a.getsockname()[1]
        pycan_wire.attach_filter(rx._multicast._socket, pycan_wire.id_filter_program([(0, 0)], own))
        a.sendto(b"\x00from a", dest)
        b.sendto(b"\x00from b", dest)
        assert drain(rx) == ["undecodable"]                # b's only
        assert drain(other) == ["undecodable", "undecodable"]
    finally:
        a.close()
        b.close()
        rx.shutdown()
        other.shutdown()


def test_open_bus_puts_can_filters_into_the_kernel(group_port):
    group, port = group_port
    bus = open_bus("udp_multicast", group, port=port, allow_real_network=True,
                   can_filters=[{"can_id": 0x21, "can_mask": 0x7FF, "extended": False}])
    plain = open_bus("udp_multicast", group, port=port, allow_real_network=True)
    try:
        so_get_filter = pycan_wire.SO_ATTACH_FILTER     # getsockopt: the program's length
        n = len(pycan_wire.id_filter_program([(0x21, 0x7FF)]))
        assert len(bus._multicast._socket.getsockopt(socket.SOL_SOCKET, so_get_filter, 1024)) == n
        assert len(plain._multicast._socket.getsockopt(socket.SOL_SOCKET, so_get_filter, 1024)) == 0
    finally:
        bus.shutdown()
        plain.shutdown()


def test_answer_filters_drop_every_stream_in_the_kernel_and_nothing_else(group_port):
    """armproto.dbc.answer_filters on open_bus: of one frame of every DBC
    message for every node, the socket itself (python-can's user-space filter
    bypassed) holds exactly the non-stream ones; the stream set is the DBC's
    cycle times (< STREAM_CYCLE_MS), not a list."""
    group, port = group_port
    rx = open_bus("udp_multicast", group, port=port, allow_real_network=True,
                  can_filters=list(protocol.answer_filters()))
    tx = stock_bus(group, port)
    streams = {m.name for m in protocol.db().messages
               if 0 < (m.cycle_time or 0) < protocol.STREAM_CYCLE_MS}
    assert streams == {"ENCODER_FEEDBACK", "TORQUE_SETPOINT", "SETPOINT_TRACE", "PLANT_EE"}
    try:
        sent = []
        for m in protocol.db().messages:
            for node in (0, 1, protocol.NODE_MASK):
                fid = m.frame_id | node
                tx.send(can.Message(arbitration_id=fid, is_extended_id=False, data=bytes(m.length)))
                sent.append((fid, m.name))
        sock = rx._multicast._socket
        sock.settimeout(0.3)
        got = []
        try:
            while True:
                got.append(pycan_wire.unpack(sock.recv(4096))[0])
        except (socket.timeout, BlockingIOError):
            pass
        assert got == [fid for fid, name in sent if name not in streams]
    finally:
        tx.shutdown()
        rx.shutdown()
