"""The 30 kg payload (seed Tasks I/J) on the rig: the default demo path with
the seed's Table 8 gains, and with gains chosen for gravity compensation, each
goal reached and held (the plant's true tip after a 3 s hold); and, measured,
what the same gains do without gravity compensation. The plant carries the
payload and the firmware's model is told it, as `make demo PAYLOAD=30` does;
Rig.path is the demo's sequence (each goal once the last has ended and, if
reached, been held), deterministic."""

from __future__ import annotations

import pytest

from armhil.geometry import read_goals
from armproto import config
from armrig import Rig
from helpers import ROOT

pytestmark = pytest.mark.stack

DEMO_PATH = ROOT / "configs" / "demo_path.csv"


def path(gains, goals, dwell_s: float) -> list[dict]:
    with Rig(gains=gains, payload_kg=30.0) as rig:
        rig.enable()
        return rig.path(goals, dwell_s=dwell_s)


@pytest.mark.parametrize("gains", ["seed-30kg", "gc-30kg"])
def test_30kg_demo_path_reached_and_held(gains):
    goals = path(gains, read_goals(DEMO_PATH), dwell_s=3.0)
    print(goals)
    reachable = [g for g in goals if g["status"] != "rejected"]
    assert len(reachable) == 5
    for g in reachable:
        assert g["status"] == "reached"       # entered and stayed within 2 mm (so within 5 mm)
        assert g["error_mm"] <= 1.0           # plant truth after 3 s of holding
    assert all(g["reason"] == "outside_outer_shell" for g in goals if g["status"] == "rejected")


def test_without_gravity_compensation_the_seed_30kg_gains_sag():
    """Table 8's joint 2 has no integral: without the feed-forward, p alone
    holds 30 kg at 1 m, so the tip sags by about tau_g / p * l2."""
    preset = dict(config.gains("seed-30kg"), gravity_comp=False)
    (row,) = path(preset, [(1.2, 0.5, 1.4)], dwell_s=0.0)
    assert row["status"] == "aborted"     # never within 2 mm before the 10 s goal timeout
    assert row["error_mm"] > 20.0
