"""The spec grammar and the cost (no bus)."""

from __future__ import annotations

import pytest

from armproto import ArmhilError
from armtune.score import meets, parse_spec, spec_text, step_cost

pytestmark = pytest.mark.unit


def test_spec_parses_units():
    s = parse_spec("overshoot<=5%,settling<=500ms,sse<=0.5mrad,rise<=0.3s")
    assert s == {"overshoot_pct": 5.0, "settling_s": 0.5, "sse_mrad": 0.5, "rise_s": 0.3}
    assert parse_spec("sse<=20urad")["sse_mrad"] == pytest.approx(0.02)
    assert parse_spec(spec_text(s)) == s
    assert "seed" in parse_spec("seed,settling<=1s")


@pytest.mark.parametrize("bad", ["", "overshoot<5%", "speed<=1", "sse<=1kg", "settling<=-1s", "rise<=x"])
def test_bad_spec_is_one_clear_error(bad):
    with pytest.raises(ArmhilError):
        parse_spec(bad)


def step(**kw):
    m = {"kind": "step", "amplitude": 0.2, "window_s": 3.0, "status": "ok", "rise_s": 0.1,
         "overshoot_pct": 1.0, "settling_s": 0.3, "sse_mrad": 0.1, "saturated_ms": 1.0, "chatter_nm": 1.0}
    m.update(kw)
    return m


def test_cost_orders_responses_and_never_rewards_failure():
    spec = parse_spec("overshoot<=5%,settling<=0.5s,sse<=0.5mrad")
    good, slow, never = step(), step(settling_s=2.0), step(settling_s=None, rise_s=None)
    assert meets(good, spec) and not meets(slow, spec) and not meets(never, spec)
    assert step_cost(good, spec) < step_cost(slow, spec) < step_cost(never, spec)
    assert step_cost(step(chatter_nm=50.0), spec) > step_cost(good, spec)
    assert step_cost(step(saturated_ms=300.0), spec) > step_cost(good, spec)
    failed = step(status="failed")
    assert not meets(failed, spec)
    assert step_cost(failed, spec) > step_cost(never, spec)
