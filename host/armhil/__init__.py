"""armhil host side: bus selection, protocol (the DBC), configs, the armctl CLI."""

import os
from pathlib import Path

__version__ = "0.1.0"

#: Repository root (configs/, dbc/, build/ live here).
ROOT = Path(os.environ.get("ARMHIL_ROOT", Path(__file__).resolve().parents[2]))


class ArmhilError(Exception):
    """Base of every error armhil reports to a user (one clear line).
    The CLI exits with exit_code: 2 for bad input or set-up, by default."""

    exit_code = 2


class RejectedError(ArmhilError):
    """The firmware answered, and said no (exit code 1)."""

    exit_code = 1
