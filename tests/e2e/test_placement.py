"""Where the stack's processes run: in lockstep firmware and plant share one
CPU (they only ever run in turn), arms on one bus take the CPUs in turn; in
real time they are left to the scheduler (SCHED=normal)."""

from __future__ import annotations

import os

import pytest

pytestmark = pytest.mark.stack


def cpus_of(stack):
    return {name: os.sched_getaffinity(c.pid) for name, c in stack.children.items()}


@pytest.fixture
def two_cpus():
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        pytest.skip("needs two CPUs")
    return cpus


def test_lockstep_firmware_and_plant_share_one_cpu(make_stack, two_cpus):
    stack, _ = make_stack(lockstep=True)
    c = cpus_of(stack)
    assert c["firmware"] == c["plant"] == {two_cpus[-1]}
    other, _ = make_stack(lockstep=True, node=2)       # the next arm: the next CPU
    assert cpus_of(other)["plant"] == cpus_of(other)["firmware"] == {two_cpus[-2]}


def test_normal_real_time_leaves_placement_to_the_scheduler(make_stack, two_cpus):
    stack, _ = make_stack(lockstep=False, realtime_sched=False)
    c = cpus_of(stack)
    assert c["firmware"] == c["plant"] == set(two_cpus)
