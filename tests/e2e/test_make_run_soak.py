"""`make run` a user can leave open: it holds still for 10 s of paced
lockstep, and survives a busy machine for a simulated minute, paced and in
free-running real time (the soak tier: each runs for its length of wall
time). What it says, and one stack per run: test_make_run.py.

Everything here measures the real stack from the frames on its bus
(tests/helpers/bus_stats.py) and from what `make run` prints; simulated
ticks, not wall time, decide how long a check runs. The figures go to
build/test-figures/ for the record."""

from __future__ import annotations

import json
import re

import pytest

from armproto import config
from helpers.makerun import BUS_STATS, ROOT

pytestmark = pytest.mark.soak

FIGURES = ROOT / "build" / "test-figures"
HOLD_TICKS = 10_000          # 10 s of simulated time at 1 kHz
LOAD_TICKS = 60_000          # 60 s
HOLD_MRAD = 1.0


def effort_nm() -> float:
    return min(config.robot()["limits"]["effort_nm"])


def record(name: str, figures: dict) -> None:
    FIGURES.mkdir(parents=True, exist_ok=True)
    (FIGURES / f"{name}.json").write_text(json.dumps(figures, indent=1) + "\n")


def summary(output: str) -> dict:
    """The figures of make run's closing line."""
    m = re.search(r"stopped after ([\d.]+) s simulated in ([\d.]+) s \(real-time factor (?:>= )?([\d.]+)"
                  r"(?: over the plant's [\d.]+ s of reported windows, lowest (?:>= )?([\d.]+)"
                  r"| \(simulated / wall time\))\); faults: ([^;]+); firmware deadline misses (\d+); "
                  r"plant late ticks (\d+), slips (\d+)", output)
    assert m, f"no closing summary in:\n{output}"
    return {"sim_s": float(m[1]), "wall_s": float(m[2]), "rtf": float(m[3]),
            "rtf_lowest": float(m[4]) if m[4] else None, "faults": m[5],
            "firmware_deadline_misses": int(m[6]), "plant_late_ticks": int(m[7]),
            "plant_slips": int(m[8])}


def assert_held_still(stats: dict, ticks: int):
    assert stats["encoder_frames"] >= ticks
    for j, r in enumerate(stats["q_range_rad"]):
        assert r is not None and r * 1000 <= HOLD_MRAD, f"joint {j} moved {r * 1000:.3f} mrad"
    assert max(stats["tau_max_nm"]) < effort_nm()
    assert stats["ticks_at_effort_limit"] == 0
    assert stats["states"] == ["ENABLED"] and stats["faults"] == ["NONE"]


def test_default_mode_holds_the_arm_still(make_run):
    """10 s of simulated holding at home in make run's default mode: every
    joint within 1 mrad, torque never at the effort limit, no fault."""
    run = make_run("hold")
    stats = run.stats(HOLD_TICKS)
    out = run.stop()
    assert "paced lockstep" in out
    assert {p["mode"] for p in stats["plant"]} == {"PACED"}
    assert_held_still(stats, HOLD_TICKS)
    record("hold", {"q_range_mrad": [r * 1000 for r in stats["q_range_rad"]],
                    "tau_max_nm": stats["tau_max_nm"], **summary(out)})


@pytest.mark.parametrize("loops", [1, 2])
def test_default_mode_under_a_busy_loop_reaches_a_goal_without_faults(make_run, busy_loops, loops):
    """60 s of simulated time with CPU-bound processes beside the stack: the
    goal from a second terminal is reached, nothing faults, the arm holds in
    between; the achieved real-time factor is what the load costs."""
    busy_loops(loops)
    run = make_run(f"load{loops}")
    watcher = run.popen(*BUS_STATS, "--ticks", str(LOAD_TICKS))
    goal = run.armctl("goal", "1.2", "0.5", "1.4", "--wait", timeout=300)
    out_stats, err = watcher.communicate(timeout=900)
    out = run.stop()
    assert goal.returncode == 0 and "reached" in goal.stdout, goal.stdout + goal.stderr
    assert watcher.returncode == 0, err
    stats = json.loads(out_stats)
    assert stats["faults"] == ["NONE"] and "FAULT" not in out, out
    assert stats["ticks_at_effort_limit"] == 0
    s = summary(out)
    assert s["faults"] == "none"
    rtfs = [p["rtf"] for p in stats["plant"][1:]]
    record(f"load_paced_{loops}", {**s, "rtf_min_heartbeat": min(rtfs),
                                   "rtf_mean_heartbeat": sum(rtfs) / len(rtfs),
                                   "goal": goal.stdout.strip().splitlines()[-1]})


def test_realtime_mode_under_a_busy_loop_reports_its_misses_and_explains_any_fault(make_run, busy_loops):
    """The free-running mode with normal scheduling (what an unprivileged user
    gets) beside a busy loop: it counts and prints its misses; a fault, if
    one comes, is printed with the timing measured just before it, and that
    timing shows the trouble (the emulator's, not the firmware's)."""
    busy_loops(1)
    run = make_run("rtload", "MODE=realtime", "SCHED=normal")
    stats = run.stats(LOAD_TICKS)
    out = run.stop()
    s = summary(out)
    assert "realtime" in out and "scheduling: normal" in out
    fault_lines = [ln for ln in out.splitlines() if "-> FAULT" in ln]
    for ln in fault_lines:
        m = re.search(r"Measured just before: firmware deadline misses (\d+); plant real-time factor "
                      r"([\d.]+), fell behind (\d+) time\(s\), oldest torque applied (\d+) tick", ln)
        assert m, f"fault without its measured cause: {ln}"
        misses, rtf, behind, age = int(m[1]), float(m[2]), int(m[3]), int(m[4])
        assert misses > 0 or rtf < 1.0 or behind > 0 or age > 1, ln
    assert s["firmware_deadline_misses"] >= 0 and s["plant_late_ticks"] >= 0
    record("load_realtime_normal_1", {**s, "fault_lines": fault_lines,
                                      "q_range_mrad": [r * 1000 for r in stats["q_range_rad"]],
                                      "torque_age_max_heartbeats": max(p["age"] for p in stats["plant"])})
