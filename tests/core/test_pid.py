"""fw_pid (firmware/core/src/pid.c) against a double-precision reference of
control_toolbox::Pid semantics, on the same quantised inputs."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

pytestmark = pytest.mark.unit

Q16, Q28, Q44 = 1 << 16, 1 << 28, 1 << 44


class PidCfg(ctypes.Structure):
    _fields_ = [("p_q16", ctypes.c_int32), ("i_q16", ctypes.c_int32), ("d_q16", ctypes.c_int32),
                ("i_clamp_nm_q16", ctypes.c_int32), ("effort_nm_q16", ctypes.c_int32),
                ("d_alpha_q16", ctypes.c_int32), ("d_on_measurement", ctypes.c_bool)]


class PidState(ctypes.Structure):
    _fields_ = [("i_term_nm_q44", ctypes.c_int64), ("prev_error_rad_q28", ctypes.c_int32),
                ("prev_position_rad_q28", ctypes.c_int32), ("d_filt_rad_q44", ctypes.c_int64),
                ("primed", ctypes.c_bool), ("saturated", ctypes.c_bool)]


@pytest.fixture
def pid(libfwcore):
    libfwcore.fw_pid_step.restype = ctypes.c_int32
    libfwcore.fw_pid_step.argtypes = [ctypes.POINTER(PidCfg), ctypes.POINTER(PidState),
                                      ctypes.c_int32, ctypes.c_int32, ctypes.c_int32,
                                      ctypes.c_uint32]
    libfwcore.fw_pid_alpha_q16.restype = ctypes.c_int32
    return libfwcore


def make_cfg(p, i, d, i_clamp, effort, alpha_q16=Q16, d_on_measurement=False):
    return PidCfg(*(round(v * Q16) for v in (p, i, d, i_clamp, effort)), alpha_q16,
                  d_on_measurement)


class RefPid:
    """The reference: same algorithm in doubles (conditional-integration anti-windup)."""

    def __init__(self, p, i, d, i_clamp, effort, alpha=1.0, d_on_measurement=False):
        self.p, self.i, self.d, self.i_clamp, self.effort = p, i, d, i_clamp, effort
        self.alpha, self.d_on_meas = alpha, d_on_measurement
        self.i_term, self.prev, self.prev_q, self.primed, self.sat = 0.0, 0.0, 0.0, False, False
        self.df = 0.0

    def step(self, sp, q, rate, ff=0.0):
        e = sp - q
        raw_de = (-(q - self.prev_q) if self.d_on_meas else (e - self.prev)) if self.primed else 0.0
        self.df += self.alpha * (raw_de - self.df)
        de = self.df
        di = self.i * e / rate
        p_term = self.p * e
        winding = self.sat and ((di > 0) == (self.i_term + p_term > 0))
        if not winding:
            self.i_term = min(max(self.i_term + di, -self.i_clamp), self.i_clamp)
        raw = p_term + self.i_term + self.d * de * rate + ff
        out = min(max(raw, -self.effort), self.effort)
        self.sat = out != raw
        self.prev, self.prev_q, self.primed = e, q, True
        return out


GAINS = [(200, 0, 400, 0), (1600, 400, 800, 100), (1000, 0, 500, 0), (25600, 0, 1600, 0),
         (10000, 900, 1000, 1000), (6000, 2000, 1000, 200)]


@pytest.mark.parametrize("gains", GAINS)
def test_matches_double_reference(pid, gains):
    rng = np.random.default_rng(sum(gains))
    cfg = make_cfg(*gains, effort=3000)
    st = PidState()
    ref = RefPid(*(round(g * Q16) / Q16 for g in gains), effort=3000)
    rate = 1000
    # a smooth set point and a noisy lagging position, both on the Q28 grid
    t = np.arange(3000) / rate
    sp = np.round((0.8 * np.sin(2.1 * t) + 0.3 * np.sin(7.3 * t)) * Q28).astype(np.int64)
    q = np.round((0.8 * np.sin(2.1 * t - 0.05) + rng.normal(0, 1e-3, t.size)) * Q28).astype(np.int64)
    worst = 0.0
    for k in range(t.size):
        got = pid.fw_pid_step(cfg, st, int(sp[k]), int(q[k]), 0, rate) / Q16
        want = ref.step(sp[k] / Q28, q[k] / Q28, rate)
        worst = max(worst, abs(got - want))
    # output rounding to Q16 (half an LSB) plus the integrator's Q44 truncation
    assert worst <= 2.0 / Q16, worst


def test_saturates_at_the_effort_limit_and_does_not_wind_up(pid):
    cfg = make_cfg(1000, 5000, 100, 2000, effort=50)
    st = PidState()
    # blocked joint: position stuck at 0, set point at 1 rad, for 5 s
    outs = [pid.fw_pid_step(cfg, st, Q28, 0, 0, 1000) / Q16 for _ in range(5000)]
    assert max(abs(o) for o in outs) <= 50.0 + 1.0 / Q16
    assert st.saturated
    # conditional integration: while saturated the integral stopped growing
    # (p alone saturates here, so it never started)
    assert abs(st.i_term_nm_q44 / Q44) < 10.0
    # release: error reverses, the output leaves saturation at once
    out = pid.fw_pid_step(cfg, st, 0, int(0.05 * Q28), 0, 1000) / Q16
    assert out < 0


def test_integral_clamp_and_zero_clamp_disables_integral(pid):
    st = PidState()
    cfg = make_cfg(0, 1000, 0, 5, effort=3000)
    for _ in range(2000):
        out = pid.fw_pid_step(cfg, st, int(0.1 * Q28), 0, 0, 1000)
    assert out / Q16 == pytest.approx(5.0, abs=1e-4)  # clamped at i_clamp
    st = PidState()
    cfg = make_cfg(0, 1000, 0, 0, effort=3000)      # ros_control: i_clamp 0 -> no integral
    for _ in range(100):
        out = pid.fw_pid_step(cfg, st, int(0.1 * Q28), 0, 0, 1000)
    assert out == 0


def test_no_derivative_kick_on_first_step(pid):
    st = PidState()
    cfg = make_cfg(0, 0, 1000, 0, effort=3000)
    assert pid.fw_pid_step(cfg, st, int(0.5 * Q28), 0, 0, 1000) == 0
    # second step with the same error: still no change, no D output
    assert pid.fw_pid_step(cfg, st, int(0.5 * Q28), 0, 0, 1000) == 0


@pytest.mark.parametrize("cutoff_hz,d_on_meas", [(50, False), (20, True), (0, True)])
def test_filtered_derivative_and_d_on_measurement_match_reference(pid, cutoff_hz, d_on_meas):
    rate = 1000
    alpha_q16 = pid.fw_pid_alpha_q16(cutoff_hz, rate)
    w = 2 * np.pi * cutoff_hz / rate
    assert alpha_q16 == (Q16 if cutoff_hz == 0 else pytest.approx(w / (1 + w) * Q16, abs=2))
    gains = (1600, 400, 800, 100)
    cfg = make_cfg(*gains, effort=3000, alpha_q16=alpha_q16, d_on_measurement=d_on_meas)
    st = PidState()
    ref = RefPid(*(round(g * Q16) / Q16 for g in gains), effort=3000, alpha=alpha_q16 / Q16,
                 d_on_measurement=d_on_meas)
    rng = np.random.default_rng(cutoff_hz)
    worst = 0.0
    for k in range(3000):
        sp = int(round((0.5 if k > 1000 else 0.0) * Q28))       # a set-point step at 1 s
        q = int(round((0.4 * np.sin(k / 300) + rng.normal(0, 2e-4)) * Q28))
        got = pid.fw_pid_step(cfg, st, sp, q, 0, rate) / Q16
        want = ref.step(sp / Q28, q / Q28, rate)
        worst = max(worst, abs(got - want))
    # filter state in Q44 per tick, truncated to Q36 for the product: a few LSB
    assert worst <= 8.0 / Q16, worst


def test_d_on_measurement_has_no_kick_on_a_set_point_step(pid):
    for d_on_meas, kicks in ((False, True), (True, False)):
        cfg = make_cfg(0, 0, 1000, 0, effort=3000, d_on_measurement=d_on_meas)
        st = PidState()
        pid.fw_pid_step(cfg, st, 0, 0, 0, 1000)
        out = pid.fw_pid_step(cfg, st, int(0.1 * Q28), 0, 0, 1000) / Q16
        assert (abs(out) > 1000) == kicks  # d * 0.1 rad / 1 ms = 100 kN*m, saturated


def test_feed_forward_is_added_before_saturation(pid):
    cfg = make_cfg(100, 0, 0, 0, effort=50)
    st = PidState()
    assert pid.fw_pid_step(cfg, st, int(0.1 * Q28), 0, 20 * Q16, 1000) / Q16 == pytest.approx(30, abs=1e-4)
    assert pid.fw_pid_step(cfg, st, int(0.1 * Q28), 0, 45 * Q16, 1000) / Q16 == pytest.approx(50, abs=1e-4)


def test_gain_change_is_bumpless(pid):
    """Changing i mid-run does not move the output by itself: the integrator
    holds torque, not the error integral."""
    cfg = make_cfg(1000, 500, 100, 500, effort=3000)
    st = PidState()
    for _ in range(1000):
        pid.fw_pid_step(cfg, st, int(0.05 * Q28), 0, 0, 1000)
    before = pid.fw_pid_step(cfg, st, int(0.05 * Q28), 0, 0, 1000) / Q16
    cfg.i_q16 = 5000 * Q16
    after = pid.fw_pid_step(cfg, st, int(0.05 * Q28), 0, 0, 1000) / Q16
    # the only change is one tick of the new i: 5000 * 0.05 / 1000 = 0.25 N*m
    assert after - before == pytest.approx(5000 * 0.05 / 1000 - 500 * 0.05 / 1000 + 500 * 0.05 / 1000, abs=1e-3)
