"""armproto.bus.FastUdpMulticastBus and armproto.pycan_wire's kernel filter
on live udp_multicast buses, against python-can's own bus on the same
datagrams (inside the private namespace, make test):

- FastUdpMulticastBus.recv() and armproto.dbc.frames() see what a stock
  python-can bus sees;
- the BPF prefilter drops only python-can-layout frames of other ids, and
  keeps everything it cannot read; open_bus puts can_filters into the kernel.
The codec itself against python-can: test_pycan_wire.py."""

from __future__ import annotations

import socket
import time

import can
import pytest
from can.interfaces.udp_multicast import UdpMulticastBus
from can.interfaces.udp_multicast.utils import pack_message

from armproto import dbc as protocol
from armproto import pycan_wire
from armproto.bus import FastUdpMulticastBus, open_bus
from helpers.bus import channel_for_test, fresh_group
from helpers.pycan import fields

pytestmark = pytest.mark.stack


@pytest.fixture
def group_port():
    channel_for_test()                           # fails outside scripts/armhil-ns
    return fresh_group("239.75")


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


def test_a_bus_hears_only_its_own_group_even_what_was_queued_before_it_was_told(group_port):
    """Two groups on one port: open_bus's bus gets only its own group's frames
    (IP_MULTICAST_ALL off), and what the socket had queued from the other
    group before the option was set is dropped (armproto.bus.own_group_only).
    Reproduced without a race: a stock bus joins the group, a datagram to
    another group on the same port is queued on it, then own_group_only."""
    from armproto.bus import own_group_only

    group, port = group_port
    other = fresh_group("239.76")[0]
    listener_of_other = stock_bus(other, port)          # someone has joined the other group
    tx, _ = raw_sender(group, port)
    mine = stock_bus(group, port)
    late = open_bus("udp_multicast", group, port=port, fd=True, allow_real_network=True)
    try:
        foreign = pack_message(can.Message(arbitration_id=0x11, is_extended_id=False, data=b"\x63"))
        tx.sendto(foreign, (other, port))
        time.sleep(0.05)
        own_group_only(mine)                             # it had queued the other group's frame
        assert drain(mine) == [] and drain(late) == []
        tx.sendto(pack_message(can.Message(arbitration_id=0x21, is_extended_id=False, data=b"\x01")),
                  (group, port))
        assert [m.arbitration_id for m in drain(mine)] == [0x21]
        assert [m.arbitration_id for m in drain(late)] == [0x21]
    finally:
        for b in (listener_of_other, mine, late):
            b.shutdown()
        tx.close()
