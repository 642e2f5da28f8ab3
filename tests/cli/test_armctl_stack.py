"""Every armctl subcommand run as a user runs it (a subprocess) against a
lockstep stack: its output, its JSON and its exit code. The no-stack half is
tests/host/test_armctl_exits.py."""

from __future__ import annotations

import json
import random
import subprocess
import sys

import pytest

from armproto import ROOT, config

ARMCTL = [sys.executable, "-m", "armctl.main"]
PRESETS = sorted(p.stem for p in (ROOT / "configs" / "gains").glob("*.toml"))


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    """One lockstep stack for the module (each test leaves it ENABLED)."""
    from armproto.bus import open_bus
    from armhil.launch import Stack

    channel = f"239.74.{random.randint(0, 255)}.{random.randint(1, 254)}"
    s = Stack(lockstep=True, channel=channel, log_dir=tmp_path_factory.mktemp("armctl"))
    bus = open_bus(s.interface, s.channel)
    try:
        s.start(bus)
        yield s
    finally:
        s.stop()
        bus.shutdown()


@pytest.fixture(autouse=True)
def leaves_it_enabled(stack):
    yield
    s = run_json(stack, "status")
    assert (s["state"], s["fault"]) == ("ENABLED", "NONE"), "the test left the firmware not ENABLED"


def run(stack, *args, rc=0):
    r = subprocess.run([*ARMCTL, *args, "-i", stack.interface, "-c", stack.channel],
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == rc, f"armctl {' '.join(args)} -> {r.returncode}\n{r.stdout}{r.stderr}"
    return r


def run_json(stack, *args, rc=0):
    return json.loads(run(stack, *args, "--json", rc=rc).stdout.strip().splitlines()[-1])


def test_status(stack):
    s = run_json(stack, "status")
    assert s["state"] == "ENABLED" and s["mode"] == "lockstep" and s["fault"] == "NONE"
    assert s["frames_rx"] > 0 and s["frames_rejected"] == sum(
        s[k] for k in ("bad_length", "unknown_id", "bad_format", "bad_value", "wrong_state", "bad_sequence"))
    assert s["plant"]["mode"] == "lockstep"
    text = run(stack, "status").stdout
    assert text.startswith(f"node {stack.node}: ENABLED, lockstep") and "plant: lockstep" in text


def test_goal_wait_json_branch_move_time_line(stack):
    g = run_json(stack, "goal", "1.2", "0.5", "1.4", "--wait")
    assert g["status"] == "reached" and g["error_mm"] < 2.0 and g["state"] == "ENABLED"
    g = run_json(stack, "goal", "0.8", "-0.6", "1.9", "--branch", "b", "--move-time", "2", "--wait")
    assert g["status"] == "reached" and g["time_s"] >= 2.0
    g = run_json(stack, "goal", "0.9", "-0.5", "1.8", "--line", "--wait")   # a short line from there
    assert g["status"] == "reached"
    g = run_json(stack, "goal", "3", "1", "1", rc=1)
    assert g["status"] == "rejected" and g["reason"] == "outside_outer_shell"
    text = run(stack, "goal", "1.2", "0.5", "1.4", "--wait").stdout.splitlines()
    assert text[0].endswith("accepted: (1.2000, 0.5000, 1.4000) m") and "reached: error" in text[-1]


def test_gains_get_set_and_every_preset(stack):
    got = run_json(stack, "gains", "get")
    default = config.gains("default")
    for j in range(3):
        for k in ("p", "i", "d", "i_clamp"):
            assert got[str(j)][k] == pytest.approx(default[k][j], abs=1e-4)
    s = run_json(stack, "gains", "set", "1", "--kp", "6500", "--kd", "900")
    assert s["1"]["p"] == pytest.approx(6500) and s["1"]["d"] == pytest.approx(900)
    # Presets for 30 kg (gc-30kg: d = 1500 on joint 2) are unstable on the
    # unloaded arm and rightly fault it: load them disabled (gains are
    # accepted in every state), as one does before changing the payload.
    run(stack, "disable")
    for name in PRESETS:
        run(stack, "gains", "load", name)
        got = run_json(stack, "gains", "get")
        preset = config.gains(name)
        for j in range(3):
            for k in ("p", "i", "d", "i_clamp"):
                assert got[str(j)][k] == pytest.approx(preset[k][j], abs=1e-4), (name, j, k)
    run(stack, "gains", "load-ros", str(ROOT / "configs" / "ros" / "controller_settings.yaml"))
    got, seed = run_json(stack, "gains", "get"), config.gains("seed-unloaded")
    assert all(got[str(j)][k] == pytest.approx(seed[k][j], abs=1e-4)
               for j in range(3) for k in ("p", "i", "d", "i_clamp"))
    run(stack, "gains", "load", "default")
    run(stack, "enable")


def test_param_get_set(stack):
    p = run_json(stack, "param", "get", "gravity_comp")
    assert p["values"] == {"0": 1.0} and p["unit"] == ""          # a flag: 0 or 1
    p = run_json(stack, "param", "set", "effort_limit", "1500", "--joint", "2")
    assert p["values"] == {"2": 1500.0}
    p = run_json(stack, "param", "get", "effort_limit")
    assert p["values"] == {"0": 3000.0, "1": 3000.0, "2": 1500.0}
    # a refusal only the firmware can know: i_clamp above the active effort limit
    r = run(stack, "param", "set", "i_clamp", "2000", "--joint", "2", rc=1)
    assert "i_clamp=2000 (joint 2) refused: out_of_range" in r.stderr
    run(stack, "param", "set", "effort_limit", "3000")


def test_step_json_and_back(stack):
    s = run_json(stack, "step", "1", "0.1", "--duration", "1.5", "--back")
    assert s["joint"] == 1 and s["amplitude"] == 0.1
    for k in ("rise_time_s", "overshoot_pct", "settling_time_s", "steady_state_error", "peak_torque_nm"):
        assert k in s
    assert s["rise_time_s"] is not None and s["peak_torque_nm"] > 0
    text = run(stack, "step", "2", "-0.05", "--duration", "1").stdout
    assert "rise time (10-90 %)" in text and "steady-state error" in text


def test_state_commands(stack):
    assert run_json(stack, "disable") == {"result": "ok", "state": "IDLE", "fault": None}
    r = run(stack, "goal", "1.2", "0.5", "1.4", rc=1)
    assert "the firmware is IDLE, not ENABLED. Way out: armctl enable" in r.stdout
    assert run_json(stack, "enable") == {"result": "ok", "state": "ENABLED", "fault": None}
    assert run(stack, "estop").stdout.strip() == "estop: ok, state ESTOP"
    r = run(stack, "enable", rc=1)
    assert "enable refused: the firmware is ESTOP" in r.stderr and "armctl clear" in r.stderr
    assert run_json(stack, "clear") == {"result": "ok", "state": "IDLE", "fault": None}
    assert run(stack, "enable").stdout.strip() == "enable: ok, state ENABLED"
    r = run(stack, "clear", rc=1)
    assert "clear refused: the firmware is ENABLED" in r.stderr
