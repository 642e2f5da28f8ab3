"""Bus selection, safe by construction.

Where vcan0 exists everything uses SocketCAN on it. Elsewhere the stack runs
on python-can's udp_multicast inside a private network namespace
(scripts/armhil-ns). udp_multicast sends through the default route, so this
module refuses to open it while any non-loopback interface is up: frames can
then only ever reach the namespace's loopback.
"""

from __future__ import annotations

import os
import socket

import can

from . import config as _config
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
        bus = can.Bus(interface=interface, channel=channel, **kwargs)
    except (can.CanError, OSError) as e:
        raise ArmhilError(f"cannot open {interface} bus on {channel}: {e}") from None
    if interface in ("udp_multicast", "socketcan"):
        enlarge_rx_buffer(bus)
    return bus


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


def link_spec(interface: str, channel: str) -> str:
    """The firmware's --can argument for the same bus."""
    if interface == "udp_multicast":
        return f"udp_multicast:{channel}:{int(_config.bus().get('udp_port', 43113))}"
    return f"{interface}:{channel}"
