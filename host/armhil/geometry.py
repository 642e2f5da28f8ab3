"""Goals of a path (read_goals: the demo's CSV) and the demo's judge of reachability: the workspace shells, the joint limits
and the floor from configs/robot.toml, in plain numpy. It is deliberately
independent of the firmware (which decides with its own fixed-point core), so
that the demo can tell a wrong rejection from a right one.

It judges by the rules fw/kin.h documents, on the goal as the wire carries
it (each coordinate to the goal's resolution, 0.1 mm):
  - a goal at most one resolution outside a shell counts as on it (the arm
    goes to the nearest point of the shell): the same tolerance, on the same
    side, as the firmware's default shell tolerance;
  - a goal below the floor is unreachable, and so is one whose every IK
    solution within the joint limits has its elbow below the floor.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from armproto import ArmhilError


def wire_resolution_m() -> float:
    """GOAL_X/Y/Z's scale in dbc/arm.dbc."""
    from armproto.dbc import signal

    return float(signal("CART_GOAL", "GOAL_X").scale)


def _wrap(a: np.ndarray) -> np.ndarray:
    w = np.mod(a + math.pi, 2 * math.pi) - math.pi
    return np.where(w <= -math.pi, w + 2 * math.pi, w)


def ik_solutions(links, p) -> np.ndarray:
    """The four IK solutions (4, 3) of the point p clamped onto the shells
    (seed Task F's two elbows and the two with the shoulder turned by pi)."""
    l0, l1, l2 = links
    x, y, z = p
    zr = z - l0
    r = math.hypot(x, y)
    d = min(max(math.hypot(r, zr), abs(l1 - l2)), l1 + l2)
    c = min(1.0, max(-1.0, (d * d - l1 * l1 - l2 * l2) / (2 * l1 * l2)))
    gamma = math.acos(c)
    alpha = math.atan2(zr, r)
    beta = math.atan2(l2 * math.sin(gamma), l1 + l2 * math.cos(gamma))
    q0 = math.atan2(y, x) if r > 1e-9 else 0.0
    q0m = q0 + math.pi if r > 1e-9 else q0
    a, b = (q0, alpha + beta, -gamma), (q0, alpha - beta, gamma)
    sols = [a, b, (q0m, math.pi - a[1], -a[2]), (q0m, math.pi - b[1], -b[2])]
    return _wrap(np.array(sols, dtype=float))


def expected_reachable(robot_cfg: dict, xyz, tol_m: float | None = None) -> bool:
    g = robot_cfg["geometry"]
    l0, l1, l2 = (float(v) for v in g["links_m"])
    qmin = np.asarray(g.get("joint_min_rad", [-math.pi] * 3), dtype=float)
    qmax = np.asarray(g.get("joint_max_rad", [math.pi] * 3), dtype=float)
    floor = float(g.get("floor_z_m", -math.inf))
    res = wire_resolution_m()
    tol = res if tol_m is None else tol_m
    p = np.round(np.asarray(xyz, dtype=float) / res) * res      # as the wire carries it
    rho = float(np.linalg.norm(p - np.array([0.0, 0.0, l0])))
    inner, outer = abs(l1 - l2), l1 + l2
    if not inner - tol <= rho <= outer + tol or p[2] < floor:
        return False
    q = ik_solutions((l0, l1, l2), p)
    within = np.all((q >= qmin) & (q <= qmax), axis=1)
    elbow_z = l0 + l1 * np.sin(q[:, 1])
    return bool(np.any(within & (elbow_z >= floor)))


def read_goals(path: str | Path) -> list[tuple[float, float, float]]:
    goals = []
    try:
        f = open(path, newline="")
    except OSError as e:
        raise ArmhilError(f"cannot read goals: {e}") from None
    with f:
        for lineno, row in enumerate(csv.reader(f), 1):
            if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
                continue
            try:
                xyz = tuple(float(v) for v in row)
            except ValueError:
                raise ArmhilError(f"{path}:{lineno}: expected x,y,z numbers, got {row}") from None
            if len(xyz) != 3 or not all(math.isfinite(v) for v in xyz):
                raise ArmhilError(f"{path}:{lineno}: expected three finite numbers x,y,z, got {row}")
            goals.append(xyz)
    if not goals:
        raise ArmhilError(f"{path}: no goals")
    return goals
