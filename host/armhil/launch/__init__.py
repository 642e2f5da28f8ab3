"""The one launch layer: starting the firmware (any build: a Linux executable
or the Cortex-M4 image under QEMU) and the plant as child processes, their
command lines from configs/ through the firmware's option table, setup before
exec, readiness, liveness and stopping. Everything that starts a firmware
uses it as it is: `armctl run`, the test rig (armrig), the tuning trials, the
benchmarks.

  armhil.launch.firmware  Firmware.at(path), its argv (the option table)
  armhil.launch.children  Child (start, ready, check, report), stop, child_setup
  armhil.launch.stack     Stack: firmware + plant processes on one bus
"""

from .children import Child, ChildDied, child_setup, exit_words, log_tail, stop
from .firmware import FIRMWARE, Firmware
from .stack import Stack, check_payload, lockstep_cpu, plant_cmd

__all__ = ["Child", "ChildDied", "FIRMWARE", "Firmware", "Stack", "check_payload", "child_setup",
           "exit_words", "lockstep_cpu", "log_tail", "plant_cmd", "stop"]
