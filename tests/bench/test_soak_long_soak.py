"""make soak-long's driver end to end, short: bench/soak_long.py on the real
stack for 0.03 simulated hours, unpaced, an e-stop every round of the path.
It must pass its own checks (no fault unasked, no frame lost, every segment
verified), print its start and its progress on stderr, and write the report
it prints. Its memory target is loosened: in two simulated minutes the
host's start-up is most of its growth (14 MB per simulated hour, measured);
the 2 MB figure is the 8-hour soak's own (docs/benchmarks.md)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from helpers import ROOT

pytestmark = pytest.mark.soak


def test_a_short_soak_passes_reports_and_shows_progress(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "bench" / "soak_long.py"), "--sim-hours", "0.03",
                        "--rtf", "0", "--segment-s", "60", "--estop-every", "1",
                        "--progress-s", "2", "--host-target-kb-per-h", "100000", "--logs", str(tmp_path), "--max-wall-s", "600"],
                       capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    (run_dir,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    rep = json.loads((run_dir / "report.json").read_text())
    assert rep["ok"] and rep["complete"], rep
    assert rep["memory"]["ok"] and rep["memory"]["host_target_kb_per_h"] == 100000
    assert (run_dir / "report.md").read_text().startswith("# make soak-long: PASS")
    assert r.stdout.startswith("# make soak-long: PASS")
    # an e-stop, a clear and an enable were asked for and seen, and a gain change
    assert rep["events"]["asked"]["estops"] >= 1 and rep["events"]["ok"]
    assert rep["frames"]["segments"] >= 2 and rep["frames"]["socket_drops"] == 0
    err = r.stderr.splitlines()
    assert err[0].startswith("soak-long: 0.03 simulated hours at RTF 0 (unpaced)"), err[:3]
    progress = [ln for ln in err if " simulated hours (RTF " in ln]
    assert progress, r.stderr[-2000:]
    assert all(ln.startswith("soak-long: ") and ln.endswith(" to go") for ln in progress)
