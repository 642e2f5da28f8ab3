"""Where the stack's processes run: in lockstep firmware and plant share one
CPU (they only ever run in turn), arms on one bus take the CPUs in turn;
ARMHIL_OLD_PATHS=affinity leaves them to the scheduler."""

from __future__ import annotations

import os

import pytest


def cpus_of(stack):
    return {name: os.sched_getaffinity(p.pid) for name, p in stack.procs.items()}


@pytest.fixture
def two_cpus():
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        pytest.skip("needs two CPUs")
    return cpus


def test_lockstep_firmware_and_plant_share_one_cpu(make_stack, two_cpus, monkeypatch):
    monkeypatch.delenv("ARMHIL_OLD_PATHS", raising=False)
    stack, _ = make_stack(lockstep=True)
    c = cpus_of(stack)
    assert c["firmware"] == c["plant"] == {two_cpus[-1]}
    other, _ = make_stack(lockstep=True, node=2)       # the next arm: the next CPU
    assert cpus_of(other)["plant"] == cpus_of(other)["firmware"] == {two_cpus[-2]}


def test_the_old_path_leaves_placement_to_the_scheduler(make_stack, two_cpus, monkeypatch):
    monkeypatch.setenv("ARMHIL_OLD_PATHS", "affinity")
    stack, _ = make_stack(lockstep=True)
    c = cpus_of(stack)
    assert c["firmware"] == c["plant"] == set(two_cpus)
