"""Firmware (build/armfw) + PyBullet plant on the isolated bus, in lockstep."""

from __future__ import annotations

import math
import subprocess
import sys

from armhil.client import GoalWaiter, goal_frame
from armproto.dbc import frames

from armhil import ROOT


def pump(bus, node, until, wall_s=120.0):
    """Read frames until until(name, sig) returns True; returns the frames seen."""
    seen = []
    for d in frames(bus, node, wall_s, poll_s=0.5):
        seen.append(d)
        if until(*d):
            return seen
    raise AssertionError(f"condition not met within {wall_s} s ({len(seen)} frames)")


def last(seen, name):
    return next(sig for n, sig in reversed(seen) if n == name)


def test_reachable_goal_is_reached_within_2mm_in_5s(lockstep_stack):
    stack, bus = lockstep_stack
    goal = (1.2, 0.5, 1.4)
    w = GoalWaiter(7)
    bus.send(goal_frame(stack.node, 7, goal))
    seen = pump(bus, stack.node, lambda n, s: w.feed(n, s) is not None and w.final is not None)
    assert [e.status for e in w.events] == ["accepted", "reached"]
    ee = last(seen, "PLANT_EE")
    err_mm = math.dist((ee["EE_X"], ee["EE_Y"], ee["EE_Z"]), goal) * 1000
    print(f"reached: plant error {err_mm:.3f} mm, firmware error {w.final.error_mm} mm, "
          f"{w.final.elapsed_s} s simulated")
    assert err_mm <= 2.0
    assert w.final.error_mm <= 2.0
    assert w.final.elapsed_s <= 5.0


def test_unreachable_goal_is_rejected_and_the_arm_does_not_move(lockstep_stack):
    stack, bus = lockstep_stack
    # let the hold settle, then note where the joints are
    before = last(pump(bus, stack.node, lambda n, s: n == "FW_STATUS"), "ENCODER_FEEDBACK")
    w = GoalWaiter(9)
    bus.send(goal_frame(stack.node, 9, (3.0, 1.0, 1.0)))
    pump(bus, stack.node, lambda n, s: w.feed(n, s) is not None)
    assert w.final is not None and w.final.status == "rejected"
    assert w.final.reason == "outside_outer_shell"
    # one simulated second later the joints are where they were
    ticks = {"n": 0}

    def one_second(n, s):
        ticks["n"] += n == "ENCODER_FEEDBACK"
        return ticks["n"] >= 1000
    after = last(pump(bus, stack.node, one_second), "ENCODER_FEEDBACK")
    for j in range(3):
        assert abs(after[f"ENC_Q{j}"] - before[f"ENC_Q{j}"]) < 1e-3


def test_armctl_goal_over_the_bus(lockstep_stack, bus_channel):
    stack, _ = lockstep_stack
    interface, channel = bus_channel
    r = subprocess.run([str(ROOT / ".venv" / "bin" / "armctl"), "goal", "0.8", "-0.6", "1.9",
                        "--wait", "-i", interface, "-c", channel, "--node", str(stack.node)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "accepted" in r.stdout and "reached" in r.stdout
    r = subprocess.run([str(ROOT / ".venv" / "bin" / "armctl"), "goal", "3", "1", "1",
                        "-i", interface, "-c", channel, "--node", str(stack.node)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert "rejected: outside_outer_shell" in r.stdout


def test_armctl_malformed_argument_is_one_clear_line():
    for argv in (["goal", "1.2", "abc", "1.4"], ["goal", "1", "2"], ["goal", "1", "2", "inf"],
                 ["goal", "1", "2", "3", "--node", "99"], ["frobnicate"]):
        r = subprocess.run([sys.executable, "-m", "armctl.main", *argv],
                           capture_output=True, text=True, timeout=30)
        assert r.returncode == 2, argv
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "error" in lines[0], (argv, r.stderr)
        assert r.stdout == ""
