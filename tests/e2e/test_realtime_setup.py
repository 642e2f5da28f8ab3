"""The free-running real-time mode's set-up, as the kernel reports it: where
SCHED_FIFO is granted, firmware and plant also lock their memory (a page
fault in the loop is a missed tick); where it is not, they do not ask."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

pytestmark = pytest.mark.stack


def vm_locked_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmLck:"):
            return int(line.split()[1])
    raise AssertionError(f"no VmLck in /proc/{pid}/status")


def test_realtime_processes_lock_memory_when_given_fifo(make_stack):
    stack, _ = make_stack(lockstep=False, realtime_sched=True)
    sched = stack.scheduling()
    assert set(sched) == {"firmware", "plant"}, sched
    for name, p in stack.children.items():
        fifo = os.sched_getscheduler(p.pid) == os.SCHED_FIFO
        locked = vm_locked_kb(p.pid)
        assert (locked > 0) == fifo, (name, sched[name], locked)
        assert ("memory locked" in sched[name]) == fifo, sched[name]
