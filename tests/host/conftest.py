"""Fixtures of the host library's tests."""

from __future__ import annotations

import pytest

from helpers import trace


@pytest.fixture(scope="session")
def traced_run(tmp_path_factory):
    """One traced run (helpers.trace.traced_run) for every test that reads it."""
    return trace.traced_run(tmp_path_factory.mktemp("traced"))
