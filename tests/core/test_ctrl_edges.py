"""The controller at the workspace's edges and at its own limits, through
ctypes (build/libctrl_testhook.so over build/libfwcore.so), on the default
configuration (configs/: every watchdog on, the floor at z = 0):

  - CART_GOALs on the outer shell (and, with an uneven arm, the inner one)
    at several azimuths and elevations are accepted and reached by a plant
    that follows the set point exactly, in lockstep;
  - a goal beyond the tolerance is refused by name; one below the floor too;
  - frames the outbox cannot hold, send errors and deadline misses are
    counted and reported on FW_COUNTERS' last page.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from armhil import fwcore
from helpers.ctrl import (CMD_ENABLE, ENABLED, ENCODER, FW_COUNTERS, GOAL_ACCEPTED, GOAL_REACHED,
                          GOAL_REJECTED, GOAL_STATUS, REASON, Ctrl, decoded, load_testhook, raw)

pytestmark = pytest.mark.unit

RES = fwcore.wire_goal_resolution_m()
HOME_Q16 = (0, 39322, -78643)                 # configs/robot.toml home: 0, 0.6, -1.2 rad


@pytest.fixture(scope="module")
def hook():
    return load_testhook()


def enabled(hook, **configure) -> Ctrl:
    ctrl = Ctrl(hook, lockstep=True)
    for field, value in configure.items():
        ctrl.configure(field, value)
    ctrl.encoder(0, HOME_Q16)
    ctrl.tick_no = 0                           # the plant's tick: lockstep never skips one
    ctrl.command(CMD_ENABLE)
    assert ctrl.state == ENABLED
    return ctrl


def statuses(frames):
    return [decoded(f) for f in frames if f.base == GOAL_STATUS]


def run_goal(ctrl: Ctrl, xyz, goal_id: int, max_ticks: int = 11000):
    """Sends a goal and steps a plant that is exactly where the set point
    is; the first status and the final one."""
    first = statuses(ctrl.goal(xyz, goal_id))
    assert first, "no answer to CART_GOAL"
    if first[0]["GS_STATUS"] != GOAL_ACCEPTED:
        return first[0], None
    for _ in range(max_ticks):
        q16 = tuple((q + 2048) >> 12 for q in ctrl.set_point())
        ctrl.tick_no += 1
        for s in statuses(ctrl.encoder(ctrl.tick_no, q16)):
            if s["GS_GOAL_ID"] == goal_id and s["GS_STATUS"] != GOAL_ACCEPTED:
                return first[0], s
    return first[0], None


def shell_goals(l0: float, radius: float):
    for az, el in [(0, 0), (37, 25), (90, 60), (143, 5), (179, 45), (251, 10), (300, 80),
                   (-90, 0)]:
        a, e = math.radians(az), math.radians(el)
        p = np.array([0.0, 0.0, l0]) + radius * np.array(
            [math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
        yield (az, el), tuple(float(v) for v in np.round(p / RES) * RES)


def test_goals_on_the_outer_shell_are_reached(hook):
    ctrl = enabled(hook)
    goals = [((None, None), (1.2, 0.0, 2.6)), ((None, None), (0.0, -2.0, 1.0)),
             *shell_goals(1.0, 2.0)]
    for k, (where, xyz) in enumerate(goals):
        first, final = run_goal(ctrl, xyz, 10 + k)
        assert first["GS_STATUS"] == GOAL_ACCEPTED, (where, xyz, first)
        assert final is not None and final["GS_STATUS"] == GOAL_REACHED, (where, xyz, final)
        # the arm stretched out at the nearest point of the shell: within
        # the wire's rounding of the goal (GS_ERROR in 0.01 mm)
        assert final["GS_ERROR"] * 1e-5 <= RES, (xyz, final)
        tip = np.array(fwcore.fk([q / 2 ** 28 for q in ctrl.set_point()]))
        assert abs(np.linalg.norm(tip - [0.0, 0.0, 1.0]) - 2.0) <= RES


def test_goals_on_the_inner_shell_are_reached(hook):
    """An uneven arm (l2 = 0.5 m: the inner shell 0.5 m about the shoulder)
    with joint limits just beyond pi (the arm folded: q2 = pi)."""
    ctrl = enabled(hook, links=(1.0, 1.0, 0.5), joint_min=(-3.1416,) * 3,
                   joint_max=(3.1416,) * 3)
    for k, (where, xyz) in enumerate(shell_goals(1.0, 0.5)):
        first, final = run_goal(ctrl, xyz, 40 + k)
        assert first["GS_STATUS"] == GOAL_ACCEPTED, (where, xyz, first)
        assert final is not None and final["GS_STATUS"] == GOAL_REACHED, (where, xyz, final)
        robot = fwcore.Robot((1.0, 1.0, 0.5), (-3.1416,) * 3, (3.1416,) * 3)
        tip = np.array(fwcore.fk([q / 2 ** 28 for q in ctrl.set_point()], robot))
        assert abs(np.linalg.norm(tip - [0.0, 0.0, 1.0]) - 0.5) <= RES   # folded


def test_beyond_the_tolerance_and_below_the_floor_are_refused(hook):
    ctrl = enabled(hook)
    first, _ = run_goal(ctrl, (2.0003, 0.0, 1.0), 90)          # 0.3 mm outside
    assert (first["GS_STATUS"], first["GS_REASON"]) == (GOAL_REJECTED, REASON["outside_outer_shell"])
    first, _ = run_goal(ctrl, (2.0001, 0.0, 1.0), 91)          # one resolution: accepted
    assert first["GS_STATUS"] == GOAL_ACCEPTED
    first, _ = run_goal(ctrl, (1.2, 0.0, -0.05), 92)           # the floor at z = 0
    assert (first["GS_STATUS"], first["GS_REASON"]) == (GOAL_REJECTED, REASON["below_floor"])


# ---- errors at the port boundary, counted ------------------------------------


def counter_pages(ctrl: Ctrl, ticks: int) -> dict[int, dict]:
    pages = {}
    for _ in range(ticks):
        ctrl.tick_no += 1
        for f in ctrl.encoder(ctrl.tick_no, HOME_Q16):
            if f.base == FW_COUNTERS:
                d = decoded(f)
                pages[d["FC_PAGE"]] = d
    return pages


def test_port_boundary_errors_reach_fw_counters(hook):
    ctrl = enabled(hook)
    before = ctrl.counters()
    # a full outbox: the torque answer and what else the step sends are dropped
    ctrl.tick_no += 1
    data = raw("ENCODER_FEEDBACK", ENC_TICK=ctrl.tick_no, ENC_Q0=HOME_Q16[0], ENC_Q1=HOME_Q16[1],
               ENC_Q2=HOME_Q16[2])
    assert ctrl.frame_prefilled(ENCODER, data, 12) == 12
    dropped = ctrl.counters()[4] - before[4]
    assert dropped >= 1
    for _ in range(3):
        ctrl.report_send_error()
    for _ in range(2):
        ctrl.report_deadline_miss()
    rx, rej, lost, misses, overflow, send = ctrl.counters()
    assert (misses - before[3], overflow - before[4], send - before[5]) == (2, dropped, 3)
    pages = counter_pages(ctrl, 600)
    last = pages[max(pages)]
    assert last["FC_OUTBOX_OVERFLOW"] == overflow and last["FC_SEND_ERRORS"] == send
    assert pages[3]["FC_DEADLINE_MISSES"] == misses
