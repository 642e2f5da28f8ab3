"""`make run` a user can leave open: it holds still, survives a busy machine,
says what happened, and keeps one stack (and one recording) per run.

Everything here measures the real stack from the frames on its bus
(tests/run/bus_stats.py) and from what `make run` prints; simulated ticks,
not wall time, decide how long a check runs. The figures go to
build/test-figures/ for the record."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest

from armproto import config
from helpers.makerun import ARMCTL, BUS_STATS, NS, ROOT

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
    m = re.search(r"stopped after ([\d.]+) s simulated in ([\d.]+) s \(real-time factor ([\d.]+)"
                  r"(?:, lowest ([\d.]+))?\); faults: ([^;]+); firmware deadline misses (\d+); "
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
    goal = run.exec(*ARMCTL, "goal", "1.2", "0.5", "1.4", "--wait", timeout=300)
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


def test_two_runs_at_once_each_reachable_and_a_duplicate_refused(make_run):
    a = make_run("a")
    b = make_run("b")
    for run in (a, b):
        r = run.exec(*ARMCTL, "status", "--json")
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["state"] == "ENABLED"
    env = a.env
    dup = subprocess.run(["make", "-s", "run", "RUN=a"], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=120)
    assert dup.returncode != 0
    assert "a stack named 'a' is already running" in dup.stderr and "RUN=" in dup.stderr
    # a is untouched: still its own namespace handle, still answering
    assert a.exec(*ARMCTL, "status").returncode == 0
    many = subprocess.run([str(NS), "exec", "--", *ARMCTL, "status"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=60)
    assert many.returncode == 2 and "several stacks are running" in many.stderr
    listed = subprocess.run([str(NS), "list"], cwd=ROOT, env=env, capture_output=True, text=True)
    assert sorted(listed.stdout.split()) == ["a", "b"]
    outs = {run.name: run.stop() for run in (a, b)}
    recs = {}
    for name, out in outs.items():
        m = re.search(r"recording (\S+\.rrd) \((\d+) samples", out)
        assert m, out
        recs[name] = ROOT / m[1] if not m[1].startswith("/") else m[1]
    assert recs["a"] != recs["b"]
    for path in recs.values():
        v = subprocess.run([*ARMCTL, "verify", str(path)], capture_output=True, text=True)
        assert v.returncode == 0, v.stdout + v.stderr
    latest = make_run.root / "latest.rrd"
    assert latest.resolve() in {Path(p).resolve() for p in recs.values()}


def test_a_damaged_recording_is_caught(make_run, tmp_path):
    run = make_run("rec")
    out = run.stop()
    rrd = ROOT / re.search(r"recording (\S+\.rrd) \(", out)[1]
    ok = subprocess.run([*ARMCTL, "verify", str(rrd)], capture_output=True, text=True)
    assert ok.returncode == 0 and ": ok" in ok.stdout
    damaged = tmp_path / "damaged.rrd"
    damaged.write_bytes(rrd.read_bytes() + b"\0" * 64)        # what two writers left behind
    (tmp_path / "damaged.rrd.json").write_text((rrd.parent / (rrd.name + ".json")).read_text())
    r = subprocess.run([*ARMCTL, "verify", str(damaged)], capture_output=True, text=True)
    assert r.returncode == 1 and "DAMAGED" in r.stdout and "appended" in r.stdout
    unclosed = tmp_path / "unclosed.rrd"
    unclosed.write_bytes(rrd.read_bytes())
    r = subprocess.run([*ARMCTL, "verify", str(unclosed)], capture_output=True, text=True)
    assert r.returncode == 1 and "never closed" in r.stdout


def test_make_run_says_what_happened(make_run):
    """A fault while moving, a refused goal and the way out, as the make run
    terminal and armctl show them."""
    run = make_run("talk")
    # an effort limit that holds the arm against gravity but cannot move it
    # fast enough: the move falls behind its set point and a watchdog stops it
    assert run.exec(*ARMCTL, "param", "set", "effort_limit", "10", "--joint", "1").returncode == 0
    g = run.exec(*ARMCTL, "goal", "0.5", "0.3", "1.8", "--wait", timeout=120)
    assert g.returncode == 1
    assert "aborted by fault" in g.stdout and "Way out: armctl clear, then armctl enable" in g.stdout
    r = run.exec(*ARMCTL, "goal", "1.2", "0.5", "1.4")
    assert r.returncode == 1 and "the firmware is FAULT (" in r.stdout and "armctl clear" in r.stdout
    e = run.exec(*ARMCTL, "enable")
    assert e.returncode == 1 and "enable refused: the firmware is FAULT" in e.stderr
    assert run.exec(*ARMCTL, "param", "set", "effort_limit", "3000", "--joint", "1").returncode == 0
    assert run.exec(*ARMCTL, "clear").returncode == 0
    assert run.exec(*ARMCTL, "enable").returncode == 0
    run.wait_for("IDLE -> ENABLED")
    out = run.stop()
    assert re.search(r"firmware: ENABLED -> FAULT \((\w+)\): .*Way out: armctl clear, then armctl enable",
                     out), out
    assert "parameter: joint 1 effort_limit = 10" in out
    assert re.search(r"goal \d+: aborted by fault", out)
    assert "firmware: FAULT" in out and "-> IDLE" in out and "IDLE -> ENABLED" in out


def test_make_run_streams_live_to_a_sink_outside_its_namespace(make_run, tmp_path):
    """CONNECT=: a Rerun gRPC sink on the loopback of the namespace make run
    was started from (not the stack's own) receives the series while the run
    still goes; CANLOG= records the bus meanwhile."""
    import socket

    from armhil.trace_sinks import rerun_cli

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    sink_file = tmp_path / "sink.rrd"
    sink = subprocess.Popen([rerun_cli(), "--save", str(sink_file), "--port", str(port), "--bind",
                             "127.0.0.1"], env={**__import__("os").environ, "RERUN_APP_ONLY": "true"},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        from armhil.trace_sinks import wait_listening
        wait_listening(port, sink)
        canlog = tmp_path / "bus.blf"
        run = make_run("live", "VIEWER=none", f"CONNECT=rerun+http://127.0.0.1:{port}/proxy",
                       f"CANLOG={canlog}")
        assert "out of the private namespace through armhil.nsbridge" in run.output()
        g = run.exec(*ARMCTL, "goal", "1.2", "0.5", "1.4", "--wait")
        assert g.returncode == 0, g.stdout + g.stderr
        sink.terminate()                      # the sink ends; the run goes on
        sink.wait(timeout=30)
        assert run.proc.poll() is None
        assert run.exec(*ARMCTL, "status").returncode == 0
    finally:
        if sink.poll() is None:
            sink.kill()
    out = run.stop()
    printed = subprocess.run([rerun_cli(), "rrd", "print", "-v", str(sink_file)],
                             capture_output=True, text=True, timeout=300)
    assert printed.returncode == 0, printed.stderr
    for j in range(3):
        for series in ("set_point", "measured", "torque"):
            assert f"/arm/joint_{j}/{series}" in printed.stdout, f"{series} {j} not received live"
    import can
    frames = list(can.LogReader(str(canlog)))
    assert len(frames) > 1000 and "CAN log" in out
