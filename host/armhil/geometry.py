"""The demo's judge of reachability: the workspace shell and floor from
configs/robot.toml, in plain numpy. It is deliberately independent of the
firmware (which decides with its own fixed-point core), so that the demo can
tell a wrong rejection from a right one."""

from __future__ import annotations

import numpy as np


def expected_reachable(robot_cfg: dict, xyz, margin_m: float = 1e-3) -> bool:
    g = robot_cfg["geometry"]
    l0, l1, l2 = g["links_m"]
    p = np.asarray(xyz, dtype=float)
    rho = float(np.linalg.norm(p - np.array([0.0, 0.0, l0])))
    inner, outer = abs(l1 - l2), l1 + l2
    return bool(inner + margin_m <= rho <= outer - margin_m and p[2] >= g.get("floor_z_m", -1e9))
