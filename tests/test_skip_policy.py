"""The CI skip policy (tests/skip_policy.py) fails a session that skipped a
check CI should have run, and prints every skip."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

HERE = Path(__file__).resolve().parent


@pytest.mark.parametrize("ci,rc", [("true", 1), ("", 0)])
def test_an_unlisted_skip_fails_ci_only(tmp_path, ci, rc):
    (tmp_path / "test_inner.py").write_text("import pytest\n\ndef test_needs_a_tool():\n"
                                            "    pytest.skip('the tool is missing')\n")
    env = dict(os.environ, CI=ci, PYTHONPATH=str(HERE))
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "skip_policy", "-p", "no:cacheprovider",
                        "-p", "no:armhil", "-p", "no:xdist", "-p", "no:hypothesispytest",
                        "--rootdir", str(tmp_path), str(tmp_path / "test_inner.py")],
                       capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert r.returncode == rc, r.stdout
    assert "NOT ALLOWED: test_inner.py::test_needs_a_tool: Skipped: the tool is missing" in r.stdout
