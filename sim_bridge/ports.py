"""How the plant's loop reaches the bus: frames as (id, odd, payload) tuples.

`open_port(bus, keep)` gives
  - `UdpPort` on python-can's udp_multicast bus: python-can's own socket
    (bound, joined, TTL and loop set by python-can), spoken directly, with a
    kernel BPF filter (armproto.pycan_wire) that keeps only the (id, mask)
    pairs in `keep` (and anything it cannot read). Why: python-can's
    per-frame path (select, recvmsg and its timestamp, a msgpack dict,
    can.Message with checks) was a third of the plant's time, and every
    process gets every frame of the bus. armproto.pycan_wire packs and
    unpacks python-can's exact bytes (tests/protocol/test_pycan_wire.py),
    falling back to python-can's unpack_message for anything unusual;
  - `BusPort` on any other bus (SocketCAN, the fault-injecting wrapper):
    python-can's bus.send/bus.recv.
A frame is (arbitration id, odd, payload), odd being true for anything but a
plain standard data frame; undecodable datagrams are counted and come back
as (-1, True, b""). close() removes the filter (the bus is the caller's).
"""

from __future__ import annotations

import select
import socket
import struct

import can
from can.interfaces.udp_multicast import UdpMulticastBus
from can.interfaces.udp_multicast.utils import unpack_message as _pycan_unpack

from armproto import pycan_wire

Frame = tuple[int, bool, bytes]


class BusPort:
    """Frames through python-can's bus.send/bus.recv: any interface."""

    def __init__(self, bus) -> None:
        self.bus = bus
        self.undecodable = 0

    def send(self, fid: int, data: bytes) -> None:
        self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))

    def recv(self, timeout_s: float) -> Frame | None:
        msg = self.bus.recv(timeout=timeout_s)
        if msg is None:
            return None
        return (msg.arbitration_id, msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame,
                msg.data)

    def close(self) -> None:
        pass


#: UdpPort.recv blocks in the kernel for at most this long per call
#: (SO_RCVTIMEO): a caller that waits longer calls again (and sees its stop
#: flag in between).
BLOCK_S = 0.1
_TIMEVAL = struct.Struct("@ll")


class UdpPort:
    """python-can's udp_multicast socket, spoken directly, filtered in the kernel.

    A receive that may wait BLOCK_S or more is one blocking recv() with a
    kernel timeout (SO_RCVTIMEO = BLOCK_S) instead of a non-blocking recv that
    fails, a select() and a second recv(): in lockstep the answer is usually
    not there yet when the plant asks, and those two extra system calls (and
    a BlockingIOError raised and caught) were most of its waiting's cost.
    Shorter waits (real time: up to the tick's deadline) keep the select()."""

    def __init__(self, bus: UdpMulticastBus, keep: list[tuple[int, int]],
                 expect: tuple[int, int] | None = None) -> None:
        mc = bus._multicast
        self.sock: socket.socket = mc._socket
        self.dest = mc._send_destination
        self.max_buffer = mc.max_buffer
        self.undecodable = 0
        pycan_wire.attach_filter(self.sock, pycan_wire.id_filter_program(keep))
        #: the frame this port mostly receives (id, length), read the short way
        self._unpack = pycan_wire.unpacker_for(*expect) if expect else pycan_wire.unpack
        self._was_timeout = self.sock.gettimeout()
        self.sock.settimeout(None)                     # blocking; the kernel times out
        self._set_rcvtimeo(BLOCK_S)

    def _set_rcvtimeo(self, seconds: float) -> None:
        us = int(round(seconds * 1e6))
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO,
                             _TIMEVAL.pack(us // 1000000, us % 1000000))

    def send(self, fid: int, data: bytes) -> None:
        try:
            self.sock.sendto(pycan_wire.pack(fid, data), self.dest)
        except OSError as e:
            raise can.CanOperationError(f"failed to send via socket: {e}") from e

    def recv(self, timeout_s: float, _dontwait=socket.MSG_DONTWAIT) -> Frame | None:
        sock = self.sock
        try:
            if timeout_s >= BLOCK_S:
                d = sock.recv(self.max_buffer)             # waits up to BLOCK_S in the kernel
            else:
                d = sock.recv(self.max_buffer, _dontwait)
        except BlockingIOError:
            if timeout_s >= BLOCK_S or timeout_s <= 0 or not select.select((sock,), (), (), timeout_s)[0]:
                return None
            try:
                d = sock.recv(self.max_buffer, _dontwait)
            except BlockingIOError:
                return None
        f = self._unpack(d)
        if f is not None:
            return f
        try:
            m = _pycan_unpack(d, check=True)
        except Exception:  # python-can would raise CanOperationError: count it, carry on
            self.undecodable += 1
            return (-1, True, b"")
        return (m.arbitration_id, m.is_extended_id or m.is_remote_frame or m.is_error_frame
                or m.is_fd, m.data)

    def close(self) -> None:
        pycan_wire.detach_filter(self.sock)
        try:
            self._set_rcvtimeo(0.0)
            self.sock.settimeout(self._was_timeout)
        except OSError:
            pass


def open_port(bus, keep: list[tuple[int, int]],
              expect: tuple[int, int] | None = None) -> BusPort | UdpPort:
    """The fast port where the bus is python-can's udp_multicast, else BusPort
    (whose bus filters, if any, are the caller's). expect: the (id, length)
    of the frame it will mostly receive (read the short way)."""
    if isinstance(bus, UdpMulticastBus):
        return UdpPort(bus, keep, expect)
    return BusPort(bus)
