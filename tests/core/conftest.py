"""Fixtures of the kinematics tests (test_kin*.py, test_floatfree.py): the
numpy oracle (tests/reference.py) on sys.path and an up-to-date
build/libfwcore.so for armhil.fwcore."""

import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))


@pytest.fixture(scope="session")
def fwcore_lib():
    """Rebuild the core library (a no-op when it is up to date) so that the
    kinematics are never tested against a stale .so. If the build fails
    because of a source outside the kinematics while a library exists, warn
    and test that library (make test builds it first anyway)."""
    lib = ROOT / "build" / "libfwcore.so"
    if "ARMHIL_FWCORE" not in os.environ:
        r = subprocess.run(["make", "-s", "build/libfwcore.so"], cwd=ROOT,
                           capture_output=True, text=True)
        if r.returncode != 0:
            msg = f"make build/libfwcore.so failed:\n{r.stdout}{r.stderr}"
            if not lib.exists() or any(f"firmware/core/src/{n}" in msg for n in
                                       ("fixed.c", "kin.c", "kin_batch.c")) \
                    or "fw/kin.h" in msg or "fw/fixed.h" in msg:
                pytest.fail(msg)
            warnings.warn("testing the existing build/libfwcore.so: " + msg.splitlines()[1])
    from armhil import fwcore

    return fwcore.lib()
