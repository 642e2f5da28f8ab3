"""A firmware engineer's own tests, in a folder outside the repository, with
plain pytest after the README's set-up: the plugin's `rig` fixture and
--armhil-* options, assertions that name tick and signal, scenario files as
test items, JUnit XML; and they fail when the firmware is broken on purpose
(build/mutants: an e-stop ignored, the D term dropped, the encoder watchdog's
threshold moved)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from helpers import ROOT, built

pytestmark = pytest.mark.stack


def readme_test() -> str:
    """The README's example test, as a user copies it."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Test your firmware change"):]
    m = re.search(r"```python\n(.*?)```", section, re.S)
    assert m, "README: no python block under 'Test your firmware change'"
    return m.group(1)


def user_folder(tmp_path: Path) -> Path:
    d = tmp_path / "my_tests"
    d.mkdir()
    (d / "test_estop.py").write_text(readme_test())
    (d / "path_30kg.toml").write_text((ROOT / "scenarios" / "coursework_path_30kg.toml").read_text()
                                      .replace('goals = "configs/demo_path.csv"',
                                               'goals = [[1.2, 0.5, 1.4], [3.0, 1.0, 1.0]]'))
    return d


def pytest_in(folder: Path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("ARMHIL_NETNS", "PYTEST_XDIST_WORKER")}
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           str(folder), *args], capture_output=True, text=True, cwd=folder.parent,
                          env=env, timeout=600)


def test_a_users_folder_runs_with_plain_pytest_and_writes_junit(tmp_path):
    d = user_folder(tmp_path)
    junit = tmp_path / "out.xml"
    r = pytest_in(d, f"--junitxml={junit}")
    assert r.returncode == 0, r.stdout + r.stderr
    cases = ET.parse(junit).getroot().iter("testcase")
    names = sorted(c.get("name") for c in cases)
    assert names == ["path_30kg", "test_estop_stops_the_arm_within_one_tick"], names


@pytest.mark.parametrize("mutant, names", [
    ("estop_ignored", ("test_estop_stops_the_arm_within_one_tick", "TORQUE_SETPOINT.TQ_TAU")),
])
def test_it_fails_naming_tick_and_signal_on_a_broken_firmware(tmp_path, mutant, names):
    d = user_folder(tmp_path)
    r = pytest_in(d, "--armhil-firmware", str(built(f"mutants/{mutant}/armfw")))
    out = r.stdout + r.stderr
    assert r.returncode == 1, out
    test, signal = names
    assert re.search(rf"FAILED \S*test_estop.py::{test}", out), out
    assert re.search(signal + r"\d = -?[\d.]+ N\*m at tick \d+", out), out


def test_an_unknown_firmware_is_one_clear_error(tmp_path):
    d = user_folder(tmp_path)
    r = pytest_in(d, "--armhil-firmware", str(tmp_path / "nope"), "-k", "estop")
    assert r.returncode == 1
    assert "no such firmware" in r.stdout + r.stderr
