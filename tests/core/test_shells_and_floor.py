"""The workspace's edges in the firmware core's kinematics (build/libfwcore.so
through armhil.fwcore): goals on the outer and the inner shell, sent at the
wire's resolution, are reachable and reached at the nearest point of the
shell; one resolution outside is the tolerance, no more; the floor holds for
the tip and for the elbow. The numpy oracle is tests/helpers/reference.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import reference as ref
from armhil import fwcore
from armhil.fwcore import Branch, Reason, Robot

pytestmark = [pytest.mark.unit, pytest.mark.usefixtures("fwcore_lib")]

RES = fwcore.wire_goal_resolution_m()           # 0.1 mm, GOAL_X's scale
AZIMUTHS = [0, 37, 90, 143, 179, 251, 300]       # deg (180: q0 = pi, beyond +-3.1415)
ELEVATIONS = [-80, -45, -10, 0, 25, 60, 89]      # deg
COURSEWORK = Robot()                             # l = 1, 1, 1 m, limits +-3.1415, no floor
# the inner shell (|l1 - l2| = 0.5 m) needs q2 = +-pi: limits just beyond pi
UNEVEN = Robot((1.0, 1.0, 0.5), (-3.1416,) * 3, (3.1416,) * 3)


def wire(p):
    """A goal as the wire carries it: each coordinate to 0.1 mm."""
    return np.round(np.asarray(p, float) / RES) * RES


def shell_points(robot: Robot, radius: float):
    l0 = robot.links_m[0]
    for az in AZIMUTHS:
        for el in ELEVATIONS:
            a, e = math.radians(az), math.radians(el)
            u = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
            yield (az, el), wire(np.array([0.0, 0.0, l0]) + radius * u)


def check_reached_on_shell(robot: Robot, p, radius: float):
    res = fwcore.ik(p, robot)
    assert res.reason == Reason.OK, f"{p}: {res.reason.name}"
    c = np.array([0.0, 0.0, robot.links_m[0]])
    target = ref.on_shell(p, robot.links_m)[0]      # p, or the nearest point of the shell
    for q in res.valid:
        tip = np.array(fwcore.fk(q, robot))
        assert np.linalg.norm(tip - target) <= 5e-5, (p, q)
        # on the shell (the arm stretched or folded) up to the wire's rounding
        assert abs(np.linalg.norm(tip - c) - radius) <= RES, (p, q)
    assert fwcore.workspace(p, robot) == Reason.OK


@pytest.mark.parametrize("robot,radius", [(COURSEWORK, 2.0), (UNEVEN, 1.5), (UNEVEN, 0.5)],
                         ids=["outer-l111", "outer-l1105", "inner-l1105"])
def test_goals_on_a_shell_are_reachable(robot, radius):
    for (az, el), p in shell_points(robot, radius):
        check_reached_on_shell(robot, p, radius)


def test_the_coursework_goals_on_the_outer_shell():
    """(1.2, 0, 2.6): |p - shoulder| = 2 m exactly, rejected before the
    tolerance (neither coordinate is exact in Q24); (0, -2, 1) straight out."""
    for p in ([1.2, 0.0, 2.6], [0.0, -2.0, 1.0]):
        check_reached_on_shell(COURSEWORK, np.array(p), 2.0)
    exact = Robot(shell_tol_m=0.0)
    assert fwcore.workspace([1.2, 0.0, 2.6], exact) == Reason.OUTSIDE_OUTER_SHELL
    # the configured model (configs/robot.toml, as `armctl kin ws` uses it)
    assert fwcore.workspace([1.2, 0.0, 2.6], Robot.from_config()) == Reason.OK


@pytest.mark.parametrize("robot,radius,outward,beyond", [
    (COURSEWORK, 2.0, 1.0, Reason.OUTSIDE_OUTER_SHELL),
    (UNEVEN, 0.5, -1.0, Reason.INSIDE_INNER_SHELL)], ids=["outer", "inner"])
def test_the_tolerance_is_one_resolution_outside(robot, radius, outward, beyond):
    """The band is the goal's wire resolution on the outside of each shell:
    0.9 of it is accepted, 1.1 of it is not, at every direction."""
    c = np.array([0.0, 0.0, robot.links_m[0]])
    for (az, el), p in shell_points(robot, radius):
        u = (p - c) / np.linalg.norm(p - c)
        on = c + u * radius
        assert fwcore.workspace(on + outward * 0.9 * RES * u, robot) == Reason.OK, (az, el)
        assert fwcore.workspace(on + outward * 1.1 * RES * u, robot) == beyond, (az, el)
        # the inside of the shell is not limited by the tolerance
        assert fwcore.workspace(on - outward * 0.01 * u, robot) == Reason.OK, (az, el)


# ---- the floor: the tip and the elbow ----------------------------------------

# With l1 = l2 the elbow-up solution's elbow never dips below both the
# shoulder and the tip, so the elbow decides only where that solution is out
# of the limits: q2 >= 0 and |q0| <= 1.5 leave the elbow-down one alone
# (x > 0). With l2 < l1 the elbow can lie below the tip on either branch.
ELBOW_DOWN = dict(q_min_rad=(-1.5, -3.1415, 0.0), q_max_rad=(1.5, 3.1415, 3.1415))
FLOORED = [Robot((1.0, 1.0, 1.0), floor_z_m=0.5, **ELBOW_DOWN),
           Robot((0.5, 1.0, 1.0), floor_z_m=0.0, **ELBOW_DOWN),
           Robot((1.0, 1.0, 0.5), floor_z_m=0.2)]
FLOORED_IDS = ["elbow-down-floor-0.5", "elbow-down-l0-0.5", "l2-0.5-floor-0.2"]


def _far_from_edges(p, robot, q, band=1e-6):
    """Points whose classification rounding cannot change: away from the
    shells' bands, the floor and the elbows' heights at the floor."""
    l0, l1, l2 = robot.links_m
    d = np.linalg.norm(p - np.array([0.0, 0.0, l0]), axis=1)
    tol = robot.shell_tol_m
    edges = [np.abs(d - (l1 + l2 + tol)), np.abs(d - max(abs(l1 - l2) - tol, 0)),
             np.abs(p[:, 2] - robot.floor_z_m),
             np.min(np.abs(ref.elbow_z(q, robot.links_m) - robot.floor_z_m), axis=1),
             np.hypot(p[:, 0], p[:, 1])]
    lim = np.min(np.minimum(np.abs(q - np.array(robot.q_min_rad)),
                            np.abs(q - np.array(robot.q_max_rad))), axis=(1, 2))
    return (np.min(edges, axis=0) > band) & (lim > 1e-6)


@pytest.mark.parametrize("robot,elbow_cases", list(zip(FLOORED, (1000, 1000, 5))), ids=FLOORED_IDS)
def test_workspace_matches_the_oracle_with_a_floor(robot, elbow_cases):
    rng = np.random.default_rng(7)
    l0, l1, l2 = robot.links_m
    p = rng.uniform([-2.2, -2.2, l0 - 2.2], [2.2, 2.2, l0 + 2.2], (40_000, 3))
    q_ref = ref.ik(ref.on_shell(p, robot.links_m), robot.links_m)
    keep = _far_from_edges(p, robot, q_ref)
    p = p[keep]
    want = ref.workspace(p, robot.links_m, robot.q_min_rad, robot.q_max_rad, robot.floor_z_m,
                         robot.shell_tol_m)
    got = fwcore.workspace_batch(p, robot)
    assert np.array_equal(got, want), f"{np.sum(got != want)} differ, e.g. {p[got != want][:3]}"
    # the elbow decided some of them: tip above the floor, still BELOW_FLOOR
    elbow_only = (want == Reason.BELOW_FLOOR) & (p[:, 2] >= robot.floor_z_m)
    assert elbow_only.sum() >= elbow_cases and (want == Reason.OK).sum() > 1000


@pytest.mark.parametrize("robot", FLOORED, ids=FLOORED_IDS)
def test_no_solution_with_the_elbow_below_the_floor(robot):
    rng = np.random.default_rng(11)
    l0 = robot.links_m[0]
    p = rng.uniform([-2, -2, robot.floor_z_m], [2, 2, l0 + 2], (3000, 3))
    reason, q, within, clears = fwcore.ik_batch(p, robot, floor=True)
    has = np.isin(reason, [Reason.OK, Reason.JOINT_LIMIT, Reason.BELOW_FLOOR])  # solved
    elbow = ref.elbow_z(q, robot.links_m)                                       # (n, 4)
    # the flag is the elbow's height (away from the edge by 1 um)
    sure = has[:, None] & (np.abs(elbow - robot.floor_z_m) > 1e-6)
    assert np.array_equal(clears[sure], (elbow >= robot.floor_z_m)[sure])
    for branch in Branch:
        r, qs = fwcore.ik_select_batch(p, np.zeros_like(p), branch, robot)
        ok = r == Reason.OK
        assert np.all(ref.elbow_z(qs[ok][:, None, :], robot.links_m)[:, 0] >= robot.floor_z_m - 1e-7)
    assert np.any(has[:, None] & ~clears)          # some solutions were removed


def test_floor_reason_names_the_elbow():
    """The tip above the floor, every solution's elbow below it: BELOW_FLOOR,
    not JOINT_LIMIT; with the floor lower the same goal is reachable."""
    robot = Robot((1.0, 1.0, 1.0), floor_z_m=0.5, **ELBOW_DOWN)
    p = [1.5, 0.0, 0.7]        # the tip at 0.7 m; elbow down at 0.22 m
    assert fwcore.ik(p, Robot((1.0, 1.0, 1.0), floor_z_m=-10.0, **ELBOW_DOWN)).reason == Reason.OK
    res = fwcore.ik(p, robot)
    assert res.reason == Reason.BELOW_FLOOR and res.valid == []
    assert res.within_limits == (False, True, False, False)       # elbow B only
    assert res.clears_floor[1] is False
    assert fwcore.ik_select(p, [0, 0, 0], Branch.NEAREST, robot)[0] == Reason.BELOW_FLOOR
    # the tip below the floor: BELOW_FLOOR before any IK
    assert fwcore.workspace([1.5, 0.0, 0.4], robot) == Reason.BELOW_FLOOR
