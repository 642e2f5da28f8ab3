"""Motion options: a straight Cartesian line, and gains brought from ROS."""

from __future__ import annotations

import subprocess

import numpy as np

from armhil import ROOT
from armhil.client import GoalWaiter, get_param, goal_frame
from armproto.dbc import decode

SEED_YAML = """
DESE3R:
  joint_state_controller:
    type: joint_state_controller/JointStateController
    publish_rate: 100
  joint_0_position_controller:
    type: effort_controllers/JointPositionController
    joint: joint_0
    pid: {p: 200.0, i: 0, d: 400.0}
  joint_1_position_controller:
    type: effort_controllers/JointPositionController
    joint: joint_1
    pid: {p: 1600.0, i: 400.0, d: 800.0, i_clamp: 50.0}
  joint_2_position_controller:
    type: effort_controllers/JointPositionController
    joint: joint_2
    pid: {p: 1000.0, i: 0, d: 500.0, i_clamp_min: -20.0, i_clamp_max: 30.0}
"""


def test_cartesian_line_goal_stays_on_the_line(lockstep_stack):
    """Pass: reached, and the plant's end effector never strays more than 5 mm
    from the straight segment between start and goal (a joint-space move of
    the same goal strays by centimetres)."""
    stack, bus = lockstep_stack
    node = stack.node
    deviations = {}
    for goal_id, line in ((31, True), (32, False)):
        start = goal = None
        ee = []
        w = GoalWaiter(goal_id)
        target = (1.2, 0.5, 1.4) if line else (0.8, -0.6, 1.9)
        # go back and forth between the two poses: each move starts where the last ended
        bus.send(goal_frame(node, goal_id, target, line=line))
        while w.final is None:
            rx = bus.recv(timeout=2.0)
            assert rx is not None
            d = decode(rx, node)
            if d is None:
                continue
            name, s = d
            if name == "PLANT_EE":
                ee.append((s["EE_X"], s["EE_Y"], s["EE_Z"]))
            w.feed(name, s)
        assert w.final.status == "reached", w.final
        p = np.asarray(ee)
        start, goal = p[0], np.asarray(target)
        u = (goal - start) / np.linalg.norm(goal - start)
        rel = p - start
        dev = np.linalg.norm(rel - np.outer(rel @ u, u), axis=1)
        deviations[line] = float(dev.max())
    print(f"largest distance from the straight segment: line {deviations[True] * 1e3:.2f} mm, "
          f"joint-space move {deviations[False] * 1e3:.1f} mm")
    assert deviations[True] <= 0.005
    assert deviations[False] > 0.02


def test_gains_load_ros_controller_settings(lockstep_stack, bus_channel, tmp_path):
    """Pass: the seed's controller_settings.yaml layout loads; a missing
    i_clamp is 0 (ros_control), i_clamp_min/max give max(|min|, |max|)."""
    stack, bus = lockstep_stack
    interface, channel = bus_channel
    path = tmp_path / "controller_settings.yaml"
    path.write_text(SEED_YAML)
    r = subprocess.run([str(ROOT / ".venv" / "bin" / "armctl"), "gains", "load-ros", str(path),
                        "-i", interface, "-c", stack.channel, "--node", str(stack.node)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    want = {0: (200, 0, 400, 0), 1: (1600, 400, 800, 50), 2: (1000, 0, 500, 30)}
    for j, gains in want.items():
        got = tuple(get_param(bus, stack.node, j, k)["value"] for k in ("p", "i", "d", "i_clamp"))
        assert got == gains
    bad = tmp_path / "bad.yaml"
    bad.write_text("DESE3R:\n  j:\n    joint: joint_7\n    pid: {p: 1}\n")
    r = subprocess.run([str(ROOT / ".venv" / "bin" / "armctl"), "gains", "load-ros", str(bad),
                        "-i", interface, "-c", stack.channel],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "joint_7" in r.stderr and len(r.stderr.strip().splitlines()) == 1
