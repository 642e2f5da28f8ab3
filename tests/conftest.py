"""Shared fixtures. `make test` runs pytest inside scripts/armhil-ns, so the
udp_multicast buses opened here stay in a private network namespace."""

from __future__ import annotations

import ctypes
import os
import random
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "build"


@pytest.fixture(scope="session")
def libfwcore():
    path = BUILD / "libfwcore.so"
    if not path.exists():
        pytest.fail(f"{path} missing: run the tests through `make test`")
    return ctypes.CDLL(str(path))


@pytest.fixture
def bus_channel():
    """A fresh multicast group per test, so tests cannot hear each other."""
    if os.environ.get("ARMHIL_NETNS") != "1" and not (Path("/sys/class/net/vcan0")).exists():
        pytest.fail("bus tests must run inside scripts/armhil-ns (use `make test`)")
    if os.environ.get("ARMHIL_INTERFACE", "udp_multicast") == "udp_multicast":
        return "udp_multicast", f"239.74.{random.randint(0, 255)}.{random.randint(1, 254)}"
    return "socketcan", "vcan0"
