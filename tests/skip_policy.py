"""pytest plugin: skips in CI (loaded by tests/conftest.py)."""

from __future__ import annotations

import os

import pytest

# ---- skips in CI ---------------------------------------------------------------------
#
# CI installs every tool the suite uses, so a skip there means a check that did
# not run. With CI=true (.ci/run sets it) the session fails on any skip that is
# not on this short list, and the list of skips is printed either way.

#: test node id (without parameters) -> why it may skip in CI
ALLOWED_SKIPS = {
    "tests/port/test_can_link.py::test_socketcan_round_trip_on_vcan0":
        "these machines' kernel has no SocketCAN; `make test-vcan` (in CI) runs it in a VM",
}


def _in_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


_SKIPS: list[tuple[str, str, bool]] = []     # (node id, reason, allowed)


def pytest_runtest_logreport(report):
    if report.skipped:
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        _SKIPS.append((report.nodeid, reason, report.nodeid.split("[")[0] in ALLOWED_SKIPS))


@pytest.hookimpl(tryfirst=True)
def pytest_sessionfinish(session, exitstatus):
    if _in_ci() and any(not ok for _, _, ok in _SKIPS) and session.exitstatus == 0:
        session.exitstatus = 1


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if not _SKIPS:
        return
    terminalreporter.section("skips")
    for nodeid, reason, ok in _SKIPS:
        terminalreporter.write_line(f"{'allowed' if ok else 'NOT ALLOWED'}: {nodeid}: {reason}")
    bad = sum(not ok for _, _, ok in _SKIPS)
    if bad and _in_ci():
        terminalreporter.write_line(f"CI: {bad} test(s) skipped that must run in CI "
                                    "(tests/conftest.py ALLOWED_SKIPS): the session fails", red=True)
