"""Step-response identification: a joint's effective inertia from one
recorded step, and the PID gains that place the closed loop's poles.

The plant integrates semi-implicitly (PyBullet: v += a dt, then q += v dt),
so the second difference of the recorded angles is exactly the acceleration
the next tick's torque produced:

    (q[k+1] - 2 q[k] + q[k-1]) / dt^2 = (tau[k+1] - tau_other[k+1]) / J

where tau_other is gravity and the other joints' coupling. A least-squares
fit of tau_j = sum_k M_jk a_k + b over the step's first part gives the
joint's row of the mass matrix, J = M_jj (the D kick of the step, one tick
at the effort limit, makes the fit well posed).

Gains: the loop J s^3 + d s^2 + p s + i with all three poles placed by
omega (rad/s), zeta and an integral share kappa:
    p = J omega^2,  d = 2 zeta J omega,  i = kappa J omega^3
(zeta = 1, kappa = 1/3 is the classic triple pole; smaller kappa trades the
integral's overshoot for a slower removal of steady errors).
"""

from __future__ import annotations

import numpy as np

from armproto.ticks import DT_S


def inertia(q: np.ndarray, tau: np.ndarray, joint: int, fit_s: float = 0.3) -> float:
    """Effective inertia (kg*m^2) of `joint` from a recorded step (q, tau:
    (n, 3) arrays of the trial's record, one row per tick): the diagonal
    entry of the joint's row of the mass matrix, fitted together with the
    coupling to the other joints' accelerations (which the step makes move:
    a fit on the joint alone would mix their reaction in) and a constant."""
    q = np.asarray(q, float)
    tau = np.asarray(tau, float)[:, joint]
    n = min(len(q) - 1, max(10, int(round(fit_s / DT_S))))
    acc = (q[2:n + 1] - 2 * q[1:n] + q[0:n - 1]) / DT_S ** 2     # acc[k-1] <-> tau[k+1]
    A = np.column_stack([acc, np.ones(len(acc))])
    coef, *_ = np.linalg.lstsq(A, tau[2:n + 1], rcond=None)
    J = float(coef[joint])
    if not np.isfinite(J) or J <= 0:
        raise ValueError(f"identification of joint {joint} failed (J = {J})")
    return J


def gains(J: float, omega: float, zeta: float, kappa: float) -> tuple[float, float, float]:
    """(p, i, d) of the pole placement above."""
    return J * omega ** 2, kappa * J * omega ** 3, 2.0 * zeta * J * omega


def placement(J: float, p: float, i: float, d: float) -> dict:
    """The inverse of gains(): omega, zeta, kappa of given gains (omega 0 for p = 0)."""
    if p <= 0:
        return {"omega": 0.0, "zeta": 1.0, "kappa": 1e-6}
    w = float(np.sqrt(p / J))
    return {"omega": w, "zeta": d / (2.0 * J * w), "kappa": max(1e-6, i / (J * w ** 3))}


def omega_for(J: float, settling_s: float | None, amplitude: float, effort_nm: float) -> float:
    """A starting bandwidth: twice what the settling bound needs (a critically
    damped loop settles to 2 % in about 6/omega; the margin is for the
    integral and the other joints), slow enough that p times
    the step stays below the effort limit, and far below the 1 kHz loop."""
    w = min(100.0, max(10.0, 12.0 / settling_s)) if settling_s else 20.0
    w_effort = float(np.sqrt(0.7 * effort_nm / (J * abs(amplitude))))
    return float(min(w, w_effort, 100.0))
