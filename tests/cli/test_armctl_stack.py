"""Every armctl subcommand against one lockstep stack for the module: its
output, its JSON and its exit code. The commands run through armctl's own
main() in this process (the same parser, bus and printing; no Python
start-up per call); test_entry_point_goal_over_the_bus and the e-stop test
run the installed console script as a process, as a user does. Without a
firmware: test_armctl_no_answer.py; bad input: test_armctl_exits.py."""

from __future__ import annotations

import json
import subprocess

import pytest

from armhil.busload import config_cycle_times
from armproto import config
from armproto.bus import open_bus
from armproto.dbc import answer_filters
from helpers import ROOT
from helpers.bus import ANSWER_S
from helpers.cli import armctl, armctl_here
from helpers.stack import running_stack

pytestmark = pytest.mark.stack

PRESETS = sorted(p.stem for p in (ROOT / "configs" / "gains").glob("*.toml"))
ENTRY_POINT = ROOT / ".venv" / "bin" / "armctl"        # the installed console script


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    """One lockstep stack for the module (each test leaves it ENABLED)."""
    with running_stack(tmp_path_factory.mktemp("armctl"), lockstep=True) as (s, _):
        yield s


def host_bus(stack):
    """A bus of this process on the stack's, for the answers only (opened
    fresh: one left open between tests would fill with frames nobody reads)."""
    return open_bus(stack.interface, stack.channel, can_filters=list(answer_filters()))


@pytest.fixture(autouse=True)
def leaves_it_enabled(stack):
    from armhil.client import read_status

    yield
    with host_bus(stack) as bus:
        s = read_status(bus, stack.node, ANSWER_S)
    assert (s["state"], s["fault"]) == ("ENABLED", "NONE"), "the test left the firmware not ENABLED"


def run(stack, *args, rc=0):
    """armctl ARGS on the stack's bus; the firmware's answers are awaited
    ANSWER_S (the machine may be loaded), which changes no outcome here."""
    r = armctl_here(*args, "-i", stack.interface, "-c", stack.channel, "--timeout", ANSWER_S)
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
    assert text[0].endswith("accepted: (1.2000, 0.5000, 1.4000) m")
    assert "reached: " in text[-1] and "mm from the goal by the firmware's kinematics" in text[-1]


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
    # Each preset is read back over the bus (PARAM_GET) by this process: an
    # oracle apart from `armctl gains get`, which is checked above and below.
    from armhil.client import get_param

    run(stack, "disable")
    for name in PRESETS:
        run(stack, "gains", "load", name)
        preset = config.gains(name)
        with host_bus(stack) as bus:
            for j in range(3):
                for k in ("p", "i", "d", "i_clamp"):
                    got = get_param(bus, stack.node, j, k, timeout_s=ANSWER_S)["value"]
                    assert got == pytest.approx(preset[k][j], abs=1e-4), (name, j, k)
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


def test_entry_point_goal_over_the_bus(stack):
    """The installed console script: a goal reached (text), one refused."""
    bus = ["-i", stack.interface, "-c", stack.channel, "--node", str(stack.node),
           "--timeout", str(ANSWER_S)]
    r = subprocess.run([str(ENTRY_POINT), "goal", "0.8", "-0.6", "1.9", "--wait", *bus],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "accepted" in r.stdout and "reached" in r.stdout
    r = subprocess.run([str(ENTRY_POINT), "goal", "3", "1", "1", *bus],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert "rejected: outside_outer_shell" in r.stdout


def test_estop_reports_its_ack_every_time(stack):
    """100 of 100: the state printed is the COMMAND_ACK's, never a heartbeat's."""
    from armhil.client import send_command, send_estop

    with host_bus(stack) as bus:
        for k in range(100):
            assert send_command(bus, stack.node, "clear" if k else "disable",
                                timeout_s=ANSWER_S)["result"] in ("ok", "wrong_state")
            assert send_command(bus, stack.node, "enable", timeout_s=ANSWER_S) == \
                {"result": "ok", "state": "ENABLED"}
            assert send_estop(bus, stack.node, timeout_s=ANSWER_S) == \
                {"result": "ok", "state": "ESTOP"}, f"try {k + 1}"
    r = armctl("estop", "-i", stack.interface, "-c", stack.channel)
    assert r.returncode == 0 and r.stdout.strip() == "estop: ok, state ESTOP"
    run(stack, "clear")
    run(stack, "enable")


SEED_YAML = """
DESE3R:
  joint_state_controller:
    type: joint_state_controller/JointStateController
    publish_rate: 100
  joint_0_position_controller:
    type: effort_controllers/JointPositionController
    joint: joint_0
    pid: {p: 200.0, i: 0, d: 400.0}
  joint_1_position_controller:
    type: effort_controllers/JointPositionController
    joint: joint_1
    pid: {p: 1600.0, i: 400.0, d: 800.0, i_clamp: 50.0}
  joint_2_position_controller:
    type: effort_controllers/JointPositionController
    joint: joint_2
    pid: {p: 1000.0, i: 0, d: 500.0, i_clamp_min: -20.0, i_clamp_max: 30.0}
"""


def test_gains_load_ros_controller_settings(stack, tmp_path):
    """Pass: the seed's controller_settings.yaml layout loads; a missing
    i_clamp is 0 (ros_control), i_clamp_min/max give max(|min|, |max|)."""
    from armhil.client import get_param

    path = tmp_path / "controller_settings.yaml"
    path.write_text(SEED_YAML)
    run(stack, "gains", "load-ros", path)
    want = {0: (200, 0, 400, 0), 1: (1600, 400, 800, 50), 2: (1000, 0, 500, 30)}
    with host_bus(stack) as bus:
        for j, gains in want.items():
            got = tuple(get_param(bus, stack.node, j, k, timeout_s=ANSWER_S)["value"]
                        for k in ("p", "i", "d", "i_clamp"))
            assert got == gains
    bad = tmp_path / "bad.yaml"
    bad.write_text("DESE3R:\n  j:\n    joint: joint_7\n    pid: {p: 1}\n")
    r = run(stack, "gains", "load-ros", bad, rc=2)
    assert "joint_7" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    run(stack, "gains", "load", "default")


def test_busload_measures_the_live_bus(stack):
    """armctl busload --measure on a running bus: every cyclic message
    measured, the total above zero (no rate is asserted: wall-clock rates
    are the machine's; tests/host/test_busload_measured.py measures them in
    simulated time)."""
    r = armctl("busload", "--json", "--measure", "1", "-i", stack.interface, "-c", stack.channel)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    names = {m["name"] for m in out["measured"]["messages"]}
    assert set(config_cycle_times(config.rates())) <= names
    assert out["measured"]["total"]["percent"] > 0

