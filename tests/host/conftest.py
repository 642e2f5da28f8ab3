"""A traced lockstep run: firmware + plant, the tracer on a bus of its own and,
on a second bus, a CAN log and a frame counter (independent witnesses of
what the bus carried)."""

from __future__ import annotations

import time

import pytest

from helpers.trace import GAIN, GOALS, TracedRun


@pytest.fixture
def traced_run(bus_channel, make_stack, tmp_path):
    import can

    from armproto.bus import open_bus
    from armhil.canlog import CanLog, Tap
    from armhil.client import send_goal, set_param
    from armhil.trace import Tracer
    from helpers.trace import Counter

    interface, channel = bus_channel
    node = 1
    tracer_bus = open_bus(interface, channel)
    witness_bus = open_bus(interface, channel)
    tracer = Tracer(tmp_path / "run.rrd", node=node)
    log, counter = CanLog(tmp_path / "run.blf"), Counter(node)
    taps = [Tap(tracer_bus, [tracer]), Tap(witness_bus, [log, counter])]
    events = []
    try:
        stack, bus = make_stack(lockstep=True)
        assert (stack.interface, stack.channel) == (interface, channel)
        for k, xyz in enumerate(GOALS):
            w = send_goal(bus, stack.node, xyz, goal_id=k + 1, wait=True, timeout_s=60)
            events.append([e.status for e in w.events])
        a = set_param(bus, stack.node, GAIN[0], GAIN[1], GAIN[2])
        assert a["result"] == "ok"
        stack.stop()                  # no frame after this: every listener can drain
        time.sleep(1.0)
    finally:
        for tap in taps:
            tap.close()
        tracer_bus.shutdown()
        witness_bus.shutdown()
    assert isinstance(tracer_bus, can.BusABC)
    return TracedRun(tmp_path / "run.rrd", tmp_path / "run.blf", tracer, counter, node,
                     interface, channel, events)
