"""armtune: gain tuning and parameter sweeps, on trials of the real firmware
and the real plant in lockstep on the test rig (armrig). It sits above armrig;
only armctl (`tune`, `sweep`) and the benchmarks import it.

  armtune.spec     a trial as data: gains, moves, plant and model
  armtune.driver   a trial's moves on a rig, measured on the plant's state
  armtune.trial    one deterministic trial: spec in, result out
  armtune.runner   many trials: a local process pool or Ray tasks
  armtune.tuner    armctl tune (optuna); armtune.sweep: armctl sweep
"""
