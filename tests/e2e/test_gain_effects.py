"""The seed's Table 2 on the plant: for each joint, the direction of change it
predicts. More d -> less overshoot; more i -> less steady-state error; more p
-> shorter rise time. Gains are set over CAN (PARAM_SET), steps commanded
through the firmware, metrics computed from the traced set point and the
measured position. Gravity compensation is off so that joints 1 and 2 carry
a real steady disturbance."""

from __future__ import annotations

import pytest

from armproto.bus import open_bus
from armhil.client import send_command, set_param
from armhil.launch import Stack
from armhil.stepresp import run_step

# (low, high) of the varied gain; the others fixed. Chosen so that the low
# setting shows the effect (an underdamped d baseline, a gravity offset for i)
# and the high one stays inside the loop's stability at 1 kHz.
P_CASES = {0: ((1000, 3000), 0, 300), 1: ((4000, 12000), 0, 1000), 2: ((2000, 6000), 0, 500)}
D_CASES = {0: (3000, (100, 300)), 1: (4000, (100, 400)), 2: (2000, (60, 250))}
I_CASES = {0: (1000, 300, (0, 1000), 5), 1: (4000, 1000, (0, 2000), 20), 2: (2000, 500, (0, 1000), 5)}

REPORT = []


@pytest.fixture(scope="module")
def tuned_stack(tmp_path_factory):
    import random
    channel = f"239.74.{random.randint(0, 255)}.{random.randint(1, 254)}"
    stack = Stack(lockstep=True, channel=channel, log_dir=tmp_path_factory.mktemp("tuning"))
    bus = open_bus(stack.interface, stack.channel)
    try:
        stack.start(bus)
        r = set_param(bus, stack.node, 0, "gravity_comp", 0)
        assert r["result"] == "ok" and r["value"] == 0
        yield stack, bus
    finally:
        stack.stop()
        bus.shutdown()
        print("\n".join(["", "joint gain  value  rise_s  overshoot_%  settling_s  sse_mrad"] + REPORT))


def experiment(stack, bus, joint, p, i, d, i_clamp, amplitude, duration=3.0):
    # disable + enable: hold where the arm is, integrator reset
    assert send_command(bus, stack.node, "disable")["result"] == "ok"
    assert send_command(bus, stack.node, "enable")["result"] == "ok"
    for name, v in (("p", p), ("i", i), ("d", d), ("i_clamp", i_clamp)):
        r = set_param(bus, stack.node, joint, name, v)
        assert r["result"] == "ok" and r["value"] == pytest.approx(v, abs=1e-4)
    return run_step(bus, stack.node, joint, amplitude, duration).metrics


def record(joint, gain, value, m):
    REPORT.append(f"{joint:5} {gain:4} {value:6g}  {m.rise_time_s or float('nan'):.3f}  "
                  f"{m.overshoot_pct:10.2f}  {m.settling_time_s or float('nan'):10.3f}  "
                  f"{m.steady_state_error * 1e3:8.3f}")


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_more_p_shortens_rise_time(tuned_stack, joint):
    stack, bus = tuned_stack
    (lo, hi), i, d = P_CASES[joint]
    m_lo = experiment(stack, bus, joint, lo, i, d, 0, 0.2)
    m_hi = experiment(stack, bus, joint, hi, i, d, 0, -0.2)
    record(joint, "p", lo, m_lo)
    record(joint, "p", hi, m_hi)
    assert m_hi.rise_time_s < m_lo.rise_time_s


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_more_d_reduces_overshoot(tuned_stack, joint):
    stack, bus = tuned_stack
    p, (lo, hi) = D_CASES[joint]
    m_lo = experiment(stack, bus, joint, p, 0, lo, 0, 0.2)
    m_hi = experiment(stack, bus, joint, p, 0, hi, 0, -0.2)
    record(joint, "d", lo, m_lo)
    record(joint, "d", hi, m_hi)
    assert m_lo.overshoot_pct > 2.0          # the baseline really overshoots
    assert m_hi.overshoot_pct < m_lo.overshoot_pct


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_more_i_reduces_steady_state_error(tuned_stack, joint):
    stack, bus = tuned_stack
    p, d, (lo, hi), clamp = I_CASES[joint]
    m_lo = experiment(stack, bus, joint, p, lo, d, clamp, 0.2, duration=6.0)
    m_hi = experiment(stack, bus, joint, p, hi, d, clamp, -0.2, duration=6.0)
    record(joint, "i", lo, m_lo)
    record(joint, "i", hi, m_hi)
    assert m_hi.steady_state_error < m_lo.steady_state_error
