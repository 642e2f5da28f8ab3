"""Every --help works: every armctl subcommand (nested ones too) and every
`python -m` entry point and script prints its help and exits 0, with no
traceback."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from helpers import ROOT

pytestmark = pytest.mark.unit


def subcommand_paths(parser: argparse.ArgumentParser, prefix=()) -> list[tuple[str, ...]]:
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out.append(prefix + (name,))
                out += subcommand_paths(sub, prefix + (name,))
    return out


def armctl_paths():
    from armctl.main import build_parser

    return [()] + subcommand_paths(build_parser())


@pytest.mark.parametrize("path", armctl_paths(), ids=lambda p: "armctl " + " ".join(p))
def test_armctl_help(path, capsys):
    from armctl.main import main

    with pytest.raises(SystemExit) as e:
        main([*path, "--help"])
    out = capsys.readouterr()
    assert e.value.code == 0, out.err
    assert "usage:" in out.out and "Traceback" not in out.out + out.err


ENTRY_POINTS = [
    [sys.executable, "-m", "armctl.main"], [sys.executable, "-m", "sim_bridge"],
    [sys.executable, "-m", "sim_bridge.urdf"], [sys.executable, "-m", "armhil.m4"],
    [sys.executable, "-m", "armhil.nsbridge"], [sys.executable, "-m", "armtune.trial"],
    *([sys.executable, str(p)] for p in sorted((ROOT / "scripts").glob("*.py"))),
    *([sys.executable, str(p)] for p in sorted((ROOT / "bench").glob("*.py"))
      if "__main__" in p.read_text()),
]


def test_the_list_is_every_entry_point():
    """A new `python -m` package or script is either listed here or found."""

    mains = {p.parent.name for p in ROOT.glob("*/**/__main__.py") if ".venv" not in p.parts}
    listed = {c[2].split(".")[-1] if c[1] == "-m" else "" for c in ENTRY_POINTS}
    assert mains <= listed | {"m4"}, mains - listed


@pytest.mark.parametrize("cmd", ENTRY_POINTS, ids=lambda c: " ".join(c[1:]).replace(str(ROOT) + "/", ""))
def test_entry_point_help(cmd):
    r = subprocess.run([*cmd, "--help"], capture_output=True, text=True, timeout=60, cwd=ROOT,
                       stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "usage:" in r.stdout.lower(), r.stdout + r.stderr
    assert "Traceback" not in r.stdout + r.stderr
