"""armtune: gain tuning and parameter sweeps over CAN, on trials of the real
firmware and the real plant in lockstep (the top layer: it may use armproto,
armhil and sim_bridge; nothing below imports it, except armctl's `tune` and
`sweep` subcommands, lazily).

  armtune.netns    a private network namespace for the calling process
  armtune.trial    one deterministic trial: spec in, result out
  armtune.runner   many trials: a local process pool or Ray tasks
"""
