"""The seed's Table 2 on the plant: for each joint, the direction of change it
predicts. More d -> less overshoot; more i -> less steady-state error; more p
-> shorter rise time. On the rig (deterministic lockstep, one for the
module): gains set over CAN (PARAM_SET), steps commanded through the
firmware, metrics from the traced set point and the measured position, as
`armctl step` computes them (helpers.rig.step_response). Gravity
compensation is off so that joints 1 and 2 carry a real steady disturbance."""

from __future__ import annotations

import pytest

from armrig import Rig
from helpers.rig import step_response

pytestmark = pytest.mark.stack

# (low, high) of the varied gain; the others fixed. Chosen so that the low
# setting shows the effect (an underdamped d baseline, a gravity offset for i)
# and the high one stays inside the loop's stability at 1 kHz.
P_CASES = {0: ((1000, 3000), 0, 300), 1: ((4000, 12000), 0, 1000), 2: ((2000, 6000), 0, 500)}
D_CASES = {0: (3000, (100, 300)), 1: (4000, (100, 400)), 2: (2000, (60, 250))}
I_CASES = {0: (1000, 300, (0, 1000), 5), 1: (4000, 1000, (0, 2000), 20), 2: (2000, 500, (0, 1000), 5)}

REPORT = []


@pytest.fixture(scope="module")
def tuned_rig():
    with Rig() as rig:
        rig.enable()
        a = rig.set_param("gravity_comp", 0, joint=0)
        assert a.result == "ok" and a.value == 0
        yield rig
    print("\n".join(["", "joint gain  value  rise_s  overshoot_%  settling_s  sse_mrad"] + REPORT))


def experiment(rig, joint, p, i, d, i_clamp, amplitude, duration=3.0):
    # disable + enable: hold where the arm is, integrator reset
    rig.disable()
    rig.enable()
    for name, v in (("p", p), ("i", i), ("d", d), ("i_clamp", i_clamp)):
        a = rig.set_param(name, v, joint=joint)
        assert a.result == "ok" and a.value == pytest.approx(v, abs=1e-4)
    return step_response(rig, joint, amplitude, duration)


def record(joint, gain, value, m):
    REPORT.append(f"{joint:5} {gain:4} {value:6g}  {m.rise_time_s or float('nan'):.3f}  "
                  f"{m.overshoot_pct:10.2f}  {m.settling_time_s or float('nan'):10.3f}  "
                  f"{m.steady_state_error * 1e3:8.3f}")


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_more_p_shortens_rise_time(tuned_rig, joint):
    (lo, hi), i, d = P_CASES[joint]
    m_lo = experiment(tuned_rig, joint, lo, i, d, 0, 0.2)
    m_hi = experiment(tuned_rig, joint, hi, i, d, 0, -0.2)
    record(joint, "p", lo, m_lo)
    record(joint, "p", hi, m_hi)
    assert m_hi.rise_time_s < m_lo.rise_time_s


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_more_d_reduces_overshoot(tuned_rig, joint):
    p, (lo, hi) = D_CASES[joint]
    m_lo = experiment(tuned_rig, joint, p, 0, lo, 0, 0.2)
    m_hi = experiment(tuned_rig, joint, p, 0, hi, 0, -0.2)
    record(joint, "d", lo, m_lo)
    record(joint, "d", hi, m_hi)
    assert m_lo.overshoot_pct > 2.0          # the baseline really overshoots
    assert m_hi.overshoot_pct < m_lo.overshoot_pct


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_more_i_reduces_steady_state_error(tuned_rig, joint):
    p, d, (lo, hi), clamp = I_CASES[joint]
    m_lo = experiment(tuned_rig, joint, p, lo, d, clamp, 0.2, duration=6.0)
    m_hi = experiment(tuned_rig, joint, p, hi, d, clamp, -0.2, duration=6.0)
    record(joint, "i", lo, m_lo)
    record(joint, "i", hi, m_hi)
    assert m_hi.steady_state_error < m_lo.steady_state_error
