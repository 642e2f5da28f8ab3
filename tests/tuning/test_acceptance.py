"""The acceptance rule of armctl tune (no bus): a candidate's step against
the seed's same step, metric by metric, and the exit code a script reads."""

from __future__ import annotations

import pytest

from armtune.cli import EXIT_IMPROVED, EXIT_KEPT_SEED, EXIT_SPEC_NOT_MET, exit_code
from armtune.tuner import TIE, acceptance, judge, overshoot_allowance, verdict
from armtune.score import parse_spec

pytestmark = pytest.mark.unit

SEED = {"status": "ok", "rise_s": 0.18, "overshoot_pct": 2.0, "settling_s": 0.62, "sse_mrad": 1.4}


def step(**kw):
    return {**SEED, **kw}


def metrics(worse):
    return [w["metric"] for w in worse]


def test_equal_is_no_worse_and_not_better():
    assert judge(step(), SEED, 5.0) == ([], [])
    # differences the sensor does not resolve are ties
    tie = step(rise_s=0.18 + TIE["rise_s"] / 2, sse_mrad=1.4 + TIE["sse_mrad"] / 2)
    assert judge(tie, SEED, 5.0) == ([], [])


def test_each_metric_blocks_on_its_own():
    for key, v in (("rise_s", 0.2), ("settling_s", 0.7), ("sse_mrad", 1.5)):
        worse, better = judge(step(**{key: v}), SEED, 5.0)
        assert worse == [{"metric": key, "seed": SEED[key], "candidate": v}] and better == []


def test_overshoot_within_the_allowance_counts_as_no_worse():
    assert judge(step(overshoot_pct=4.9), SEED, 5.0)[0] == []
    assert metrics(judge(step(overshoot_pct=5.1), SEED, 5.0)[0]) == ["overshoot_pct"]
    # above the allowance, no more than the seed's own is still no worse
    assert judge(step(overshoot_pct=12.0), step(overshoot_pct=12.0), 5.0)[0] == []
    assert metrics(judge(step(overshoot_pct=12.5), step(overshoot_pct=12.0), 5.0)[0]) == ["overshoot_pct"]
    assert overshoot_allowance(parse_spec("seed")) == 5.0
    assert overshoot_allowance(parse_spec("overshoot<=20%,settling<=1s")) == 20.0


def test_never_happening_where_the_seed_did_is_worse_and_the_reverse_better():
    worse, _ = judge(step(settling_s=None), SEED, 5.0)
    assert worse == [{"metric": "settling_s", "seed": 0.62, "candidate": None}]
    _, better = judge(SEED, step(settling_s=None, rise_s=None), 5.0)
    assert better == ["rise_s", "settling_s"]
    assert judge(step(settling_s=None), step(settling_s=None), 5.0) == ([], [])


def test_a_failed_step_is_worse_than_one_that_ran():
    assert metrics(judge(step(status="failed"), SEED, 5.0)[0]) == ["status"]


def test_improved_needs_every_gc_setting_no_worse_and_one_better():
    seed = [{**SEED, "gravity_comp": True}, {**SEED, "gravity_comp": False}]
    faster_on = [{**SEED, "gravity_comp": True, "settling_s": 0.4}, {**SEED, "gravity_comp": False}]
    a = acceptance(faster_on, seed, 5.0)
    assert a["ok"] and a["improved"] and a["better"] == [{"gravity_comp": True, "metric": "settling_s"}]
    worse_off = [faster_on[0], {**SEED, "gravity_comp": False, "sse_mrad": 9.0}]
    a = acceptance(worse_off, seed, 5.0)
    assert not a["ok"] and not a["improved"]
    assert a["worse"] == [{"gravity_comp": False, "metric": "sse_mrad", "seed": 1.4, "candidate": 9.0}]
    assert not acceptance(faster_on[:1], seed, 5.0)["ok"]        # a setting missing is not judged ok
    assert not acceptance(seed, seed, 5.0)["improved"]            # the seed itself: no change


def test_verdict_judges_only_the_settings_asked_for():
    rows = [{"joint": 1, "gravity_comp": True, "tuned": step(), "seed": SEED},
            {"joint": 1, "gravity_comp": False, "tuned": step(sse_mrad=30.0), "seed": SEED}]
    assert not verdict(rows, [True, False], [1])["all_ok"]
    v = verdict(rows, [True], [1])
    assert v["all_ok"] and not v["cases"][1]["ok"] and not v["cases"][1]["judged"]


def test_exit_codes():
    def report(*joints):
        return {"joints": [{"kept_seed": k, "meets_bounds": m} for k, m in joints]}
    assert exit_code(report((False, True), (False, True))) == EXIT_IMPROVED == 0
    assert exit_code(report((False, True), (False, False))) == EXIT_SPEC_NOT_MET == 1
    assert exit_code(report((False, True), (True, False))) == EXIT_KEPT_SEED == 3
