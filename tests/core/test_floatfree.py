"""firmware/core is float-free: `make floatfree` (scripts/check_floatfree.sh)
on x86-64 (-mgeneral-regs-only + nm) and for Cortex-M4 (soft float ABI)."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "check_floatfree.sh"
needs_arm = pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None,
                               reason="arm-none-eabi-gcc not installed (apt-get install "
                                      "gcc-arm-none-eabi): the Cortex-M half of the check needs it")


@needs_arm
def test_core_is_float_free():
    r = subprocess.run(["make", "-s", "floatfree"], cwd=ROOT, capture_output=True, text=True)
    print(r.stdout)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "(TOTALS)" in r.stdout


@needs_arm
def test_check_catches_a_double_comparison(tmp_path):
    """The negative control: a comparison of double parameters compiles under
    -mgeneral-regs-only (it becomes a __gedf2 call) and must be caught."""
    src = tmp_path / "bad.c"
    src.write_text("int fw_bad(double a, double b) { return a >= b; }\n")
    env = dict(os.environ, SRCS=str(src), OUT=str(tmp_path / "out"))
    r = subprocess.run([str(SCRIPT)], cwd=ROOT, capture_output=True, text=True, env=env)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "__gedf2" in r.stdout and "__aeabi_dcmpge" in r.stdout
