"""make bench's Python drivers (bench/) run and say what failed: a section
that fails is a row and the JSON is still written, a child that wrote
nothing is named with its exit code. Only behaviour is checked here; the
figures are `make bench`'s."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from helpers import ROOT

pytestmark = pytest.mark.unit

BENCH = ROOT / "bench"
PY = sys.executable


def test_plant_only_prints_its_rate():
    r = subprocess.run([PY, str(BENCH / "plant_only.py"), "--seconds", "0.3"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["ticks_per_s"] > 0 and out["us_per_tick"] > 0 and out["ticks"] >= 1000


def test_a_failing_section_is_a_row_and_the_json_is_still_written(tmp_path, monkeypatch):
    sys.path.insert(0, str(BENCH))
    try:
        import bench
    finally:
        sys.path.remove(str(BENCH))

    def broken(args):
        raise bench.BenchError("the plant did not write its figures: plant.json is missing")

    ran = []

    def next_one(args):
        ran.append(True)
        return {"computed_pct": 12.5, "computed_exact_pct": 11.0, "computed_frames_per_s": 7000}

    monkeypatch.setattr(bench, "sec_kin", broken)
    monkeypatch.setattr(bench, "sec_busload", next_one)       # (the real one takes ~10 s)
    out = tmp_path / "bench.json"
    assert bench.main(["--only", "kin,busload", "--json", str(out)]) == 0
    j = json.loads(out.read_text())
    assert "plant.json is missing" in j["failed_sections"]["kin"]
    assert ran and j["detail"]["busload"]["computed_pct"] == 12.5   # the next section still ran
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
