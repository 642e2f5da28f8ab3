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
from pathlib import Path

from .errors import ArmhilError, RejectedError

__all__ = ["ROOT", "ArmhilError", "RejectedError"]

#: Repository root (configs/, dbc/, build/ live here).
ROOT = Path(os.environ.get("ARMHIL_ROOT", Path(__file__).resolve().parents[2]))
