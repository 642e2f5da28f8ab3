"""Every test is in exactly one tier (tests/tier_policy.py): unit, stack or
soak, declared by its module. Checked three ways: each test module's
source declares one (and no test marks another), every test collected in
this session has one, and the plugin stops a session that collects a test
without one (or with two) before anything runs, proven on modules made for
the purpose in a folder of their own."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tier_policy import TIERS, tiers_of

pytestmark = pytest.mark.unit

HERE = Path(__file__).resolve().parent


def tier_marks(node: ast.AST) -> list[str]:
    """The tiers named as pytest.mark.TIER anywhere in node."""
    return [n.attr for n in ast.walk(node) if isinstance(n, ast.Attribute) and n.attr in TIERS
            and isinstance(n.value, ast.Attribute) and n.value.attr == "mark"]


def declared(path: Path) -> tuple[list[str], list[str]]:
    """(tiers of the module's pytestmark, tiers marked anywhere else: on a
    test, a class, a pytest.param)."""
    tree = ast.parse(path.read_text(), str(path))
    module, other = [], []
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "pytestmark"
                                                for t in node.targets):
            module += tier_marks(node.value)
        else:
            other += tier_marks(node)
    return module, other


def test_every_test_module_declares_exactly_one_tier():
    files = sorted(HERE.rglob("test_*.py"))
    assert len(files) > 50
    bad = {}
    for f in files:
        module, other = declared(f)
        if len(module) != 1 or other:
            bad[str(f.relative_to(HERE))] = {"pytestmark": module, "elsewhere": other}
    assert not bad, f"each test module declares exactly one of {sorted(TIERS)}: {bad}"


def test_the_source_check_sees_what_it_looks_for(tmp_path):
    f = tmp_path / "test_x.py"
    f.write_text("import pytest\npytestmark = [pytest.mark.stack, pytest.mark.usefixtures('a')]\n"
                 "@pytest.mark.unit\ndef test_a(): pass\n"
                 "@pytest.mark.parametrize('x', [pytest.param(1, marks=pytest.mark.soak)])\n"
                 "def test_b(x): pass\n")
    assert declared(f) == (["stack"], ["unit", "soak"])


def test_every_collected_test_has_one_tier(request):
    items = request.session.items
    assert items
    assert all(len(tiers_of(item)) == 1 for item in items)


def pytest_in(folder: Path, *args: str) -> subprocess.CompletedProcess:
    """pytest on folder with the tier plugin and none of ours or the venv's."""
    env = dict(os.environ, PYTHONPATH=str(HERE))
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "tier_policy",
                           "-p", "no:cacheprovider", "-p", "no:armhil", "-p", "no:xdist",
                           "-p", "no:hypothesispytest", "--rootdir", str(folder), str(folder), *args],
                          capture_output=True, text=True, env=env, cwd=folder, timeout=120)


def module(tier: str | None, body: str = "    pass\n", name: str = "test_it") -> str:
    mark = f"pytestmark = pytest.mark.{tier}\n" if tier else ""
    return f"import pytest\n\n{mark}\n\ndef {name}():\n{body}"


@pytest.mark.parametrize("select", [[], ["-m", "unit"]], ids=["all", "-m unit"])
def test_a_test_without_exactly_one_tier_stops_the_session(tmp_path, select):
    (tmp_path / "test_marked.py").write_text(module("unit"))
    (tmp_path / "test_unmarked.py").write_text(module(None))
    (tmp_path / "test_twice.py").write_text(module("unit").replace("\ndef", "@pytest.mark.soak\ndef"))
    r = pytest_in(tmp_path, *select)
    out = r.stdout + r.stderr
    assert r.returncode == pytest.ExitCode.USAGE_ERROR, out
    assert "2 test(s) without exactly one tier" in out, out
    assert "test_unmarked.py::test_it: no tier" in out and "test_twice.py::test_it: soak, unit" in out
    assert "passed" not in out                       # nothing ran, test_marked.py neither


def test_tiered_tests_run_and_a_unit_test_in_a_network_namespace_fails(tmp_path):
    """-m selects by tier; a unit test that needs a namespace (here it makes
    one) is not a unit test."""
    (tmp_path / "test_unit.py").write_text(module("unit"))
    (tmp_path / "test_stack.py").write_text(module("stack"))
    new_user = "" if os.geteuid() == 0 else " | 0x10000000"          # CLONE_NEWUSER
    (tmp_path / "test_netns.py").write_text("import ctypes\n" + module("unit", (
        "    libc = ctypes.CDLL(None, use_errno=True)\n"
        f"    assert libc.unshare(0x40000000{new_user}) == 0, ctypes.get_errno()   # CLONE_NEWNET\n")))
    r = pytest_in(tmp_path, "-m", "unit")
    out = r.stdout + r.stderr
    assert r.returncode == 1, out
    assert "1 failed, 1 passed, 1 deselected" in out, out
    assert "test_netns.py::test_it" in out and \
        "moved the test process into another network namespace" in out, out
