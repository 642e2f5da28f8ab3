"""PyBullet plant of the coursework arm, and its CAN bridge.

Modules (pybullet is imported only by `sim_bridge.plant`):

- `sim_bridge.urdf`: the URDF (armproto.urdf generates it from configs/robot.toml).
- `sim_bridge.plant`: `Plant`, the PyBullet model (no CAN). API in its docstring.
- `sim_bridge.bridge`: `run_bridge(bus, plant, ...)`, the CAN loop (lockstep or real time).
- `sim_bridge.faults`: fault injection (lost, corrupt, duplicate, late frames; frozen or
  stopped encoder; stalled joint; plant restart).
- `sim_bridge.__main__`: the `armhil-plant` CLI (the only place a bus is opened).
"""

from armproto import ArmhilError


class PlantError(ArmhilError):
    """Base of every error sim_bridge reports to a user (one clear line)."""
