"""Fixtures of the tuning tests: armctl as a user runs it (a subprocess from
this directory's checkout), and a trial runner inside the test's namespace."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ARMCTL = [sys.executable, "-m", "armhil.cli.main"]


@pytest.fixture
def armctl(tmp_path):
    def run(*args, timeout=900):
        env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
        r = subprocess.run([*ARMCTL, *map(str, args)], capture_output=True, text=True, cwd=tmp_path,
                           timeout=timeout, env=env)
        return r
    return run
