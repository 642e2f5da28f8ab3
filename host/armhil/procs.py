"""Stopping child processes: SIGTERM to every one still running, then a wait
for each, SIGKILL for one that has not exited in time."""

from __future__ import annotations

import signal
import subprocess


def stop(procs, timeout_s: float = 10.0) -> None:
    """Stop the subprocess.Popen objects of procs (None entries are skipped)."""
    procs = [p for p in procs if p is not None]
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
