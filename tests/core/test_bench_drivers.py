"""The core's C benchmark driver (bench/bench_tick.c) runs on the
configuration armfw boots with (every watchdog on) and finishes cleanly: a
benchmark that faults measures nothing. Only behaviour is checked here; the
figures are `make bench`'s (the Python drivers: tests/bench)."""

from __future__ import annotations

import json
import subprocess

import pytest

from helpers import built

pytestmark = pytest.mark.unit


def test_bench_tick_runs_its_moves_without_a_fault():
    exe = built("bench_tick", "make test-builds builds it (mk/bench.mk)")
    r = subprocess.run([str(exe), "20000"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["steps"] == 20000
    assert all(out[k] > 0 for k in ("step_ns", "lockstep_ns", "goal_ns")), out
