"""The image's UART (python-can's slcan) joined to the stack's bus: each
frame of the bus this node's firmware reads goes to the image, each frame of
the image to the bus."""

from __future__ import annotations

import socket
import threading
from typing import Callable

from . import UNDECODABLE_LINE, M4Error


def parse_can_spec(spec: str) -> tuple[str, str, int | None]:
    """armfw's --can SPEC: ("udp_multicast", group, port) or ("socketcan", ifname, None)."""
    kind, _, rest = spec.partition(":")
    if kind == "udp_multicast" and rest:
        group, _, port = rest.partition(":")
        try:
            return kind, group, int(port) if port else None
        except ValueError:
            raise M4Error(f"--can {spec}: bad port") from None
    if kind == "socketcan" and rest:
        return kind, rest, None
    raise M4Error(f"--can {spec}: expected udp_multicast:GROUP[:PORT] or socketcan:IFNAME")


class Bridge:
    """Joins the image's SLCAN link (a python-can slcan bus) to the project's
    bus so that the image's core sees exactly the frames armfw's core sees.

    Why a loop of its own and not can.bridge: python-can's udp_multicast hands
    a bus its own datagrams back, and armfw drops its own in the kernel; armfw
    also filters in the kernel to the frames its core reads
    (fw_ctrl_rx_filter: this node's ids and the e-stop of node 0) and lets
    anything the filter cannot read through; and it counts an undecodable
    datagram. So, on udp_multicast: the bus is armproto.bus.open_bus (the
    isolation guard, python-can's sockets), with armproto.pycan_wire's kernel
    filter for the same pairs that also drops our own datagrams by their
    source port, and no user-space filter; frames go out through a socket of
    our own bound to 127.0.0.1 (its port is that source port), as armfw's
    do. A datagram python-can cannot decode becomes UNDECODABLE_LINE; an
    error frame of this node too (SLCAN has no error frames; the core counts
    both alike), another node's goes as a data frame (the core ignores other
    nodes' frames whatever their flags). On socketcan the kernel does all of
    it (no own frames, CAN_RAW_FILTER)."""

    def __init__(self, slcan_bus, spec: str, node: int, allow_real_network: bool = False) -> None:
        from armproto import bus as abus
        from armproto.dbc import NODE_MASK, db

        self.slcan = slcan_bus
        self.node = node
        self.node_mask = NODE_MASK
        estop = db().get_message_by_name("ESTOP").frame_id
        pairs = [(node & NODE_MASK, NODE_MASK), (estop, 0x7FF)]
        self.kind, channel, port = parse_can_spec(spec)
        self.tx: socket.socket | None = None
        self.stop_event = threading.Event()
        self.error: BaseException | None = None
        self.to_image = self.to_bus = self.undecodable = 0
        if self.kind == "udp_multicast":
            from armproto import pycan_wire

            kw = {"port": port} if port is not None else {}
            self.bus = abus.open_bus("udp_multicast", channel, allow_real_network, fd=True, **kw)
            mc = self.bus._multicast                     # python-can 4.6 (pinned)
            self.dest = mc._send_destination
            self.tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
            self.tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            self.tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF,
                               socket.inet_aton("127.0.0.1"))
            self.tx.bind(("127.0.0.1", 0))
            pycan_wire.attach_filter(mc._socket, pycan_wire.id_filter_program(
                pairs, drop_src_port=self.tx.getsockname()[1]))
            self._pack = pycan_wire.pack_message
        else:
            filters = [{"can_id": i, "can_mask": m} for i, m in pairs]
            self.bus = abus.open_bus("socketcan", channel, can_filters=filters)
        self.threads = [threading.Thread(target=self._guard, args=(f,), daemon=True)
                        for f in (self._bus_to_image, self._image_to_bus)]

    def start(self) -> "Bridge":
        for t in self.threads:
            t.start()
        return self

    def _guard(self, fn: Callable[[], None]) -> None:
        try:
            fn()
        except BaseException as e:          # noqa: BLE001 - reported by the launcher
            if not self.stop_event.is_set():
                self.error = e
                self.stop_event.set()

    def _ours(self, fid: int) -> bool:
        return (fid & self.node_mask) == (self.node & self.node_mask) or fid == 0

    def _bus_to_image(self) -> None:
        import can

        while not self.stop_event.is_set():
            try:
                msg = self.bus.recv(0.1)
            except can.CanOperationError:
                self.undecodable += 1
                self.slcan.serialPortOrig.write(UNDECODABLE_LINE)
                continue
            if msg is None:
                continue
            if msg.is_error_frame and self._ours(msg.arbitration_id):
                self.undecodable += 1
                self.slcan.serialPortOrig.write(UNDECODABLE_LINE)
                continue
            self.slcan.send(msg)
            self.to_image += 1

    def _image_to_bus(self) -> None:
        while not self.stop_event.is_set():
            msg = self.slcan.recv(0.1)
            if msg is None:
                continue
            if self.tx is not None:
                self.tx.sendto(self._pack(msg), self.dest)
            else:
                self.bus.send(msg)
            self.to_bus += 1

    def stop(self) -> None:
        self.stop_event.set()
        for t in self.threads:
            if t.is_alive():
                t.join(timeout=2.0)
        self.bus.shutdown()
        if self.tx is not None:
            self.tx.close()
