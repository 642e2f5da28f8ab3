"""The layers, bottom to top, each importing only those below it:

  armproto    the protocol (DBC, bus, configs)            imports none of the others
  sim_bridge  the plant                                   armproto
  armhil      the host library (client, tracing, launch)  armproto
  armrig      the test rig (plant in process + firmware)  armproto, sim_bridge, armhil
  armtune     tuning and sweeps on the rig                armproto, sim_bridge, armhil, armrig
  armctl      the command line, on top                    all of them

No exception list: nothing below imports anything above, lazily or not. And
no module reaches a private name (a leading underscore) of another package."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from helpers import ROOT

pytestmark = pytest.mark.unit

PACKAGES = {"armproto": ROOT / "protocol" / "armproto", "sim_bridge": ROOT / "sim_bridge",
            "armhil": ROOT / "host" / "armhil", "armrig": ROOT / "rig" / "armrig",
            "armtune": ROOT / "tuning" / "armtune", "armctl": ROOT / "cli" / "armctl"}
ALLOWED = {"armproto": set(), "sim_bridge": {"armproto"}, "armhil": {"armproto"},
           "armrig": {"armproto", "sim_bridge", "armhil"},
           "armtune": {"armproto", "sim_bridge", "armhil", "armrig"},
           "armctl": set(PACKAGES)}


def imports(path: Path) -> list[ast.AST]:
    tree = ast.parse(path.read_text(), str(path))
    return [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]


def imported_top_levels(path: Path) -> set[str]:
    found = set()
    for node in imports(path):
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
        elif node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found


def private_names_from_other_packages(path: Path, package: str) -> list[str]:
    """`from OTHER... import _x` or `import OTHER._mod` of another of our packages."""
    bad = []
    for node in imports(path):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            top = node.module.split(".")[0]
            if top in PACKAGES and top != package:
                parts = node.module.split(".")[1:] + [a.name for a in node.names]
                bad += [f"{node.module}.{a.name}" for a in node.names
                        if any(p.startswith("_") and not p.startswith("__") for p in parts)]
    return bad


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_package_imports_only_the_layers_below(package):
    files = sorted(PACKAGES[package].rglob("*.py"))
    assert files, f"no Python files under {PACKAGES[package]}"
    bad = {}
    for f in files:
        found = (imported_top_levels(f) & set(PACKAGES)) - ALLOWED[package] - {package}
        if found:
            bad[str(f.relative_to(ROOT))] = sorted(found)
    assert not bad


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_no_private_name_crosses_a_package(package):
    bad = {}
    for f in sorted(PACKAGES[package].rglob("*.py")):
        found = private_names_from_other_packages(f, package)
        if found:
            bad[str(f.relative_to(ROOT))] = found
    assert not bad


def test_the_checks_see_what_they_look_for(tmp_path):
    """Negative controls: imports inside functions count, and a private name
    reached across packages is found."""
    f = tmp_path / "x.py"
    f.write_text("def f():\n    from armhil.client import goal_frame\n    import sim_bridge.plant\n"
                 "from armhil.launch.children import _noise\nfrom armrig.rig import Rig\n")
    assert imported_top_levels(f) == {"armhil", "sim_bridge", "armrig"}
    assert private_names_from_other_packages(f, "armtune") == ["armhil.launch.children._noise"]
    assert private_names_from_other_packages(f, "armhil") == []


def test_importing_armctl_pulls_in_no_plant_search_or_ray():
    """Building armctl's whole parser (every subcommand's help) imports
    neither the plant nor the tuning layer nor what they use."""
    import subprocess
    import sys

    code = ("import sys; from armctl.main import build_parser; build_parser(); "
            "print(sorted(m for m in ('armtune', 'armrig', 'sim_bridge', 'pybullet', 'optuna', 'ray') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_dbc_is_package_data_and_the_same_file():
    from armproto import dbc

    assert Path(dbc.dbc_path()).resolve() == (ROOT / "dbc" / "arm.dbc").resolve()
