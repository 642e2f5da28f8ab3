"""armproto: the armhil protocol as every Python side speaks it.

One home for what the host tool (host/armhil) and the plant (sim_bridge)
share, so that neither imports the other:

  armproto.dbc      dbc/arm.dbc (package data) loaded with cantools: frame
                    ids and the node-id rule, encode/decode, a frame iterator,
                    the value tables as names
  armproto.ticks    the encoder tick (the control loop's alive counter) unwrapped
  armproto.bus      bus selection (vcan0 or udp_multicast), opening a bus
  armproto.netguard the isolation guard: udp_multicast only where loopback is
                    the only interface up
  armproto.config   configs/*.toml (command line > environment > file)
  armproto.urdf     the arm's URDF, generated from configs/robot.toml (plant and tracer)
  armproto.errors   the error base every armhil tool reports with
"""

import os
import sys
from pathlib import Path

from .errors import ArmhilError, RejectedError


def _import_can_without_mf4() -> None:
    """python-can imports asammdf at its own import when asammdf is
    installed (can.io.mf4, for .mf4 logs), and asammdf imports pandas: 0.6 s
    of CPU at the start of every process that imports can (armctl status took
    1.3 s, half of it this; a stack test starts dozens). So can is imported
    here as if asammdf were absent, and armhil.canlog.check_suffix, the one
    gate every CAN log passes, loads .mf4 support when a .mf4 log is named
    (enable_mf4). Whoever imported can or asammdf already keeps what it has."""
    if "can" in sys.modules or "asammdf" in sys.modules:
        return
    sys.modules["asammdf"] = None          # `import asammdf` raises ImportError meanwhile
    try:
        import can  # noqa: F401
    finally:
        del sys.modules["asammdf"]


def enable_mf4() -> None:
    """python-can's .mf4 reader and writer, with asammdf loaded (ImportError
    when it is not installed). can.io.mf4 is re-run in its own namespace, so
    the classes can.Logger and can.LogReader already hold see asammdf too."""
    import importlib

    import can.io.mf4 as mf4

    if mf4.asammdf is None:
        import asammdf  # noqa: F401
        importlib.reload(mf4)


_import_can_without_mf4()

__all__ = ["ROOT", "ArmhilError", "RejectedError"]

#: Repository root (configs/, dbc/, build/ live here).
ROOT = Path(os.environ.get("ARMHIL_ROOT", Path(__file__).resolve().parents[2]))
