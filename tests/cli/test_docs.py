"""Every command the README and docs/ show in a shell block is one that
exists as printed: each `make TARGET VAR=...` is a target make knows (a dry
run), each `armctl ...` parses with armctl's own parser (subcommand,
options, their values), each `pytest ... --armhil-*` option is the plugin's.
(Running them is the other tests' job; this catches a page that drifted.)"""

from __future__ import annotations

import re
import shlex
import subprocess

import pytest

from helpers import ROOT

pytestmark = pytest.mark.unit

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def shell_lines():
    out = []
    for page in PAGES:
        for block in re.findall(r"```sh\n(.*?)```", page.read_text(), re.S):
            for line in block.splitlines():
                line = line.split(" # ")[0].strip().rstrip("\\").strip()
                if line and not line.startswith("#"):
                    out.append((page.name, line))
    return out


LINES = shell_lines()


def words(line: str) -> list[str]:
    return shlex.split(line.split("|")[0].split("&&")[0])


def test_the_pages_show_commands():
    assert len(LINES) > 30


@pytest.mark.parametrize("page, line", [x for x in LINES if words(x[1])[:1] == ["make"]],
                         ids=lambda v: v if isinstance(v, str) and " " in v else None)
def test_make_targets_exist(page, line):
    w = words(line)
    if any("[" in x for x in w):
        pytest.fail(f"{page}: {line!r}: a make line in a sh block must run as printed")
    r = subprocess.run(["make", "-n", "-C", str(ROOT), *w[1:]], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, f"{page}: {line}: {r.stderr.strip()}"


@pytest.mark.parametrize("page, line", [x for x in LINES if words(x[1])[:1] in (["armctl"], [".venv/bin/armctl"])],
                         ids=lambda v: v if isinstance(v, str) and " " in v else None)
def test_armctl_lines_parse(page, line):
    from armctl.main import build_parser, bus_options_last

    argv = bus_options_last(words(line)[1:])
    try:
        build_parser().parse_args(argv)
    except SystemExit as e:
        pytest.fail(f"{page}: {line!r} does not parse (exit {e.code})")


@pytest.mark.parametrize("page, line", [x for x in LINES if "pytest" in words(x[1])[:1][0]],
                         ids=lambda v: v if isinstance(v, str) and " " in v else None)
def test_pytest_options_are_the_plugins(page, line):
    from armrig import plugin

    known = set()

    class Group:
        def addoption(self, name, **kw):
            known.add(name)

    class Parser:
        def getgroup(self, *a, **k):
            return Group()

    plugin.pytest_addoption(Parser())
    for w in words(line):
        if w.startswith("--armhil"):
            assert w.split("=")[0] in known, f"{page}: {line}: {w} is not an option of the plugin"
