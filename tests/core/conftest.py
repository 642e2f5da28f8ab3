"""Fixtures of the firmware-core tests: a fresh build/libfwcore.so and the
numpy oracle (tests/reference.py) on sys.path."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))


@pytest.fixture(scope="session", autouse=True)
def fwcore_library():
    """Build the core library (a no-op when it is up to date), so that the
    tests never run against a stale .so."""
    if "ARMHIL_FWCORE" not in os.environ:
        r = subprocess.run(["make", "-s", "build/libfwcore.so"], cwd=ROOT,
                           capture_output=True, text=True)
        if r.returncode != 0:
            pytest.fail(f"make build/libfwcore.so failed:\n{r.stdout}{r.stderr}")
    from armhil import fwcore

    return fwcore.lib()
