"""fw_traj (quintic joint-space moves) against the closed-form profile."""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

pytestmark = pytest.mark.unit

Q16, Q28 = 1 << 16, 1 << 28
I3 = ctypes.c_int32 * 3


class Traj(ctypes.Structure):
    _fields_ = [("q_start", I3), ("q_end", I3), ("ticks", ctypes.c_uint32),
                ("elapsed", ctypes.c_uint32)]


@pytest.fixture
def lib(libfwcore):
    libfwcore.fw_traj_sample.restype = ctypes.c_bool
    libfwcore.fw_traj_ticks_for.restype = ctypes.c_uint32
    return libfwcore


def test_quintic_profile_and_endpoints(lib):
    q0 = np.array([0.1, -1.0, 2.0])
    q1 = np.array([-2.5, 1.2, -0.3])
    t = Traj()
    n = 1500
    lib.fw_traj_start(ctypes.byref(t), I3(*np.round(q0 * Q28).astype(int)),
                      I3(*np.round(q1 * Q28).astype(int)), n)
    out = I3()
    prev = q0
    for k in range(1, n + 1):
        moving = lib.fw_traj_sample(ctypes.byref(t), out)
        tau = k / n
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        want = q0 + (q1 - q0) * s
        got = np.array(out[:]) / Q28
        assert np.max(np.abs(got - want)) < 1e-7
        # never overshoots, monotonic per joint
        assert np.all((got - prev) * np.sign(q1 - q0) >= -1e-8)
        prev = got
        assert moving == (k < n)
    assert list(out) == list(np.round(q1 * Q28).astype(int))
    assert not lib.fw_traj_sample(ctypes.byref(t), out)


def test_duration_from_speed_limit(lib):
    a = I3(0, 0, 0)
    b = I3(0, int(3.0 * Q28), int(-1.0 * Q28))
    v = int(1.5 * Q16)
    ticks = lib.fw_traj_ticks_for(a, b, v, 0, 500, 1000)
    assert ticks == pytest.approx(1.875 * 3.0 / 1.5 * 1000, abs=2)
    # short moves take the minimum time
    c = I3(0, int(0.01 * Q28), 0)
    assert lib.fw_traj_ticks_for(a, c, v, 0, 500, 1000) == 500


@pytest.mark.parametrize("dq,v,acc", [(3.0, 1.5, 1.0), (1.0, 10.0, 5.0), (0.3, 1.5, 0.2)])
def test_duration_from_acceleration_limit(lib, dq, v, acc):
    a = I3(0, 0, 0)
    b = I3(0, 0, int(dq * Q28))
    ticks = lib.fw_traj_ticks_for(a, b, int(v * Q16), int(acc * Q16), 0, 1000)
    want = max(1.875 * dq / v, math.sqrt(5.7735 * dq / acc)) * 1000
    assert ticks == pytest.approx(want, rel=2e-3)
    # and the quintic sampled over that duration stays within the limits
    t = Traj()
    lib.fw_traj_start(ctypes.byref(t), a, b, ticks)
    out, qs = I3(), []
    while lib.fw_traj_sample(ctypes.byref(t), out):
        qs.append(out[2] / Q28)
    q = np.asarray(qs)
    vel = np.diff(q) * 1000
    # over 10-tick spans: the Q28 grid makes single-tick second differences noisy
    accel = (vel[10:] - vel[:-10]) / 0.010
    assert vel.max() <= v * 1.002
    assert np.abs(accel).max() <= acc * 1.01
