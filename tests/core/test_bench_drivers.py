"""The C benchmark drivers run on the configuration armfw boots with (every
watchdog on) and finish cleanly: a benchmark that faults measures nothing.
Only behaviour is checked here; the figures are `make bench`'s."""

from __future__ import annotations

import json
import subprocess

import pytest

from helpers import built

pytestmark = pytest.mark.unit


def test_bench_tick_runs_its_moves_without_a_fault():
    exe = built("bench_tick", "make test-builds builds it (mk/bench.mk)")
    r = subprocess.run([str(exe), "20000"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["steps"] == 20000
    assert all(out[k] > 0 for k in ("step_ns", "lockstep_ns", "goal_ns")), out


# ---- the Python drivers: they run and their JSON has its keys -----------------

import os  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "bench"
PY = sys.executable


def test_plant_only_prints_its_rate():
    r = subprocess.run([PY, str(BENCH / "plant_only.py"), "--seconds", "0.3"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["ticks_per_s"] > 0 and out["us_per_tick"] > 0 and out["ticks"] >= 1000


@pytest.mark.stack
def test_bench_loop_writes_every_ratio(tmp_path):
    if os.environ.get("ARMHIL_NETNS") != "1":
        pytest.fail("run through `make test` (the bench's stacks need the private namespace)")
    out = tmp_path / "bench.json"
    r = subprocess.run([PY, str(BENCH / "bench.py"), "--only", "loop,busload", "--rounds", "1",
                        "--seconds", "0.6", "--warmup", "0.3", "--json", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    j = json.loads(out.read_text())
    for k in ("plant_only_ticks_per_s", "baseline_ticks_per_s", "lockstep_ticks_per_s",
              "lockstep_traced_ticks_per_s", "lockstep_to_ceiling", "traced_to_ceiling",
              "traced_to_baseline", "lockstep_to_baseline", "failed_sections"):
        assert k in j, k
    assert j["failed_sections"] == {}, j["failed_sections"]
    assert j["plant_only_ticks_per_s"] > 0 and j["lockstep_ticks_per_s"] > 0
    assert j["detail"]["loop"]["per_round"][0]["lockstep_to_ceiling"] is not None
    assert "lockstep_ticks_per_s" in r.stdout            # the table was printed


def test_a_failing_section_is_a_row_and_the_json_is_still_written(tmp_path, monkeypatch):
    sys.path.insert(0, str(BENCH))
    try:
        import bench
    finally:
        sys.path.remove(str(BENCH))

    def broken(args):
        raise bench.BenchError("the plant did not write its figures: plant.json is missing")

    monkeypatch.setattr(bench, "sec_kin", broken)
    out = tmp_path / "bench.json"
    assert bench.main(["--only", "kin,busload", "--json", str(out)]) == 0
    j = json.loads(out.read_text())
    assert "plant.json is missing" in j["failed_sections"]["kin"]
    assert j["detail"]["busload"]["computed_pct"] > 0          # the next section still ran
    assert "FAILED" in bench.table(j["detail"])


def test_a_child_that_wrote_nothing_is_named_with_its_exit(tmp_path):
    sys.path.insert(0, str(BENCH))
    try:
        import bench
    finally:
        sys.path.remove(str(BENCH))
    p = subprocess.Popen([PY, "-c", "raise SystemExit(3)"])
    p.wait()
    with pytest.raises(bench.BenchError, match="missing; exit code 3"):
        bench.stats_of("plant", tmp_path / "plant.json", p)
    (tmp_path / "plant.json").write_text("")
    with pytest.raises(bench.BenchError, match="empty"):
        bench.stats_of("plant", tmp_path / "plant.json", p)
