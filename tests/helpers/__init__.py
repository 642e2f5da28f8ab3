"""Helpers of the test suite, in one place (tests/ is on sys.path through the
root conftest, so tests import them as `helpers`, `helpers.ctrl`, `helpers.link`).

  helpers          the repository's paths and `built()`: a build product
                   `make test` made before pytest started (no test runs make)
  helpers.ctrl     one fw_ctrl_t through ctypes (build/libctrl_testhook.so),
                   frames built from the DBC
  helpers.link     the Linux port's CAN link probes (build/port_probe*)
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BUILD = ROOT / "build"


def built(rel: str, why: str = "") -> Path:
    """build/REL, which `make test` (make test-builds) builds before pytest
    starts; a test fails with that instruction when it is missing."""
    path = BUILD / rel
    if not path.exists():
        pytest.fail(f"{path} missing: run the tests through `make test` (it builds "
                    f"everything first){': ' + why if why else ''}")
    return path
