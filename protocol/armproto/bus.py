"""Bus selection, safe by construction.

Where vcan0 exists everything uses SocketCAN on it. Elsewhere the stack runs
on python-can's udp_multicast inside a private network namespace
(scripts/armhil-ns). udp_multicast sends through the default route, so this
module refuses to open it while any non-loopback interface is up: frames can
then only ever reach the namespace's loopback.
"""

from __future__ import annotations

import os
import select
import socket
import struct
import time

import can
from can.interfaces.udp_multicast import UdpMulticastBus

from . import config as _config
from . import pycan_wire
from .errors import ArmhilError
from .netguard import check_isolated

def socketcan_available(channel: str) -> bool:
    return channel in {name for _, name in socket.if_nameindex()}


def resolve(interface: str | None = None, channel: str | None = None) -> tuple[str, str]:
    """(interface, channel) from the arguments > ARMHIL_INTERFACE/ARMHIL_CHANNEL > configs/bus.toml."""
    cfg = _config.bus()
    interface = interface or os.environ.get("ARMHIL_INTERFACE") or cfg.get("interface", "auto")
    channel = channel or os.environ.get("ARMHIL_CHANNEL")
    if interface == "auto":
        if socketcan_available(cfg["socketcan_channel"]):
            interface = "socketcan"
        else:
            interface = "udp_multicast"
    if not channel:
        channel = cfg["socketcan_channel"] if interface == "socketcan" else cfg["udp_group"]
    if interface not in ("socketcan", "udp_multicast", "virtual"):
        raise ArmhilError(f"unsupported interface {interface!r} (use socketcan, udp_multicast or auto)")
    return interface, channel


def open_bus(interface: str | None = None, channel: str | None = None,
             allow_real_network: bool = False, **kwargs) -> can.BusABC:
    """Open the project's bus. Only the CLIs and test fixtures call this."""
    interface, channel = resolve(interface, channel)
    if interface == "udp_multicast":
        check_isolated(allow_real_network)
        kwargs.setdefault("port", int(_config.bus().get("udp_port", 43113)))
        kwargs.setdefault("hop_limit", 1)
        kwargs.setdefault("fd", False)
    try:
        if interface == "udp_multicast":
            bus = FastUdpMulticastBus(channel=channel, **kwargs)
        else:
            bus = can.Bus(interface=interface, channel=channel, **kwargs)
    except (can.CanError, OSError) as e:
        raise ArmhilError(f"cannot open {interface} bus on {channel}: {e}") from None
    if interface in ("udp_multicast", "socketcan"):
        enlarge_rx_buffer(bus)
    if interface == "udp_multicast":
        own_group_only(bus)
    if interface == "udp_multicast" and kwargs.get("can_filters"):
        attach_id_filter(bus, kwargs["can_filters"])
    return bus


def attach_id_filter(bus: can.BusABC, can_filters) -> bool:
    """On udp_multicast, also drop in the kernel what python-can's filters
    (applied in user space there) would drop: armproto.pycan_wire's BPF
    prefilter on the bus's socket. Only standard-id filters can be expressed;
    with any other the socket is left unfiltered. True if attached."""
    sock = getattr(getattr(bus, "_multicast", None), "_socket", None)
    if sock is None:
        return False
    pairs = []
    for f in can_filters:
        if f.get("extended", False):
            return False
        pairs.append((int(f["can_id"]), int(f["can_mask"])))
    pycan_wire.attach_filter(sock, pycan_wire.id_filter_program(pairs))
    return True


#: armproto.dbc.frames(): how long a reader that caught up lets frames gather (s).
GATHER_S = float(os.environ.get("ARMHIL_GATHER_US", "1000")) * 1e-6


class FastUdpMulticastBus(UdpMulticastBus):
    """python-can's udp_multicast bus (its sockets, send path, filters and
    shutdown), receiving without a select() when a datagram is already
    waiting and decoding through armproto.pycan_wire: the Message it returns
    is the one python-can's own _recv_internal builds from the same datagram
    (tests/protocol/test_pycan_wire.py), at about half the cost. Reads
    python-can 4.6's private _multicast fields (the version is pinned)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        mc = self._multicast
        self._sock = mc._socket
        self._ancillary = mc.received_ancillary_buffer_size
        self._fast_rx = bool(mc.timestamp_nanosecond)
        self.undecodable = 0

    def _recv_internal(self, timeout):
        if not self._fast_rx:
            return super()._recv_internal(timeout)
        sock = self._sock
        try:
            try:
                d, anc, _, _ = sock.recvmsg(self._multicast.max_buffer, self._ancillary,
                                            socket.MSG_DONTWAIT)
            except BlockingIOError:
                ready, _, _ = select.select([sock], [], [], timeout)
                if not ready:
                    return None, False
                d, anc, _, _ = sock.recvmsg(self._multicast.max_buffer, self._ancillary,
                                            socket.MSG_DONTWAIT)
        except BlockingIOError:
            return None, False
        except OSError as exc:
            raise can.CanOperationError(f"Failed to receive on IP/UDP socket: {exc}") from exc
        if len(anc) != 1 or anc[0][0] != socket.SOL_SOCKET or anc[0][1] != _SO_TIMESTAMPNS:
            raise can.CanOperationError("received control message type that was not requested")
        sec, nsec = _TIMESPEC.unpack(anc[0][2])
        if nsec >= 1e9:
            raise can.CanOperationError(f"Timestamp nanoseconds field was out of range: {nsec}")
        try:
            msg = pycan_wire.unpack_message(d, sec + nsec * 1.0e-9)
        except Exception as exception:
            raise can.CanOperationError("could not unpack received message") from exception
        if msg.is_fd and self.protocol is not can.CanProtocol.CAN_FD:
            return None, False
        return msg, False

    def recv_frames(self, timeout: float | None, limit: int = 1024,
                    gather_s: float = GATHER_S) -> list[tuple[int, bool, bytes]]:
        """The frames waiting (up to `limit`; waiting up to `timeout` for the
        first) as (arbitration_id, odd, data), `odd` meaning extended, remote,
        error or FD: what recv() would return as Messages, in order, without
        a timestamp or a Message each. A datagram python-can could not unpack
        is skipped and counted in `undecodable` (recv() raises for it). For
        armproto.dbc.frames(); ignores can_filters (the caller checks).

        When it had to wait, it lets `gather_s` pass after the first datagram
        before reading: a reader that keeps up would otherwise wake once per
        frame (a lockstep bus carries tens of thousands a second), and the
        wake-ups, not the frames, would be most of its work."""
        sock, size = self._sock, self._multicast.max_buffer
        out: list = []
        try:
            d = sock.recv(size, socket.MSG_DONTWAIT)
        except BlockingIOError:
            if not select.select([sock], [], [], timeout)[0]:
                return out
            if gather_s > 0:
                time.sleep(gather_s)
            try:
                d = sock.recv(size, socket.MSG_DONTWAIT)
            except BlockingIOError:
                return out
        except OSError as exc:
            raise can.CanOperationError(f"Failed to receive on IP/UDP socket: {exc}") from exc
        fd_ok = self.protocol is can.CanProtocol.CAN_FD
        unpack = pycan_wire.unpack
        while True:
            f = unpack(d)
            if f is not None:
                out.append(f)
            else:
                try:
                    m = pycan_wire.unpack_message(d, 0.0)
                except Exception:
                    self.undecodable += 1
                    m = None
                if m is not None and (fd_ok or not m.is_fd):
                    out.append((m.arbitration_id, m.is_extended_id or m.is_remote_frame
                                or m.is_error_frame or m.is_fd, bytes(m.data)))
            if len(out) >= limit:
                return out
            try:
                d = sock.recv(size, socket.MSG_DONTWAIT)
            except BlockingIOError:
                return out

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.protocol is not can.CanProtocol.CAN_FD and msg.is_fd:
            raise can.CanOperationError("cannot send FD message over bus with CAN FD disabled")
        self._multicast.send(pycan_wire.pack_message(msg), timeout)


_SO_TIMESTAMPNS = 35
_TIMESPEC = struct.Struct("@ll")


def enlarge_rx_buffer(bus: can.BusABC, size: int = 8 << 20):
    """A Python reader of a lockstep bus (tens of thousands of frames a
    second) falls behind for moments; a big socket buffer keeps it from losing
    frames meanwhile (SocketCAN's default holds ~200 frames). python-can does
    not expose its udp_multicast socket, hence the attribute walk; without a
    socket nothing happens."""
    sock = getattr(bus, "socket", None)                      # socketcan
    if not isinstance(sock, socket.socket):
        sock = getattr(getattr(bus, "_multicast", None), "_socket", None)  # udp_multicast
    if sock is None:
        return
    try:
        sock.setsockopt(socket.SOL_SOCKET, 33, size)  # SO_RCVBUFFORCE (needs CAP_NET_ADMIN)
    except OSError:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size)


#: Linux's IP_MULTICAST_ALL (socket.IP_MULTICAST_ALL where Python defines it).
IP_MULTICAST_ALL = getattr(socket, "IP_MULTICAST_ALL", 49)


def own_group_only(bus: can.BusABC) -> None:
    """python-can binds its udp_multicast socket to ("", port): with Linux's
    default IP_MULTICAST_ALL the socket then receives every group that any
    socket of this network namespace joined on that port, so two buses on
    different groups (two stacks, two rigs, two tests) would hear each
    other. Off, a socket gets only the groups it joined itself, as the
    firmware's does (can_udpmc.c). What the socket queued before the
    option was set (from bind and join to here, microseconds) may be another
    group's: it is dropped, as frames sent before the bus existed."""
    sock = getattr(getattr(bus, "_multicast", None), "_socket", None)
    if sock is not None and sock.family == socket.AF_INET:
        sock.setsockopt(socket.IPPROTO_IP, IP_MULTICAST_ALL, 0)
        while True:
            try:
                sock.recv(65536, socket.MSG_DONTWAIT)
            except (BlockingIOError, InterruptedError):
                break


def link_spec(interface: str, channel: str, port: int | None = None) -> str:
    """The firmware's --can argument for the same bus (udp_multicast: port
    default configs/bus.toml udp_port)."""
    if interface == "udp_multicast":
        return f"udp_multicast:{channel}:{int(port or _config.bus().get('udp_port', 43113))}"
    return f"{interface}:{channel}"
