"""Helpers of the test suite, in one place (pytest puts tests/ on the path:
pyproject.toml's pythonpath), imported as `helpers`, `helpers.bus`, ...:

  helpers          the repository's paths (ROOT, BUILD) and built(): a build
                   product `make test` made before pytest started
  helpers.bus      a test's own bus (fresh_group, channel_for_test), reading a
                   bus until something happens (pump, last), the waits' guards
  helpers.stack    firmware + plant as processes on a test's bus (running_stack)
  helpers.rig      a joint step on the rig, measured as `armctl step` does
  helpers.cli      armctl as a process (armctl) and its main() here (armctl_here)
  helpers.ctrl     one fw_ctrl_t through ctypes (build/libctrl_testhook.so),
                   frames built from the DBC
  helpers.link     the Linux port's CAN link probes (build/port_probe*)
  helpers.pycan    python-can messages as comparable values
  helpers.reference     numpy oracle of the kinematics
  helpers.plant_model   closed-form oracle of the plant's dynamics
  helpers.plant_fakes   a firmware stand-in for the plant's bus tests
  helpers.scripted_plant  the test as the firmware's lockstep plant
  helpers.trace    the traced run, and reading recordings and CAN logs back
  helpers.makerun  `make run` as a user runs it; helpers/bus_stats.py, the
                   listener it starts on the stack's bus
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
