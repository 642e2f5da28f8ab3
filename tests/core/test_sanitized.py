"""The core's host unit tests under -fsanitize=address,undefined
-fno-sanitize-recover=all: build/csan/test_core_sanitized (the runner
tests/csan/run.c and a suite per subject, tests/csan/test_*.c, on the C test harness
tests/harness, over the core's sanitised variant), built by `make test` before
pytest starts (make sanitize-test).

Pass criteria: the program runs to its end ("1..N") with no sanitizer report
on stderr (any undefined behaviour or bad memory access aborts it with
one), and every test case in it passes (exit status 0)."""

from __future__ import annotations

import os
import re
import subprocess

import pytest

from helpers import built

pytestmark = pytest.mark.unit

REPORT = re.compile(r"runtime error|AddressSanitizer|LeakSanitizer|UndefinedBehaviorSanitizer")


@pytest.fixture(scope="module")
def run():
    binary = built("csan/test_core_sanitized")
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0",
               UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
    return subprocess.run([str(binary)], capture_output=True, text=True, timeout=600, env=env)


def test_no_sanitizer_report(run):
    reports = [line for line in run.stderr.splitlines() if REPORT.search(line)]
    assert not reports, "sanitizer report:\n" + run.stderr[-4000:]
    assert re.search(r"^1\.\.\d+$", run.stdout, re.M), \
        f"the program did not run to its end (status {run.returncode}):\n{run.stdout[-2000:]}"


def test_every_case_passes(run):
    failed = [line for line in run.stdout.splitlines() if line.startswith(("not ok", "#   "))]
    assert run.returncode == 0 and not failed, "\n".join(failed) or run.stderr[-2000:]
