"""armhil.geometry.expected_reachable, the demo's and the rig's judge (numpy,
independent of the firmware), against the firmware core (armhil.fwcore, as
`armctl kin ws` asks it) at the shells' edge and at the floor (no bus)."""

from __future__ import annotations

import pytest

pytestmark = [pytest.mark.unit, pytest.mark.usefixtures("fwcore_lib")]


def test_the_judge_agrees_with_the_firmware_core_at_the_edges():
    """The judge (numpy, independent) and the firmware core (fwcore, as `armctl
    kin ws` asks it) agree on goals at the shells' edge and at the floor."""
    import numpy as np

    from armhil import fwcore
    from armhil.geometry import expected_reachable
    from armproto import config

    robot_cfg = config.robot()
    robot = fwcore.Robot.from_config(robot_cfg["geometry"])
    res = fwcore.wire_goal_resolution_m()
    rng = np.random.default_rng(3)
    u = rng.normal(size=(400, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    c = np.array([0.0, 0.0, robot.links_m[0]])
    goals = [(0.0, -2.0, 1.0), (1.2, 0.0, 2.6)]
    for k in (-3.0, -0.5, 0.0, 0.6, 3.0):                # resolutions off the outer shell
        goals += [tuple(c + v * (2.0 + k * res)) for v in u]
    disagree = [g for g in goals
                if expected_reachable(robot_cfg, g) != (fwcore.workspace(np.round(np.array(g) / res) * res,
                                                                         robot) == fwcore.Reason.OK)]
    assert not disagree, disagree[:5]
    assert expected_reachable(robot_cfg, (0.0, -2.0, 1.0))
    assert expected_reachable(robot_cfg, (1.2, 0.0, 2.6))
    assert not expected_reachable(robot_cfg, (1.2, 0.5, -0.05))


def test_the_judge_applies_the_floor_to_the_elbow_as_the_firmware_does():
    """An arm whose limits leave only the elbow-down solution (x > 0), with a
    floor the elbow can cross: the judge and the firmware core agree."""
    import numpy as np

    from armhil import fwcore
    from armhil.geometry import expected_reachable

    geometry = {"links_m": [1.0, 1.0, 1.0], "joint_min_rad": [-1.5, -3.1415, 0.0],
                "joint_max_rad": [1.5, 3.1415, 3.1415], "floor_z_m": 0.5}
    robot = fwcore.Robot.from_config(geometry)
    res = fwcore.wire_goal_resolution_m()
    rng = np.random.default_rng(5)
    goals = np.round(rng.uniform([0.05, -1.5, 0.5], [2.0, 1.5, 2.5], (3000, 3)) / res) * res
    judged = np.array([expected_reachable({"geometry": geometry}, g) for g in goals])
    fw = fwcore.workspace_batch(goals, robot)
    # away from the edges, where rounding may decide (the elbow 1 mm from the floor)
    q = fwcore.ik_batch(goals, robot)[1]
    sure = np.min(np.abs(1.0 + np.sin(q[:, :, 1]) - 0.5), axis=1) > 1e-3
    assert np.array_equal(judged[sure], (fw == fwcore.Reason.OK)[sure])
    assert np.sum(sure & (fw == fwcore.Reason.BELOW_FLOOR) & (goals[:, 2] >= 0.5)) > 50
