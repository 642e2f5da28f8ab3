"""armrig: a test rig for the arm's firmware.

The real firmware (your build, or the Cortex-M4 image) and the real PyBullet
plant in lockstep on a private bus, driven tick by tick, every frame recorded
with the plant's truth beside it:

  armrig.rig       Rig: start, actions (goal, joint targets, gains, parameters,
                   commands, payload, faults, raw frames), run, the recording
  armrig.record    Recording: frames at ticks, decoded as numpy columns; truth;
                   save and load (can.log + truth.csv)
  armrig.expect    assertions whose messages name tick, signal and values
  armrig.scenario  TOML scenario files: load (checked) and run
  armrig.golden    keep a run, compare a later one with it
  armrig.plugin    the pytest plugin: `rig` fixture, --armhil-* options, scenarios as tests

It sits above the host library (armhil) and the plant (sim_bridge), which
never import it; the tuning layer and armctl use it.
"""

import armproto  # noqa: F401  (first: how it imports python-can)

from .record import Recording, Truth
from .rig import Ack, Event, Goal, Rig, RigError

__all__ = ["Ack", "Event", "Goal", "Recording", "Rig", "RigError", "Truth"]
