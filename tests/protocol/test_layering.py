"""The plant and the host share the protocol package (armproto) and import
nothing of each other; armproto imports neither."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = {"armproto": ROOT / "protocol" / "armproto", "armhil": ROOT / "host" / "armhil",
            "sim_bridge": ROOT / "sim_bridge"}
FORBIDDEN = {"armproto": {"armhil", "sim_bridge"}, "armhil": {"sim_bridge"},
             "sim_bridge": {"armhil"}}


def imported_top_levels(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_package_imports_only_what_its_layer_allows(package):
    files = sorted(PACKAGES[package].rglob("*.py"))
    assert files, f"no Python files under {PACKAGES[package]}"
    bad = {str(f.relative_to(ROOT)): sorted(imported_top_levels(f) & FORBIDDEN[package])
           for f in files}
    assert not {k: v for k, v in bad.items() if v}


def test_the_check_sees_a_forbidden_import(tmp_path):
    """Negative control: the AST walk finds imports inside functions too."""
    f = tmp_path / "x.py"
    f.write_text("def f():\n    from armhil.client import goal_frame\n    import sim_bridge.plant\n")
    assert imported_top_levels(f) == {"armhil", "sim_bridge"}


def test_dbc_is_package_data_and_the_same_file():
    from armproto import dbc

    assert Path(dbc.dbc_path()).resolve() == (ROOT / "dbc" / "arm.dbc").resolve()
