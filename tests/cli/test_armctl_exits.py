"""armctl keeps the README's promise: 0 done, 1 the firmware said no or did
not answer (one line, within --timeout), 2 bad input; a closed pipe ends it
quietly; the traps of the old CLI are gone."""

from __future__ import annotations

import os
import random
import subprocess
import sys
import time

import pytest

from armproto import ROOT

ARMCTL = [sys.executable, "-m", "armctl.main"]
TIMEOUT_S = 0.5

#: every subcommand that talks to the firmware, with arguments a user might give
BUS_COMMANDS = [
    ["goal", "1.2", "0.5", "1.4"], ["goal", "1.2", "0.5", "1.4", "--wait"], ["status"],
    ["enable"], ["disable"], ["clear"], ["estop"], ["gains", "get"],
    ["gains", "set", "1", "--kp", "6000"], ["gains", "load", "seed-unloaded"],
    ["gains", "load-ros", str(ROOT / "configs" / "ros" / "controller_settings.yaml")],
    ["param", "get", "gravity_comp"], ["param", "set", "payload_kg", "30"], ["step", "1", "0.1"],
]


def armctl(*args, env=None, timeout=60):
    return subprocess.run([*ARMCTL, *args], capture_output=True, text=True, timeout=timeout,
                          env=env or os.environ, cwd=ROOT)


@pytest.fixture
def empty_bus(bus_channel):
    """A bus of this test's own, with no firmware on it."""
    interface, channel = bus_channel
    return ["-i", interface, "-c", channel]


@pytest.mark.parametrize("cmd", BUS_COMMANDS, ids=lambda c: " ".join(c[:2]))
def test_no_firmware_one_line_exit_1_within_the_timeout(cmd, empty_bus):
    t0 = time.monotonic()
    r = armctl(*cmd, *empty_bus, "--timeout", str(TIMEOUT_S))
    waited = time.monotonic() - t0
    assert r.returncode == 1, r.stdout + r.stderr
    lines = (r.stdout + r.stderr).strip().splitlines()
    assert len(lines) == 1, lines
    assert "no answer" in lines[0] and f"within {TIMEOUT_S:g} s" in lines[0], lines[0]
    assert waited >= TIMEOUT_S          # it did wait (the upper bound is the run's own timeout)


def test_no_stack_at_all_outside_a_namespace(tmp_path):
    """Where a real interface is up and no `make run` is running, a bus
    command says so in one line and exits 1 (it never opens udp_multicast
    on the real network)."""
    script = ("ip link set lo up; ip link add v0 type veth peer name v1 || exit 97; "
              "ip link set v0 up; ip link set v1 up; exec \"$@\"")
    env = {k: v for k, v in os.environ.items() if k not in ("ARMHIL_NETNS", "ARMHIL_RUN")}
    env["ARMHIL_RUN_ROOT"] = str(tmp_path / "none")
    env["ARMHIL_INTERFACE"] = "udp_multicast"
    r = subprocess.run(["unshare", "--net", "sh", "-c", script, "sh", *ARMCTL, "status"],
                       capture_output=True, text=True, env=env, timeout=60, cwd=ROOT)
    assert r.returncode != 97, "could not make a veth pair for the test: " + r.stderr
    assert r.returncode == 1, r.stdout + r.stderr
    assert r.stderr.strip().splitlines() == [
        "armctl status: error: no armhil stack is running (start one with `make run`); "
        "its bus lives in a private network namespace"]


@pytest.mark.parametrize("args,needle", [
    (["goal", "-inf", "0", "0"], "not a finite number: '-inf'"),
    (["goal", "1", "nan", "1"], "not a finite number"),
    (["goal", "1", "0", "1", "--move-time", "9"], "move time must be 0..6.2 s"),
    (["gains", "set", "0", "--ki", "-5"], "must be within 0..30000"),
    (["gains", "set", "0", "--kp", "65536"], "must be within 0..30000"),
    (["gains", "set", "0", "--i", "500"], "unrecognized arguments: --i"),
    (["gains", "set", "0", "-i", "500"], "-i is the bus interface, as in python-can's tools; the integral gain is --ki"),
    (["gains", "load", "nope"], "unknown gain preset 'nope' (have: "),
    (["param", "set", "payload_kg", "500"], "must be within 0..200"),
    (["step", "1", "0.1", "--duration", "0"], "must be > 0"),
    (["status", "--timeout", "-1"], "must be > 0"),
    (["status", "--node", "16"], "node id must be 0..15"),
])
def test_bad_input_is_one_line_exit_2(args, needle, empty_bus):
    r = armctl(*args, *empty_bus)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], lines


def test_unreachable_beyond_the_wire_range_is_refused_as_unreachable(empty_bus):
    r = armctl("goal", "5", "0", "0", *empty_bus)
    assert r.returncode == 1
    assert "unreachable: outside_outer_shell" in r.stderr and "CART_GOAL" not in r.stderr


def test_negative_numbers_parse(empty_bus):
    r = armctl("kin", "ws", "-0.5", "1.2", "1.5")
    assert r.returncode == 0, r.stderr
    r = armctl("goal", "-0.5", "1.2", "1.5", *empty_bus, "--timeout", "0.3")
    assert r.returncode == 1 and "no answer" in r.stderr     # parsed, sent, unanswered


def test_a_closed_pipe_ends_quietly():
    p = subprocess.run(f"{sys.executable} -m armctl.main gains list | head -1", shell=True,
                       capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert p.stdout.strip() and "Traceback" not in p.stderr and "BrokenPipe" not in p.stderr


@pytest.mark.parametrize("cmd", sorted({c[0] if c[0] not in ("gains", "param") else " ".join(c[:2])
                                         for c in BUS_COMMANDS} | {"kin fk", "busload", "verify",
                                                                    "gains list", "param list"}))
def test_every_help_has_an_example(cmd):
    r = armctl(*cmd.split(), "--help")
    assert r.returncode == 0 and "example" in r.stdout, r.stdout


def test_presets_are_listed():
    r = armctl("gains", "load", "--help")
    names = sorted(p.stem for p in (ROOT / "configs" / "gains").glob("*.toml"))
    assert all(n in r.stdout for n in names)
    r = armctl("gains", "list")
    assert r.returncode == 0 and all(f"{n}:" in r.stdout for n in names)


def test_estop_reports_its_ack_every_time(lockstep_stack):
    """100 of 100: the state printed is the COMMAND_ACK's, never a heartbeat's."""
    from armhil.client import send_command, send_estop

    stack, bus = lockstep_stack
    for k in range(100):
        assert send_command(bus, stack.node, "clear" if k else "disable")["result"] in ("ok", "wrong_state")
        assert send_command(bus, stack.node, "enable") == {"result": "ok", "state": "ENABLED"}
        assert send_estop(bus, stack.node) == {"result": "ok", "state": "ESTOP"}, f"try {k + 1}"
    r = armctl("estop", "-i", stack.interface, "-c", stack.channel)
    assert r.returncode == 0 and r.stdout.strip() == "estop: ok, state ESTOP"
