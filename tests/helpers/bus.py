"""A test's own bus, and reading a bus until something happens.

    group, port = fresh_group()            # 239.74.x.y and a port of 20000..60000
    interface, channel = channel_for_test()   # vcan0, or udp_multicast on a fresh group
    seen = pump(bus, node, lambda name, sig: name == "FW_STATUS")
    last(seen, "ENCODER_FEEDBACK")         # the signals of the last such frame

udp_multicast buses get only the groups they joined (armproto.bus), so a
fresh group keeps a test apart from every other; a port of its own as well
where a test binds raw sockets.
"""

from __future__ import annotations

import os
import random
from pathlib import Path

import pytest

from armproto.dbc import frames

#: A hang guard for waits on a bus (s of wall time), never a limit of what
#: is checked: simulated ticks decide that. A loaded machine is slow, not this slow.
WAIT_S = 120.0
#: How long the host library waits for one answer (its own default is 2 s,
#: the CLI's promise to a user; a test on a loaded machine waits longer).
ANSWER_S = 30.0


def fresh_group(prefix: str = "239.74") -> tuple[str, int]:
    """A multicast group under prefix and a port, at random."""
    return (f"{prefix}.{random.randint(0, 255)}.{random.randint(1, 254)}",
            random.randint(20000, 60000))


def has_vcan() -> bool:
    return Path("/sys/class/net/vcan0").exists()


def channel_for_test() -> tuple[str, str]:
    """(interface, channel) of a test's own bus: socketcan vcan0 where it
    exists, else udp_multicast on a fresh group; only inside scripts/armhil-ns."""
    if os.environ.get("ARMHIL_NETNS") != "1" and not has_vcan():
        pytest.fail("bus tests must run inside scripts/armhil-ns (use `make test`)")
    default = "socketcan" if has_vcan() else "udp_multicast"
    if os.environ.get("ARMHIL_INTERFACE", default) == "udp_multicast":
        return "udp_multicast", fresh_group()[0]
    return "socketcan", "vcan0"


def pump(bus, node: int, until, wall_s: float = WAIT_S) -> list[tuple[str, dict]]:
    """The node's decoded frames, (name, signals), as they arrive, until
    until(name, signals) is true: all of them, that one last."""
    seen = []
    for d in frames(bus, node, wall_s, poll_s=0.5):
        seen.append(d)
        if until(*d):
            return seen
    raise AssertionError(f"condition not met within {wall_s:g} s of wall time ({len(seen)} frames)")


def last(seen, name: str) -> dict:
    """The signals of the last `name` frame in seen."""
    return next(sig for n, sig in reversed(seen) if n == name)
