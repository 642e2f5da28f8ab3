"""Firmware and plant as processes (armhil.launch.Stack) on a test's own
bus, with a host bus on it, stopped however the test ends:

    with running_stack(tmp_path, lockstep=True) as (stack, bus):
        ...

The fixtures (tests/conftest.py: make_stack, lockstep_stack; module-scoped
ones where tests only read) are this. Tests that need only deterministic
lockstep physics use the rig (armrig.Rig) instead.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

from .bus import channel_for_test


@contextmanager
def running_stack(log_dir: str | Path, interface: str | None = None, channel: str | None = None,
                  **stack_kw):
    from armhil.launch import Stack
    from armproto.bus import open_bus

    if interface is None:
        interface, channel = channel_for_test()
    stack = Stack(interface=interface, channel=channel, log_dir=log_dir, **stack_kw)
    bus = open_bus(stack.interface, stack.channel)
    try:
        stack.start(bus)
        yield stack, bus
    finally:
        stack.stop()
        bus.shutdown()
