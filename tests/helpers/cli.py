"""armctl as a user runs it: a process of this venv's Python, from the
repository root (armctl); and its main() in this process (armctl_here), for
what the parser alone answers: help texts and bad arguments. What a process
adds (the exit status, a closed pipe, the namespace it joins) is tested
with armctl()."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from contextlib import redirect_stderr, redirect_stdout

from . import ROOT

ARMCTL = [sys.executable, "-m", "armctl.main"]

#: every subcommand that talks to the firmware, with arguments a user might give
BUS_COMMANDS = [
    ["goal", "1.2", "0.5", "1.4"], ["goal", "1.2", "0.5", "1.4", "--wait"], ["status"],
    ["enable"], ["disable"], ["clear"], ["estop"], ["gains", "get"],
    ["gains", "set", "1", "--kp", "6000"], ["gains", "load", "seed-unloaded"],
    ["gains", "load-ros", str(ROOT / "configs" / "ros" / "controller_settings.yaml")],
    ["param", "get", "gravity_comp"], ["param", "set", "payload_kg", "30"], ["step", "1", "0.1"],
]


def armctl(*args, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    """armctl ARGS... as a process; its exit code, stdout and stderr (text)."""
    kw.setdefault("cwd", ROOT)
    return subprocess.run([*ARMCTL, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, **kw)


def armctl_here(*args) -> subprocess.CompletedProcess:
    """armctl.main.main(ARGS) in this process: the same exit code, stdout and
    stderr as armctl() gives for anything the parser settles, without a
    Python start-up (~2 s here: python-can's import) per call. A command
    that gets past its parser must not join a namespace from the test's
    process: ARMHIL_NETNS=1 tells it it is in one, so it goes straight to its
    bus (and, outside a namespace, to the guard's refusal)."""
    from armctl.main import main

    argv = [str(a) for a in args]
    out, err = io.StringIO(), io.StringIO()
    saved = os.environ.get("ARMHIL_NETNS")
    os.environ["ARMHIL_NETNS"] = "1"
    try:
        with redirect_stdout(out), redirect_stderr(err):
            try:
                rc = main(argv)
            except SystemExit as e:
                rc = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    finally:
        if saved is None:
            del os.environ["ARMHIL_NETNS"]
        else:
            os.environ["ARMHIL_NETNS"] = saved
    return subprocess.CompletedProcess(["armctl", *argv], rc or 0, out.getvalue(), err.getvalue())
