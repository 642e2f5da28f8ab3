"""Fixtures of the end-to-end tests: make run (tests/helpers/makerun.py), CPU-bound
processes beside it, the firmware with the test as its plant
(tests/helpers/scripted_plant.py)."""

from __future__ import annotations

import subprocess

import pytest

from helpers.makerun import MakeRun
from helpers.scripted_plant import FakePlant, scripted_firmware


@pytest.fixture
def make_run(tmp_path):
    """make_run(name, *VARS) -> a started MakeRun (stopped at teardown)."""
    runs = []
    root = tmp_path / "run"

    def start(name: str, *make_vars: str) -> MakeRun:
        r = MakeRun(root, name, *make_vars).start()
        runs.append(r)
        return r

    start.root = root
    yield start
    for r in runs:
        r.stop()


@pytest.fixture
def busy_loops():
    """busy_loops(n): n CPU-bound processes (a user's busy laptop), killed at teardown."""
    procs = []

    def start(n: int):
        for _ in range(n):
            procs.append(subprocess.Popen(["sh", "-c", "while :; do :; done"]))

    yield start
    for p in procs:
        p.kill()
        p.wait()


@pytest.fixture
def plant(bus_channel, tmp_path):
    """The firmware in lockstep, the test as its plant (FakePlant, not booted yet)."""
    with scripted_firmware(*bus_channel, tmp_path) as bus:
        yield FakePlant(bus)
