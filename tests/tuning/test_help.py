"""armctl tune --help and armctl sweep --help as a user runs them: every help
string of the two subcommands is formatted (argparse expands % in help text,
so a literal percent sign must be written %%), exit 0, no traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.mark.parametrize("command", ["tune", "sweep"])
def test_help_prints_without_a_traceback(command):
    r = subprocess.run([sys.executable, "-m", "armhil.cli.main", command, "--help"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Traceback" not in r.stderr and "Error" not in r.stderr, r.stderr
    assert r.stdout.startswith(f"usage: armctl {command}"), r.stdout[:200]
    assert "exit codes" in r.stdout
    assert "%%" not in r.stdout       # a %% where argparse does not format (description, epilog)
