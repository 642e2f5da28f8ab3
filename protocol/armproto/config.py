"""Configs from configs/*.toml. Precedence: command line > environment > file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from . import ROOT
from .errors import ArmhilError

CONFIG_DIR = ROOT / "configs"


def load_toml(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ArmhilError(f"config file not found: {path}") from None
    except tomllib.TOMLDecodeError as e:
        raise ArmhilError(f"{path}: {e}") from None


def robot(path: str | Path | None = None) -> dict[str, Any]:
    return load_toml(path or CONFIG_DIR / "robot.toml")


def rates(path: str | Path | None = None) -> dict[str, Any]:
    return load_toml(path or CONFIG_DIR / "rates.toml")


def bus(path: str | Path | None = None) -> dict[str, Any]:
    return load_toml(path or CONFIG_DIR / "bus.toml")


def control(path: str | Path | None = None) -> dict[str, Any]:
    return load_toml(path or CONFIG_DIR / "control.toml")


def gains(preset: str) -> dict[str, list[float]]:
    """A gain preset by name (configs/gains/NAME.toml) or by path."""
    p = Path(preset)
    if not p.suffix:
        p = CONFIG_DIR / "gains" / f"{preset}.toml"
    if not p.exists():
        names = sorted(x.stem for x in (CONFIG_DIR / "gains").glob("*.toml"))
        raise ArmhilError(f"unknown gain preset {preset!r} (have: {', '.join(names)})")
    g = load_toml(p)
    for key in ("p", "i", "d", "i_clamp"):
        v = g.get(key)
        if not (isinstance(v, list) and len(v) == 3 and all(isinstance(x, (int, float)) for x in v)):
            raise ArmhilError(f"{p}: {key!r} must be a list of three numbers")
    return g
