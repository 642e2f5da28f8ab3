"""The 30 kg payload (seed Tasks I/J): the default demo path with the seed's
Table 8 gains, and with gains chosen for gravity compensation; and, measured,
what the same gains do without gravity compensation."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from armproto import ROOT, config

DEMO_PATH = ROOT / "configs" / "demo_path.csv"


def demo(tmp_path, bus_channel, gains, goals=DEMO_PATH, dwell=3.0):
    interface, channel = bus_channel
    summary = tmp_path / f"{tmp_path.name}.json"
    env = dict(os.environ, ARMHIL_INTERFACE=interface, ARMHIL_CHANNEL=channel)
    r = subprocess.run([sys.executable, "-m", "armctl.main", "demo", "--goals", str(goals),
                        "--summary", str(summary), "--gains", str(gains), "--payload", "30",
                        "--dwell", str(dwell), "--rrd", str(tmp_path / "d.rrd")],
                       capture_output=True, text=True, env=env, timeout=600, cwd=ROOT)
    print(r.stdout)
    return r, json.loads(summary.read_text())["goals"]


@pytest.mark.parametrize("gains", ["seed-30kg", "gc-30kg"])
def test_30kg_demo_path_reached_and_held(tmp_path, bus_channel, gains):
    r, goals = demo(tmp_path, bus_channel, gains)
    assert r.returncode == 0, r.stdout + r.stderr
    reachable = [g for g in goals if g["status"] != "rejected"]
    assert len(reachable) == 5
    for g in reachable:
        assert g["status"] == "reached"       # entered and stayed within 2 mm (so within 5 mm)
        assert g["error_mm"] <= 1.0           # plant truth after 3 s of holding
    assert all(g["reason"] == "outside_outer_shell" for g in goals if g["status"] == "rejected")


def test_without_gravity_compensation_the_seed_30kg_gains_sag(tmp_path, bus_channel):
    """Table 8's joint 2 has no integral: without the feed-forward, p alone
    holds 30 kg at 1 m, so the tip sags by about tau_g / p * l2."""
    preset = dict(config.gains("seed-30kg"), gravity_comp=False)
    path = tmp_path / "seed-30kg-nogc.toml"
    path.write_text("\n".join(f"{k} = {json.dumps(v).lower()}" for k, v in preset.items()) + "\n")
    goals = tmp_path / "g.csv"
    goals.write_text("1.2,0.5,1.4\n")
    r, rows = demo(tmp_path, bus_channel, path, goals=goals, dwell=0)
    assert r.returncode == 1
    assert rows[0]["status"] == "aborted"     # never within 2 mm before the 10 s goal timeout
    assert rows[0]["error_mm"] > 20.0
