"""Double-precision numpy reference of the seed's kinematics: a test oracle only.

The formulas are the seed's (Tasks A, B, C, F, G), with the corrections of
../shared/MODEL.md: the modified (Craig) D-H matrix, the 4th table row as the
fixed end-effector transform (nj = 3), Task F's two elbow solutions, the
Jacobian of the text (minus sign on J[0][0]) and the inner radius |l1 - l2|.
Product code never imports this module: it calls the C core (armhil.fwcore).
All functions are vectorised over a leading axis.
"""

from __future__ import annotations

import numpy as np

PI = np.pi


def wrap(a):
    """Angles into (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a + PI, 2 * PI) - PI
    return np.where(w <= -PI, w + 2 * PI, w)


def dh_table(links):
    l0, l1, l2 = links
    return np.array([[l0, 0, 0, 0], [0, 0, 0, PI / 2], [0, 0, l1, 0], [0, 0, l2, 0]], dtype=float)


def dh_matrix(d, theta, a, alpha):
    """Task B's (modified D-H) matrix, vectorised over theta."""
    theta = np.asarray(theta, dtype=float)
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0] = ct
    T[..., 0, 1] = -st
    T[..., 0, 3] = a
    T[..., 1, 0] = st * ca
    T[..., 1, 1] = ct * ca
    T[..., 1, 2] = -sa
    T[..., 1, 3] = -d * sa
    T[..., 2, 0] = st * sa
    T[..., 2, 1] = ct * sa
    T[..., 2, 2] = ca
    T[..., 2, 3] = d * ca
    T[..., 3, 3] = 1.0
    return T


def fk_pose(q, links):
    """Task C: T_0_n from the table (nj = 3 joints, the last row fixed)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    tab = dh_table(links)
    T = np.broadcast_to(np.eye(4), (len(q), 4, 4)).copy()
    for i in range(3):
        d, th, a, al = tab[i]
        T = T @ dh_matrix(d, th + q[:, i], a, al)
    d, th, a, al = tab[3]
    T = T @ dh_matrix(d, np.full(len(q), th), a, al)
    return T


def fk(q, links):
    return fk_pose(q, links)[:, 0:3, 3]


def fk_closed(q, links):
    """The closed form of kin.h / MODEL.md."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    l0, l1, l2 = links
    r = l1 * np.cos(q[:, 1]) + l2 * np.cos(q[:, 1] + q[:, 2])
    return np.stack([r * np.cos(q[:, 0]), r * np.sin(q[:, 0]),
                     l0 + l1 * np.sin(q[:, 1]) + l2 * np.sin(q[:, 1] + q[:, 2])], axis=1)


def ik(p, links):
    """Task F's two solutions plus the two with q0 + pi; (n, 4, 3), wrapped.

    Index 0: q_a (q2 = -acos c, q1 = alpha + beta), 1: q_b, 2/3: mirrored.
    The acos arguments are clamped to [-1, 1] (the oracle must not NaN on the
    shells either)."""
    p = np.atleast_2d(np.asarray(p, dtype=float))
    l0, l1, l2 = links
    x, y, z = p[:, 0], p[:, 1], p[:, 2] - l0
    q0 = np.arctan2(y, x)
    r = np.sqrt(x ** 2 + y ** 2)
    d2 = r ** 2 + z ** 2
    c = np.clip((d2 - l1 ** 2 - l2 ** 2) / (2 * l1 * l2), -1, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cb = np.clip((d2 + l1 ** 2 - l2 ** 2) / (2 * l1 * np.sqrt(d2)), -1, 1)
    alpha = np.arctan2(z, r)
    beta = np.arccos(cb)
    qa = np.stack([q0, alpha + beta, -np.arccos(c)], axis=1)
    qb = np.stack([q0, alpha - beta, np.arccos(c)], axis=1)
    out = np.empty((len(p), 4, 3))
    out[:, 0], out[:, 1] = qa, qb
    for k in (0, 1):
        out[:, k + 2, 0] = out[:, k, 0] + PI
        out[:, k + 2, 1] = PI - out[:, k, 1]
        out[:, k + 2, 2] = -out[:, k, 2]
    return wrap(out)


def jacobian(q, links):
    """Task G's matrix from the text (J[0][0] with its minus sign)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    _, l1, l2 = links
    q0, q1, q2 = q[:, 0], q[:, 1], q[:, 2]
    r = l1 * np.cos(q1) + l2 * np.cos(q1 + q2)
    h = l1 * np.sin(q1) + l2 * np.sin(q1 + q2)
    J = np.zeros((len(q), 3, 3))
    J[:, 0, 0] = -r * np.sin(q0)
    J[:, 0, 1] = -h * np.cos(q0)
    J[:, 0, 2] = -l2 * np.sin(q1 + q2) * np.cos(q0)
    J[:, 1, 0] = r * np.cos(q0)
    J[:, 1, 1] = -h * np.sin(q0)
    J[:, 1, 2] = -l2 * np.sin(q1 + q2) * np.sin(q0)
    J[:, 2, 1] = r
    J[:, 2, 2] = l2 * np.cos(q1 + q2)
    return J


def in_shell(p, links):
    """Task D corrected: inner radius |l1 - l2|."""
    p = np.atleast_2d(np.asarray(p, dtype=float))
    l0, l1, l2 = links
    d2 = p[:, 0] ** 2 + p[:, 1] ** 2 + (p[:, 2] - l0) ** 2
    return (d2 <= (l1 + l2) ** 2) & (d2 >= (l1 - l2) ** 2)


def singular_distance(p, links):
    """Distance (m) of positions from the singular sets of the position IK:
    the outer shell, the inner shell and the z axis."""
    p = np.atleast_2d(np.asarray(p, dtype=float))
    l0, l1, l2 = links
    r = np.hypot(p[:, 0], p[:, 1])
    d = np.sqrt(r ** 2 + (p[:, 2] - l0) ** 2)
    return np.minimum.reduce([np.abs(l1 + l2 - d), np.abs(d - abs(l1 - l2)), r])


def sample_reachable(rng, n, links, band=1e-3):
    """n points uniform in the shell volume, at least `band` m from the
    singular sets (see singular_distance)."""
    l0, l1, l2 = links
    rin, rout = abs(l1 - l2), l1 + l2
    pts = []
    while sum(len(x) for x in pts) < n:
        m = 2 * n
        u = rng.uniform(rin ** 3, rout ** 3, m) ** (1 / 3)
        v = rng.normal(size=(m, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        p = v * u[:, None] + np.array([0, 0, l0])
        pts.append(p[singular_distance(p, links) >= band])
    return np.concatenate(pts)[:n]


def elbow_z(q, links):
    """Height of the elbow (joint 2's position): l0 + l1 sin q1."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    return links[0] + links[1] * np.sin(q[..., 1])


def on_shell(p, links):
    """p, or the nearest point of a shell where p lies outside it (the point
    the firmware's IK reaches for a goal in its tolerance band)."""
    p = np.atleast_2d(np.asarray(p, dtype=float))
    l0, l1, l2 = links
    c = np.array([0.0, 0.0, l0])
    d = np.linalg.norm(p - c, axis=1, keepdims=True)
    dc = np.clip(d, abs(l1 - l2), l1 + l2)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(d > 0, c + (p - c) * (dc / d), p)
    return out


def workspace(p, links, q_min, q_max, floor, tol):
    """The oracle of fw_kin_workspace (fw/kin.h's order) as reason codes:
    0 ok, 1 outside the outer shell (+ tol), 2 inside the inner shell (- tol),
    4 below the floor (the tip, or the elbow of every solution within the
    limits), 3 no solution within the joint limits."""
    p = np.atleast_2d(np.asarray(p, dtype=float))
    l0, l1, l2 = links
    d = np.linalg.norm(p - np.array([0.0, 0.0, l0]), axis=1)
    q = ik(on_shell(p, links), links)                      # (n, 4, 3)
    within = np.all((q >= np.asarray(q_min)) & (q <= np.asarray(q_max)), axis=2)
    clears = elbow_z(q, links) >= floor
    reason = np.where(np.any(within & clears, axis=1), 0, np.where(np.any(within, axis=1), 4, 3))
    reason = np.where(p[:, 2] < floor, 4, reason)
    reason = np.where(d < max(abs(l1 - l2) - tol, 0.0), 2, reason)
    return np.where(d > l1 + l2 + tol, 1, reason)
