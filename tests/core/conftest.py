"""Fixtures of the kinematics tests (test_kin*.py, test_floatfree.py): the
numpy oracle (tests/reference.py) on sys.path and an up-to-date
build/libfwcore.so for armhil.fwcore."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))


@pytest.fixture(scope="session")
def fwcore_lib():
    """The core library as armhil.fwcore loads it; `make test` builds it first."""
    if not (ROOT / "build" / "libfwcore.so").exists():
        pytest.fail("build/libfwcore.so missing: run the tests through `make test`")
    from armhil import fwcore

    return fwcore.lib()
