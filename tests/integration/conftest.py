from __future__ import annotations

import pytest

from armhil.bus import open_bus
from armhil.stack import Stack, enlarge_rx_buffer


@pytest.fixture
def lockstep_stack(bus_channel, tmp_path):
    """Firmware + plant in lockstep on a fresh group, and a host bus on it."""
    interface, channel = bus_channel
    stack = Stack(lockstep=True, interface=interface, channel=channel, log_dir=tmp_path)
    bus = open_bus(interface, channel)
    enlarge_rx_buffer(bus)
    try:
        stack.start(bus)
        yield stack, bus
    finally:
        stack.stop()
        bus.shutdown()
