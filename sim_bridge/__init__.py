"""PyBullet plant of the coursework arm, and its CAN bridge.

Modules (pybullet is imported only by `sim_bridge.plant`):

- `sim_bridge.urdf`: the URDF (armproto.urdf generates it from configs/robot.toml).
- `sim_bridge.plant`: `Plant`, the PyBullet model (no CAN). API in its docstring.
- `sim_bridge.loop`: `run_bridge(bus, plant, ...)`, the CAN loop (lockstep, paced or real
  time), and `PlantLoop`, its state and one tick, for a caller that drives the ticks.
- `sim_bridge.codec`: the plant's frames (precomputed codecs, values clamped to the DBC).
- `sim_bridge.ports`: the bus as the loop speaks it (python-can's socket with a kernel filter).
- `sim_bridge.faults`: fault injection (lost, corrupt, duplicate, late frames; frozen or
  stopped encoder; stalled joint; plant restart).
- `sim_bridge.__main__`: the `armhil-plant` CLI (the only place a bus is opened).
"""

from armproto import ArmhilError


class PlantError(ArmhilError):
    """Base of every error sim_bridge reports to a user (one clear line)."""
