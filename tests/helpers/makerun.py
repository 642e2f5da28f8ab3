"""`make run` as a user runs it: started from make, reached from a second
"terminal" through scripts/armhil-ns exec, stopped with SIGINT (Ctrl-C)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from . import ROOT
from .bus import ANSWER_S
from .cli import ARMCTL

NS = ROOT / "scripts" / "armhil-ns"
BUS_STATS = [sys.executable, str(ROOT / "tests" / "helpers" / "bus_stats.py")]


class MakeRun:
    """One `make run RUN=name VAR=...` in its own process group."""

    def __init__(self, run_root: Path, name: str, *make_vars: str):
        self.name, self.vars = name, list(make_vars)
        self.env = dict(os.environ, ARMHIL_RUN_ROOT=str(run_root))
        self.env.pop("ARMHIL_RUN", None)
        self.log = run_root.parent / f"make-run-{name}.out"
        self.proc = None

    def start(self, up_s: float = 120.0) -> "MakeRun":
        self.proc = subprocess.Popen(["make", "-s", "run", f"RUN={self.name}", *self.vars], cwd=ROOT,
                                     env=self.env, stdout=self.log.open("w"),
                                     stderr=subprocess.STDOUT, start_new_session=True)
        deadline = time.monotonic() + up_s
        while time.monotonic() < deadline:
            if "armhil: running." in self.output():
                return self
            if self.proc.poll() is not None:
                break
            time.sleep(0.2)
        out = self.output()
        self.stop()
        pytest.fail(f"make run RUN={self.name} did not come up:\n{out}")

    def wait_for(self, text: str, wall_s: float = 60.0) -> str:
        """The output once it holds text (a hang guard, not a time limit)."""
        deadline = time.monotonic() + wall_s
        while text not in (out := self.output()):
            if time.monotonic() > deadline or self.proc.poll() is not None:
                pytest.fail(f"make run never printed {text!r}:\n{out}")
            time.sleep(0.1)
        return out

    def output(self) -> str:
        return self.log.read_text() if self.log.exists() else ""

    def exec(self, *cmd: str, timeout: float = 120.0, **kw) -> subprocess.CompletedProcess:
        """CMD on this stack's bus, as a user's second terminal runs it."""
        return subprocess.run([str(NS), "exec", "--run", self.name, "--", *cmd], cwd=ROOT,
                              env=self.env, capture_output=True, text=True, timeout=timeout, **kw)

    def armctl(self, *args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
        """armctl ARGS on this stack's bus (a command that talks to the
        firmware), its answers awaited ANSWER_S: a loaded machine's pauses are
        not what a make-run test checks."""
        return self.exec(*ARMCTL, *args, "--timeout", str(ANSWER_S), timeout=timeout)

    def popen(self, *cmd: str) -> subprocess.Popen:
        return subprocess.Popen([str(NS), "exec", "--run", self.name, "--", *cmd], cwd=ROOT,
                                env=self.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)

    def stats(self, ticks: int) -> dict:
        r = self.exec(*BUS_STATS, "--ticks", str(ticks), timeout=900)
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)

    def stop(self) -> str:
        """Ctrl-C: SIGINT to the whole process group, as a terminal sends it."""
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        return self.output()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()


