"""armhil.launch.Stack.start (make run's stack) waits for each part in turn:
the plant built and on the bus (its --ready-fd), the firmware ready, the
firmware answering; each for startup_timeout_s of configs/bus.toml or what
the caller gives. A part that does not come up is a clear error that says
what was seen, and nothing is left running."""

from __future__ import annotations

import pytest

from armhil.launch import Stack
from armproto import ArmhilError
from armproto.bus import open_bus
from helpers.bus import channel_for_test

pytestmark = pytest.mark.stack


@pytest.fixture
def stack_and_bus(tmp_path):
    made = []

    def make(**kw):
        interface, channel = channel_for_test()
        stack = Stack(lockstep=True, interface=interface, channel=channel, log_dir=tmp_path, **kw)
        bus = open_bus(stack.interface, stack.channel)
        made.append((stack, bus))
        return stack, bus

    yield make
    for stack, bus in made:
        stack.stop()
        bus.shutdown()


def _nothing_left(stack):
    return [name for name, child in stack.children.items() if child.alive()]


def test_a_plant_slower_than_the_timeout_is_named(stack_and_bus):
    stack, bus = stack_and_bus()
    with pytest.raises(ArmhilError, match=r"the plant did not say it was ready within 0.01 s"):
        stack.start(bus, timeout_s=0.01)
    assert _nothing_left(stack) == []


def test_a_firmware_that_never_answers_says_nothing_was_heard(stack_and_bus):
    # The firmware listens as node 2 (its last --node wins): node 1's status never comes.
    stack, bus = stack_and_bus(firmware_extra=["--node", "2"])
    with pytest.raises(ArmhilError) as e:
        stack.start(bus, timeout_s=3)
    msg = str(e.value)
    assert "the firmware did not come up within 3 s" in msg
    assert "no FW_STATUS from node 1" in msg and "startup_timeout_s in configs/bus.toml" in msg
    assert _nothing_left(stack) == []
    assert (stack.log_dir / "plant.log").exists() and (stack.log_dir / "firmware.log").exists()


def test_the_default_wait_brings_the_stack_up(stack_and_bus):
    stack, bus = stack_and_bus()
    status = stack.start(bus)
    assert status["state"] == "ENABLED"
    assert sorted(n for n, c in stack.children.items() if c.alive()) == ["firmware", "plant"]
