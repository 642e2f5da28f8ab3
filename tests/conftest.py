"""Shared fixtures. `make test` runs pytest inside scripts/armhil-ns, so the
udp_multicast buses opened here stay in a private network namespace."""

from __future__ import annotations

import ctypes
import os
import random
from pathlib import Path

import pytest

# the CI skip policy (tests/skip_policy.py)
pytest_plugins = ["skip_policy"]

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "build"


@pytest.fixture(scope="session")
def libfwcore():
    path = BUILD / "libfwcore.so"
    if not path.exists():
        pytest.fail(f"{path} missing: run the tests through `make test`")
    return ctypes.CDLL(str(path))


@pytest.fixture(scope="session")
def fwcore_lib():
    """The core library as armhil.fwcore loads it; `make test` builds it first."""
    if not (BUILD / "libfwcore.so").exists():
        pytest.fail("build/libfwcore.so missing: run the tests through `make test`")
    from armhil import fwcore

    return fwcore.lib()


@pytest.fixture
def bus_channel():
    """A fresh multicast group per test, so tests cannot hear each other."""
    if os.environ.get("ARMHIL_NETNS") != "1" and not (Path("/sys/class/net/vcan0")).exists():
        pytest.fail("bus tests must run inside scripts/armhil-ns (use `make test`)")
    default = "socketcan" if Path("/sys/class/net/vcan0").exists() else "udp_multicast"
    if os.environ.get("ARMHIL_INTERFACE", default) == "udp_multicast":
        return "udp_multicast", f"239.74.{random.randint(0, 255)}.{random.randint(1, 254)}"
    return "socketcan", "vcan0"


@pytest.fixture
def make_stack(bus_channel, tmp_path):
    """A factory of firmware + plant stacks, each on a fresh multicast group
    (or vcan0), with a host bus on it; everything is stopped afterwards."""
    from armproto.bus import open_bus
    from armhil.launch import Stack

    made = []

    def make(**kw):
        interface, channel = bus_channel
        if made and interface == "udp_multicast":
            channel = f"239.74.{random.randint(0, 255)}.{random.randint(1, 254)}"
        stack = Stack(interface=interface, channel=channel, log_dir=tmp_path, **kw)
        bus = open_bus(stack.interface, stack.channel)
        made.append((stack, bus))
        stack.start(bus)
        return stack, bus

    yield make
    for stack, bus in made:
        stack.stop()
        bus.shutdown()


@pytest.fixture
def lockstep_stack(make_stack):
    """Firmware + plant in lockstep on a fresh group, and a host bus on it."""
    return make_stack(lockstep=True)
