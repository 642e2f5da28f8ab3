"""fw_ff (firmware/core/src/ff.c) through ctypes against a numpy oracle that
derives the same inverse dynamics another way: M(q) = sum of m Jv^T Jv and
I Jw^T Jw over the bodies (Jacobians by finite differences of the centres'
positions), C(q, qd) qd = dM/dt qd - 1/2 d(qd^T M qd)/dq, numerically; and
the trajectory derivatives against the quintic's closed form."""

from __future__ import annotations

import ctypes as C

import numpy as np
import pytest

pytestmark = pytest.mark.unit

Q16, Q24, Q28 = 1 << 16, 1 << 24, 1 << 28
I32x3 = C.c_int32 * 3


class Grav(C.Structure):
    _fields_ = [("g_m_s2_q16", C.c_int32), ("m_link_kg_q16", I32x3), ("m_casing_kg_q16", C.c_int32),
                ("m_ee_kg_q16", C.c_int32)]


class Ff(C.Structure):
    _fields_ = [("i_link_kgm2_q16", I32x3)]


class Kin(C.Structure):
    _fields_ = [("l_m_q24", I32x3), ("q_min_rad_q28", I32x3), ("q_max_rad_q28", I32x3),
                ("z_min_m_q24", C.c_int32)]


class Traj(C.Structure):
    _fields_ = [("q_start_rad_q28", I32x3), ("q_end_rad_q28", I32x3), ("ticks", C.c_uint32),
                ("elapsed", C.c_uint32)]


class Diff(C.Structure):
    _fields_ = [("q_prev_rad_q28", I32x3 * 2), ("valid", C.c_uint8)]


LINKS = (1.0, 1.0, 1.0)
MASSES = (0.5, 0.5, 0.5)
INERTIA = (1.0, 1.0, 1.0)
CASING = 1e-3


def v3(vals, scale):
    return I32x3(*(int(round(v * scale)) for v in vals))


def bodies(q, l=LINKS, m=MASSES, inertia=INERTIA, casing=CASING, m_ee=0.01):
    """(mass, centre position, rotational Jacobian^T J product) per body."""
    q0, q1, q2 = q
    l0, l1, l2 = l
    u = np.array([np.cos(q0), np.sin(q0), 0.0])

    def at(r, z):
        return r * u + np.array([0.0, 0.0, l0 + z])

    c1, s1, c12, s12 = np.cos(q1), np.sin(q1), np.cos(q1 + q2), np.sin(q1 + q2)
    rot0 = np.diag([1.0, 0, 0])
    rot1 = np.diag([1.0, 1, 0])
    rot2 = np.array([[1.0, 0, 0], [0, 1, 1], [0, 1, 1]])
    return [(0.0, None, inertia[0] * rot0),
            (m[1], at(l1 / 2 * c1, l1 / 2 * s1), inertia[1] * rot1),
            (casing, at(l1 * c1, l1 * s1), None),
            (m[2], at(l1 * c1 + l2 / 2 * c12, l1 * s1 + l2 / 2 * s12), inertia[2] * rot2),
            (m_ee, at(l1 * c1 + l2 * c12, l1 * s1 + l2 * s12), None)]


def mass_matrix(q, m_ee):
    q = np.asarray(q, float)
    M = np.zeros((3, 3))
    h = 1e-6
    for k, (m, p, rot) in enumerate(bodies(q, m_ee=m_ee)):
        if rot is not None:
            M += rot
        if p is None or m == 0:
            continue
        J = np.column_stack([(bodies(q + h * e, m_ee=m_ee)[k][1] - bodies(q - h * e, m_ee=m_ee)[k][1]) / (2 * h)
                             for e in np.eye(3)])
        M += m * J.T @ J
    return M


def inverse_dynamics(q, qd, qdd, m_ee):
    q, qd, qdd = (np.asarray(x, float) for x in (q, qd, qdd))
    h = 1e-5
    dM = [(mass_matrix(q + h * e, m_ee) - mass_matrix(q - h * e, m_ee)) / (2 * h) for e in np.eye(3)]
    Mdot = sum(dM[k] * qd[k] for k in range(3))
    grad = np.array([qd @ dM[k] @ qd for k in range(3)])
    return mass_matrix(q, m_ee) @ qdd + Mdot @ qd - 0.5 * grad


@pytest.fixture
def ff(libfwcore):
    libfwcore.fw_ff_torque.restype = None
    libfwcore.fw_ff_reference_traj.restype = None
    libfwcore.fw_ff_reference_diff.restype = None
    return libfwcore


def c_torque(lib, q, qd, qdd, m_ee):
    g = Grav(int(9.81 * Q16), v3(MASSES, Q16), int(round(CASING * Q16)), int(round(m_ee * Q16)))
    f = Ff(v3(INERTIA, Q16))
    k = Kin(v3(LINKS, Q24), v3([-3.1415] * 3, Q28), v3([3.1415] * 3, Q28), int(-10 * Q24))
    out = I32x3()
    lib.fw_ff_torque(C.byref(g), C.byref(f), C.byref(k), v3(q, Q28), v3(qd, Q16), v3(qdd, Q16), out)
    return np.array(out[:]) / Q16


@pytest.mark.parametrize("m_ee", [0.01, 30.0])
def test_torque_matches_the_inverse_dynamics_oracle(ff, m_ee):
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(300):
        q = rng.uniform(-3.0, 3.0, 3)
        qd = rng.uniform(-2.0, 2.0, 3)
        qdd = rng.uniform(-10.0, 10.0, 3)
        want = inverse_dynamics(q, qd, qdd, m_ee)
        got = c_torque(ff, q, qd, qdd, m_ee)
        err = np.abs(got - want)
        assert np.all(err <= 2e-3 * np.abs(want).max() + 0.02), (q, qd, qdd, got, want)
        worst = max(worst, float(err.max()))
    print(f"\nworst |tau_C - tau_ref| = {worst:.4f} N*m (m_ee {m_ee} kg)")


def test_each_term_is_there(ff):
    """Inertia alone, then velocity alone (centrifugal of joint 1 on joint 2,
    of joint 0 on joints 1 and 2): each is what the oracle says, none is zero."""
    q = [0.3, 0.6, -1.2]
    for qd, qdd in (([0, 0, 0], [1.0, 2.0, 3.0]), ([0, 1.5, 0], [0, 0, 0]), ([1.5, 0, 0], [0, 0, 0]),
                    ([0, 1.0, 1.0], [0, 0, 0])):
        want = inverse_dynamics(q, qd, qdd, 30.0)
        got = c_torque(ff, q, qd, qdd, 30.0)
        assert np.abs(want).max() > 1.0
        assert np.allclose(got, want, atol=0.05, rtol=2e-3), (qd, qdd, got, want)


def quintic(dq, T, t):
    tau = t / T
    return (dq * 30 * tau ** 2 * (1 - tau) ** 2 / T, dq * 60 * tau * (1 - tau) * (1 - 2 * tau) / T ** 2)


def test_reference_of_the_quintic(ff):
    start, end, ticks, rate = [0.0, 0.6, -1.2], [0.5, -0.3, 2.0], 750, 1000
    dq = np.subtract(end, start)
    for elapsed in (0, 1, 100, 375, 600, 749, 750):
        t = Traj(v3(start, Q28), v3(end, Q28), ticks, elapsed)
        qd, qdd = I32x3(), I32x3()
        ff.fw_ff_reference_traj(C.byref(t), rate, qd, qdd)
        if elapsed in (0, 750):
            want_v = want_a = np.zeros(3) if elapsed == 750 else quintic(dq, ticks / rate, 0.0)
        v_ref, a_ref = quintic(dq, ticks / rate, elapsed / rate)
        if elapsed == 750:
            v_ref = a_ref = np.zeros(3)
        assert np.allclose(np.array(qd[:]) / Q16, v_ref, atol=1e-4)
        assert np.allclose(np.array(qdd[:]) / Q16, a_ref, atol=2e-3)
    t = Traj(v3(start, Q28), v3(end, Q28), 0, 0)            # no move: nothing
    qd, qdd = I32x3(), I32x3()
    ff.fw_ff_reference_traj(C.byref(t), rate, qd, qdd)
    assert qd[:] == [0, 0, 0] and qdd[:] == [0, 0, 0]


def test_reference_by_differences(ff):
    st = Diff()
    rate = 1000
    ts = np.arange(5) / rate
    qs = np.column_stack([0.1 + 0.5 * ts ** 2, 0.6 - 2.0 * ts, -1.2 + 3.0 * ts ** 2])
    got = []
    for q in qs:
        qd, qdd = I32x3(), I32x3()
        ff.fw_ff_reference_diff(C.byref(st), v3(q, Q28), rate, qd, qdd)
        got.append((np.array(qd[:]) / Q16, np.array(qdd[:]) / Q16))
    assert np.all(got[0][0] == 0) and np.all(got[0][1] == 0)     # nothing before two points
    assert np.all(got[1][1] == 0)
    assert np.allclose(got[4][0], (qs[4] - qs[3]) * rate, atol=1e-3)
    assert np.allclose(got[4][1], [1.0, 0.0, 6.0], atol=0.05)
    ff.fw_ff_diff_reset(C.byref(st))
    qd, qdd = I32x3(), I32x3()
    ff.fw_ff_reference_diff(C.byref(st), v3(qs[4], Q28), rate, qd, qdd)
    assert qd[:] == [0, 0, 0]
