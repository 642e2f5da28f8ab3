"""armctl busload: the computed table and its JSON, one-line errors with exit
2, exit 1 above --max-percent (no bus; armctl's main() in this process).
On a live bus: tests/cli/test_armctl_stack.py; the figures themselves:
tests/host/test_busload.py."""

from __future__ import annotations

import json

import pytest

from helpers.cli import armctl_here

pytestmark = pytest.mark.unit


def busload(*args):
    return armctl_here("busload", *args)


def test_cli_computed_table_and_json():
    r = busload()
    assert r.returncode == 0, r.stderr
    assert "ENCODER_FEEDBACK" in r.stdout and "event" in r.stdout
    assert "computed worst case: 35.51 % of 1 Mbit/s" in r.stdout
    r = busload("--json", "--nodes", "2", "--bitrate", "1M")
    out = json.loads(r.stdout)
    assert out["computed"]["total"]["percent"] == pytest.approx(71.01)
    assert out["computed"]["nodes"] == 2 and out["config_mismatches"] == []


def test_cli_errors_and_limit():
    r = busload("--bitrate", "fast")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    r = busload("--nodes", "17")
    assert r.returncode == 2
    r = busload("--max-percent", "30")
    assert r.returncode == 1 and "exceeds" in r.stderr
    assert busload("--max-percent", "40").returncode == 0


