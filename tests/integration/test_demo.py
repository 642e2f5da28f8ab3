"""`make demo` as a user runs it: goals in, summary JSON and a Rerun recording out."""

from __future__ import annotations

import collections
import json
import os
import subprocess
import sys

from armhil import ROOT


def run_demo(tmp_path, bus_channel, goals_text, *extra):
    interface, channel = bus_channel
    goals = tmp_path / "goals.csv"
    goals.write_text(goals_text)
    summary, rrd = tmp_path / "summary.json", tmp_path / "demo.rrd"
    env = dict(os.environ, ARMHIL_INTERFACE=interface, ARMHIL_CHANNEL=channel)
    r = subprocess.run([sys.executable, "-m", "armhil.stack", "demo", "--goals", str(goals),
                        "--summary", str(summary), "--rrd", str(rrd), *extra],
                       capture_output=True, text=True, env=env, timeout=300, cwd=ROOT)
    return r, summary, rrd


def test_demo_summary_and_recording(tmp_path, bus_channel):
    r, summary, rrd = run_demo(tmp_path, bus_channel, "1.2,0.5,1.4\n3,1,1\n\n-0.5,1.2,1.5\n")
    assert r.returncode == 0, r.stdout + r.stderr
    goals = json.loads(summary.read_text())["goals"]
    assert [g["goal"] for g in goals] == [[1.2, 0.5, 1.4], [3.0, 1.0, 1.0], [-0.5, 1.2, 1.5]]
    assert [g["status"] for g in goals] == ["reached", "rejected", "reached"]
    for g in (goals[0], goals[2]):
        assert set(g) == {"goal", "status", "reason", "error_mm", "time_s"}
        assert g["reason"] is None and 0 <= g["error_mm"] <= 2.0 and 0 < g["time_s"] <= 5.0
    assert goals[1]["reason"] == "outside_outer_shell"
    assert goals[1]["error_mm"] is None and goals[1]["time_s"] is None

    from rerun.chunk import RrdReader
    rows = collections.Counter()
    for chunk in RrdReader(str(rrd)).stream().to_chunks():
        rows[str(chunk.entity_path)] += chunk.num_rows
    for j in range(3):
        assert rows[f"/arm/joint_{j}/measured"] > 1000
        assert rows[f"/arm/joint_{j}/set_point"] > 500
    assert rows["/world/ee_trail"] > 100          # entity paths: host/armhil/trace_blueprint.py


def test_demo_fails_when_a_goal_does_not_finish(tmp_path, bus_channel):
    r, summary, _ = run_demo(tmp_path, bus_channel, "1.2,0.5,1.4\n", "--goal-timeout", "0.001")
    assert r.returncode == 1
    assert json.loads(summary.read_text())["goals"][0]["status"] == "timeout"


def test_demo_rejects_a_malformed_goals_file(tmp_path, bus_channel):
    r, summary, _ = run_demo(tmp_path, bus_channel, "1.2,0.5\n")
    assert r.returncode == 2
    assert "goals.csv:1: expected three finite numbers" in r.stderr
    assert not summary.exists()
