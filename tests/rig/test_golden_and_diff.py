"""Golden runs and `armctl diff`: a run kept with --record compares equal,
bit for bit, with the next run of the same build (--against); a firmware
with one constant changed (build/mutants/torque_rounding) is named at its
first divergent tick and signal; diff's exit codes are 0 equal, 1 different,
2 bad input."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from helpers import ROOT, built

pytestmark = pytest.mark.stack

SCENARIO = ROOT / "scenarios" / "estop_mid_move.toml"
ARMCTL = [sys.executable, "-m", "armctl.main"]


def scenario_run(*args):
    return subprocess.run([*ARMCTL, "scenario", "run", str(SCENARIO), *map(str, args)],
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def golden(tmp_path_factory):
    d = tmp_path_factory.mktemp("golden")
    r = scenario_run("--record", d)
    assert r.returncode == 0, r.stdout + r.stderr
    return d


def test_the_next_run_of_the_same_build_is_equal(golden, tmp_path):
    r = scenario_run("--against", golden, "--record", tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    a = (golden / "estop_mid_move" / "can.log").read_bytes()
    assert a == (tmp_path / "estop_mid_move" / "can.log").read_bytes()
    d = subprocess.run([*ARMCTL, "diff", golden / "estop_mid_move", tmp_path / "estop_mid_move"],
                       capture_output=True, text=True)
    assert d.returncode == 0 and "equal:" in d.stdout and "bit for bit" in d.stdout, d.stdout


def test_one_constant_changed_is_named_at_its_first_tick_and_signal(golden, tmp_path):
    r = scenario_run("--against", golden, "--record", tmp_path,
                     "--firmware", built("mutants/torque_rounding/armfw"))
    out = r.stdout + r.stderr
    assert r.returncode == 1, out
    assert "CAN log differs" in out, out
    d = subprocess.run([*ARMCTL, "diff", golden / "estop_mid_move", tmp_path / "estop_mid_move"],
                       capture_output=True, text=True)
    assert d.returncode == 1, d.stdout + d.stderr
    m = re.search(r"first divergence: tick (\d+), frame \d+: TORQUE_SETPOINT\[1\]\.TQ_TAU(\d): "
                  r"A (-?[\d.]+), B (-?[\d.]+)", d.stdout)
    assert m, d.stdout
    tick, a, b = int(m.group(1)), float(m.group(3)), float(m.group(4))
    assert 0 < tick < 400 and abs(a - b) == pytest.approx(0.1, abs=1e-9)   # one LSB of TQ_TAU
    assert re.search(r"largest difference per signal.*\n  TQ_TAU\d ", d.stdout), d.stdout


def test_diff_bad_input_is_exit_2(tmp_path):
    d = subprocess.run([*ARMCTL, "diff", tmp_path / "nope.log", tmp_path / "nope.log"],
                       capture_output=True, text=True)
    assert d.returncode == 2 and "no such CAN log" in d.stderr
    bad = tmp_path / "a.log"
    bad.write_text("(0.0) vcan0 011#00\n")
    d = subprocess.run([*ARMCTL, "diff", bad, bad, "--tolerance", "TQ_TAU9=1"],
                       capture_output=True, text=True)
    assert d.returncode == 2 and "no signal 'TQ_TAU9'" in d.stderr


def test_against_a_folder_without_a_golden_run_says_so(tmp_path):
    r = scenario_run("--against", tmp_path)
    assert r.returncode == 1 and "no golden run in" in r.stdout
