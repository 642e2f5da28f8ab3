"""make bench's loop and bus-load sections, run short on real stacks inside
the test namespace: they finish and write every ratio the table reports."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from helpers import ROOT

pytestmark = pytest.mark.stack

BENCH = ROOT / "bench"
PY = sys.executable


def test_bench_loop_writes_every_ratio(tmp_path):
    if os.environ.get("ARMHIL_NETNS") != "1":
        pytest.fail("run through `make test` (the bench's stacks need the private namespace)")
    out = tmp_path / "bench.json"
    r = subprocess.run([PY, str(BENCH / "bench.py"), "--only", "loop,busload", "--rounds", "1",
                        "--seconds", "0.6", "--warmup", "0.3", "--json", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    j = json.loads(out.read_text())
    for k in ("plant_only_ticks_per_s", "baseline_ticks_per_s", "lockstep_ticks_per_s",
              "lockstep_traced_ticks_per_s", "lockstep_to_ceiling", "traced_to_ceiling",
              "traced_to_baseline", "lockstep_to_baseline", "lockstep_inproc_ticks_per_s",
              "inproc_to_ceiling", "failed_sections"):
        assert k in j, k
    assert j["failed_sections"] == {}, j["failed_sections"]
    assert j["plant_only_ticks_per_s"] > 0 and j["lockstep_ticks_per_s"] > 0
    assert j["detail"]["loop"]["per_round"][0]["lockstep_to_ceiling"] is not None
    assert "lockstep_ticks_per_s" in r.stdout            # the table was printed
