"""Motion options on the rig: a straight Cartesian line stays on its line
(the plant's true tip every tick), where a joint-space move of a goal strays
by centimetres. (Gains brought from ROS: tests/cli/test_armctl_stack.py.)"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.stack


def test_cartesian_line_goal_stays_on_the_line(rig):
    """Pass: reached, and the plant's end effector never strays more than 5 mm
    from the straight segment between start and goal (a joint-space move of
    the same goal strays by centimetres)."""
    rig.enable()
    deviations = {}
    for line in (True, False):
        target = (1.2, 0.5, 1.4) if line else (0.8, -0.6, 1.9)
        # go back and forth between the two poses: each move starts where the last ended
        g = rig.goal(*target, line=line)
        final = rig.wait_goal(g)
        assert final.status == "reached", final
        truth = rig.run_data.truth
        p = truth.tip[(truth.tick >= g.tick) & (truth.tick <= g.final_tick)]
        start, goal = p[0], np.asarray(target)
        u = (goal - start) / np.linalg.norm(goal - start)
        rel = p - start
        dev = np.linalg.norm(rel - np.outer(rel @ u, u), axis=1)
        deviations[line] = float(dev.max())
    print(f"largest distance from the straight segment: line {deviations[True] * 1e3:.2f} mm, "
          f"joint-space move {deviations[False] * 1e3:.1f} mm")
    assert deviations[True] <= 0.005
    assert deviations[False] > 0.02
