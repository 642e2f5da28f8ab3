"""The isolation guard: python-can's udp_multicast sends through the default
route, i.e. onto a real network. It may only run where loopback is the only
interface up (the private namespace of scripts/armhil-ns), unless a user says
otherwise (--allow-real-network, ARMHIL_ALLOW_REAL_NETWORK=1).

The firmware's own guard is firmware/port/linux/netguard.c (same rule).
"""

from __future__ import annotations

import fcntl
import os
import socket
import struct

from .errors import ArmhilError

IFF_UP = 0x1
IFF_LOOPBACK = 0x8
SIOCGIFFLAGS = 0x8913


def _if_flags(sock: socket.socket, name: str) -> int:
    req = struct.pack("16sh22x", name.encode()[:15], 0)
    return struct.unpack("16sh22x", fcntl.ioctl(sock.fileno(), SIOCGIFFLAGS, req))[1]


def interfaces_up_not_loopback() -> list[str]:
    """Names of this network namespace's interfaces that are up and not loopback.

    Asks the kernel (if_nameindex + SIOCGIFFLAGS), not /sys/class/net: sysfs
    shows the namespace it was mounted in, which inside `unshare --net` is the
    host's.
    """
    found = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for _, name in socket.if_nameindex():
            try:
                flags = _if_flags(sock, name)
            except OSError:
                continue
            if flags & IFF_UP and not flags & IFF_LOOPBACK:
                found.append(name)
    return sorted(found)


def allow_real_network_from_env() -> bool:
    return os.environ.get("ARMHIL_ALLOW_REAL_NETWORK", "") == "1"


def check_isolated(allow_real_network: bool = False) -> None:
    """Raise unless udp_multicast traffic can only reach loopback."""
    if allow_real_network or allow_real_network_from_env():
        return
    up = interfaces_up_not_loopback()
    if up:
        raise ArmhilError(
            "refusing udp_multicast: non-loopback interface(s) up ("
            + ", ".join(up)
            + "); run inside the armhil namespace (scripts/armhil-ns run -- ...) "
            "or pass --allow-real-network"
        )
