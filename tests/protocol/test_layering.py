"""The plant and the host share the protocol package (armproto) and import
nothing of each other; armproto imports neither. armtune (tuning, sweeps) is
the top layer: it may import all three, and nothing imports it, except
armctl's two entry points `tune` and `sweep` (host/armhil/cli/tune.py,
sweep.py), and those only inside the function that runs the command, so
that importing armhil never pulls in the plant (pybullet), optuna or Ray."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = {"armproto": ROOT / "protocol" / "armproto", "armhil": ROOT / "host" / "armhil",
            "sim_bridge": ROOT / "sim_bridge", "armtune": ROOT / "tuning" / "armtune"}
FORBIDDEN = {"armproto": {"armhil", "sim_bridge", "armtune"}, "armhil": {"sim_bridge", "armtune"},
             "sim_bridge": {"armhil", "armtune"}, "armtune": set()}
#: The only files of a lower layer that may reach armtune, and only lazily.
LAZY_ENTRY_POINTS = {"host/armhil/cli/tune.py": {"armtune"}, "host/armhil/cli/sweep.py": {"armtune"}}


def imported_top_levels(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found


def module_level_imports(path: Path) -> set[str]:
    """Top-level packages imported when the module is imported (not inside a function)."""
    tree = ast.parse(path.read_text(), str(path))
    found = set()

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                visit(child, True)
                continue
            if not in_function:
                if isinstance(child, ast.Import):
                    found.update(a.name.split(".")[0] for a in child.names)
                elif isinstance(child, ast.ImportFrom) and child.level == 0 and child.module:
                    found.add(child.module.split(".")[0])
            visit(child, in_function)

    visit(tree, False)
    return found


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_package_imports_only_what_its_layer_allows(package):
    files = sorted(PACKAGES[package].rglob("*.py"))
    assert files, f"no Python files under {PACKAGES[package]}"
    bad = {}
    for f in files:
        rel = str(f.relative_to(ROOT))
        allowed = LAZY_ENTRY_POINTS.get(rel, set())
        found = (imported_top_levels(f) & FORBIDDEN[package]) - allowed
        found |= module_level_imports(f) & allowed       # the entry points: only lazily
        bad[rel] = sorted(found)
    assert not {k: v for k, v in bad.items() if v}


def test_the_entry_points_exist_and_reach_armtune_lazily():
    for rel, allowed in LAZY_ENTRY_POINTS.items():
        f = ROOT / rel
        assert imported_top_levels(f) & allowed, f"{rel} no longer imports armtune: drop it from the list"
        assert not module_level_imports(f) & allowed


def test_the_lazy_check_sees_a_module_level_import(tmp_path):
    """Negative control of the entry points' rule."""
    f = tmp_path / "x.py"
    f.write_text("import armtune.cli\ndef f():\n    from sim_bridge import plant\n")
    assert module_level_imports(f) == {"armtune"}


def test_importing_armctl_pulls_in_no_plant_search_or_ray():
    """Building armctl's whole parser (every subcommand's help) imports
    neither the tuning layer nor what it uses."""
    import subprocess
    import sys

    code = ("import sys; from armctl.main import build_parser; build_parser(); "
            "print(sorted(m for m in ('armtune', 'sim_bridge', 'pybullet', 'optuna', 'ray') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_check_sees_a_forbidden_import(tmp_path):
    """Negative control: the AST walk finds imports inside functions too."""
    f = tmp_path / "x.py"
    f.write_text("def f():\n    from armhil.client import goal_frame\n    import sim_bridge.plant\n")
    assert imported_top_levels(f) == {"armhil", "sim_bridge"}


def test_dbc_is_package_data_and_the_same_file():
    from armproto import dbc

    assert Path(dbc.dbc_path()).resolve() == (ROOT / "dbc" / "arm.dbc").resolve()
