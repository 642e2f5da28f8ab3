"""armctl keeps the README's promise for bad input and plain use: 2 and one
line for bad input, every help with an example, a closed pipe ends it
quietly, the traps of the old CLI are gone. No bus: each of these stops
before one is opened (outside a namespace the guard would refuse it, with a
line of its own that the needles here do not match). What the parser settles
runs armctl's main() in this process (helpers.cli.armctl_here); the closed
pipe is a real process. The half that needs a bus (no answer, exit 1, values
checked against the firmware's ranges): test_armctl_no_answer.py."""

from __future__ import annotations

import subprocess
import sys

import pytest

from helpers import ROOT
from helpers.cli import BUS_COMMANDS, armctl_here

pytestmark = pytest.mark.unit

#: bus options a user gives: they must not matter to what is refused here
BUS = ["-i", "udp_multicast", "-c", "239.74.0.1"]


@pytest.mark.parametrize("args,needle", [
    (["goal", "-inf", "0", "0"], "not a finite number: '-inf'"),
    (["goal", "1", "nan", "1"], "not a finite number"),
    (["gains", "set", "0", "--i", "500"], "unrecognized arguments: --i"),
    (["gains", "set", "0", "-i", "500"], "-i is the bus interface, as in python-can's tools; the integral gain is --ki"),
    (["step", "1", "0.1", "--duration", "0"], "must be > 0"),
    (["status", "--timeout", "-1"], "must be > 0"),
    (["status", "--node", "16"], "node id must be 0..15"),
])
def test_bad_input_is_one_line_exit_2(args, needle):
    """Refused by the parser. Values checked against the firmware's ranges
    and presets come after the bus is chosen: test_armctl_no_answer.py."""
    r = armctl_here(*args, *BUS)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], lines


@pytest.mark.parametrize("value", ["0", "-5", "1e9"])
def test_run_refuses_a_startup_timeout_out_of_range(value):
    r = armctl_here("run", "--startup-timeout", value)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "--startup-timeout must be 0 < S <= 86400" in lines[0], lines


def test_malformed_arguments_are_one_clear_line():
    for argv in (["goal", "1.2", "abc", "1.4"], ["goal", "1", "2"], ["goal", "1", "2", "inf"],
                 ["goal", "1", "2", "3", "--node", "99"], ["frobnicate"]):
        r = armctl_here(*argv)
        assert r.returncode == 2, argv
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "error" in lines[0], (argv, r.stderr)
        assert r.stdout == ""


def test_demo_rejects_a_malformed_goals_file(tmp_path):
    goals, summary = tmp_path / "goals.csv", tmp_path / "summary.json"
    goals.write_text("1.2,0.5\n")
    r = armctl_here("demo", "--goals", goals, "--summary", summary)
    assert r.returncode == 2
    assert "goals.csv:1: expected three finite numbers" in r.stderr
    assert not summary.exists()


def test_a_closed_pipe_ends_quietly():
    p = subprocess.run(f"{sys.executable} -m armctl.main gains list | head -1", shell=True,
                       capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert p.stdout.strip() and "Traceback" not in p.stderr and "BrokenPipe" not in p.stderr


@pytest.mark.parametrize("cmd", sorted({c[0] if c[0] not in ("gains", "param") else " ".join(c[:2])
                                         for c in BUS_COMMANDS} | {"kin fk", "busload", "verify",
                                                                    "gains list", "param list"}))
def test_every_help_has_an_example(cmd):
    r = armctl_here(*cmd.split(), "--help")
    assert r.returncode == 0 and "example" in r.stdout, r.stdout


def test_presets_are_listed():
    r = armctl_here("gains", "load", "--help")
    names = sorted(p.stem for p in (ROOT / "configs" / "gains").glob("*.toml"))
    assert all(n in r.stdout for n in names)
    r = armctl_here("gains", "list")
    assert r.returncode == 0 and all(f"{n}:" in r.stdout for n in names)

