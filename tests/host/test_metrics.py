"""armhil.metrics against closed-form second-order step responses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armhil.metrics import step_metrics

pytestmark = pytest.mark.unit


def second_order(zeta, wn, t):
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), underdamped."""
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    return 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)


@pytest.mark.parametrize("zeta,wn", [(0.2, 10.0), (0.5, 4.0), (0.7, 20.0)])
def test_overshoot_rise_settling_of_a_second_order_system(zeta, wn):
    t = np.arange(0, 20, 1e-4)
    y = 0.3 + 0.5 * second_order(zeta, wn, t)          # step from 0.3 to 0.8
    m = step_metrics(t, y, 0.0, 0.3, 0.8)
    want_os = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert m.overshoot_pct == pytest.approx(want_os, rel=1e-3)
    # settling: the last time the envelope-bounded response leaves the 2 % band,
    # never later than the envelope bound -ln(0.02 sqrt(1-zeta^2))/(zeta wn)
    bound = -math.log(0.02 * math.sqrt(1 - zeta**2)) / (zeta * wn)
    assert 0.5 * bound < m.settling_time_s <= bound
    # rise time 10-90 %, checked against a direct numeric inversion
    n = second_order(zeta, wn, t)
    t10, t90 = t[np.argmax(n >= 0.1)], t[np.argmax(n >= 0.9)]
    assert m.rise_time_s == pytest.approx(t90 - t10, abs=2e-4)
    assert m.steady_state_error < 1e-6


def test_first_order_lag_no_overshoot_and_steady_state_error():
    t = np.arange(0, 5, 1e-3)
    tau = 0.2
    y = 0.95 * (1 - np.exp(-t / tau))                   # settles 5 % short of 1
    m = step_metrics(t, y, 0.0, 0.0, 1.0)
    assert m.overshoot_pct == 0.0
    # 10 % and 90 % of the step, of a response whose final value is 0.95
    t10 = -tau * math.log(1 - 0.1 / 0.95)
    t90 = -tau * math.log(1 - 0.9 / 0.95)
    assert m.rise_time_s == pytest.approx(t90 - t10, abs=2e-3)
    assert m.steady_state_error == pytest.approx(0.05, abs=1e-4)
    assert m.settling_time_s is None                    # never within 2 % of 1.0


def test_negative_steps_and_delayed_step():
    t = np.arange(0, 10, 1e-3)
    resp = second_order(0.5, 5.0, np.clip(t - 1.0, 0, None))
    y = 1.0 - 0.4 * resp                                # step down by 0.4 at t = 1 s
    m = step_metrics(t, y, 1.0, 1.0, 0.6)
    assert m.overshoot_pct == pytest.approx(100 * math.exp(-0.5 * math.pi / math.sqrt(0.75)), rel=1e-2)
    assert m.step == pytest.approx(-0.4)


def test_bad_input_is_refused():
    with pytest.raises(ValueError):
        step_metrics([0, 1], [0, 1], 0, 0, 1)
    with pytest.raises(ValueError):
        step_metrics(np.arange(20), np.zeros(20), 0, 0.5, 0.5)
