"""Failing safe in free-running real time: 5 % of the encoder frames lost,
counted, and the goal still reached. A wall-clock run at 1 kHz, so it is in
the soak tier (make test-soak runs it serially): beside another test worker
on 2 shared CPUs the firmware's deadlines, not the losses, decide the run.
The lockstep cases: test_safety.py."""

from __future__ import annotations

import pytest

from armhil.client import GoalWaiter, goal_frame, read_counters, read_status
from armproto.ticks import TickClock
from helpers.bus import ANSWER_S, pump

pytestmark = pytest.mark.soak


def test_five_percent_encoder_loss_is_counted_and_the_goal_still_reached(make_stack):
    """Pass (real time): no fault; losses counted within 2..10 % of the plant's
    ticks (counted from the encoder ticks themselves, not the clock); the goal
    reached within 2 mm. The encoder timeout is raised to 200 ms so that a
    host stall is not what this test measures (test_faults covers the timeout)."""
    stack, bus = make_stack(lockstep=False, realtime_sched=True,
                            plant_extra=["--drop", "0.05", "--fault-seed", "7"],
                            firmware_extra=["--encoder-timeout-ms", "200"])
    c0 = read_counters(bus, stack.node, ANSWER_S)
    clock = TickClock()
    waiter = GoalWaiter(13)
    bus.send(goal_frame(stack.node, 13, (1.2, 0.5, 1.4)))

    def until(n, s):
        waiter.feed(n, s)
        if n == "ENCODER_FEEDBACK":
            clock.on_encoder(int(s["ENC_TICK"]))
        return waiter.final is not None and clock.step is not None and clock.step >= 3000
    pump(bus, stack.node, until)
    assert waiter.final.status == "reached" and waiter.final.error_mm <= 2.0, waiter.final.describe()
    c1 = read_counters(bus, stack.node, ANSWER_S)
    s = read_status(bus, stack.node, ANSWER_S)
    assert s["state"] == "ENABLED" and s["fault"] == "NONE"
    lost = c1["encoder_lost"] - c0["encoder_lost"]
    ticks = clock.step
    print(f"lost {lost} encoder frames of {ticks} plant ticks")
    assert 0.02 * ticks <= lost <= 0.10 * ticks
