"""A stack: the firmware and the plant as two child processes on one bus,
what `armctl run` (make run) and the tests of the separate processes use.
(armrig.Rig is the deterministic alternative: the plant in the caller's
process, frames scheduled at ticks.)

    stack = Stack(lockstep=True, gains="default")
    stack.start(bus)            # both up, the firmware ENABLED; returns its status
    ...                         # the caller talks to it over bus
    stack.check_alive()         # ChildDied with the signal/exit and the log lines that say why
    stack.stop()

Modes: lockstep with rtf: paced to the wall clock at that real-time factor;
lockstep without: as fast as the loop runs; not lockstep: free-running real
time (realtime_sched asks for SCHED_FIFO and a CPU each, where permitted).
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import can

from armproto import ROOT, ArmhilError, config
from armproto.bus import link_spec, resolve

from ..client import read_status, send_command
from .children import Child, stop
from .firmware import Firmware


def plant_cmd(interface: str, channel: str, node: int, lockstep: bool,
              payload: float | None, allow_real_network: bool = False,
              rtf: float | None = None) -> list[str]:
    """argv of the plant process (`python -m sim_bridge`) for a bus and mode."""
    cmd = [sys.executable, "-m", "sim_bridge", "-i", interface, "-c", channel,
           "--node", str(node), "--quiet"]
    if lockstep:
        cmd.append("--lockstep")
        if rtf is not None:
            cmd += ["--rtf", repr(float(rtf))]
    if payload is not None:
        cmd += ["--payload", repr(float(payload))]
    if allow_real_network:
        cmd.append("--allow-real-network")
    return cmd


def startup_timeout_s() -> float:
    """configs/bus.toml startup_timeout_s: how long each start-up step may take."""
    v = config.bus().get("startup_timeout_s")
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 < v <= 86400):
        raise ArmhilError(f"configs/bus.toml: startup_timeout_s must be a number of seconds "
                          f"0 < S <= 86400, got {v!r}")
    return float(v)


def check_payload(payload: float | None) -> None:
    if payload is not None and not (math.isfinite(payload) and 0.0 <= payload <= 200.0):
        raise ArmhilError(f"payload must be 0..200 kg, got {payload}")


def lockstep_cpu(node: int) -> int | None:
    """The CPU a lockstep firmware-plant pair shares, or None (one CPU). The
    two only ever run in turn (encoder frame, step, torque frame, step), so
    on one CPU each hands over to the other by a local wake-up; on two, every
    hand-over wakes an idle CPU (an inter-processor interrupt and, in a VM, an
    exit), which cost more than the work itself (RTT 56 -> 8 us p50, 3.1x the
    ticks/s). The host and the other CPUs stay free for tracing. Arms on one
    bus (node ids) take the CPUs in turn from the last."""
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        return None
    return cpus[-1 - (max(node, 1) - 1) % len(cpus)]


def _locked_text(pid: int) -> str:
    """", memory locked" when the kernel says the process's pages are locked
    (VmLck in /proc/PID/status)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmLck:"):
                return ", memory locked" if int(line.split()[1]) > 0 else ""
    except (OSError, ValueError, IndexError):
        pass
    return ""


class Stack:
    def __init__(self, *, lockstep: bool, gains: str = "default", payload: float | None = None,
                 interface: str | None = None, channel: str | None = None, node: int | None = None,
                 log_dir: Path | None = None, allow_real_network: bool = False,
                 plant_extra: list[str] | None = None, firmware_extra: list[str] | None = None,
                 rtf: float | None = None, realtime_sched: bool = False,
                 firmware: str | Path | Firmware | None = None):
        check_payload(payload)
        if rtf is not None and not (lockstep and math.isfinite(rtf) and 0.0 < rtf <= 1000.0):
            raise ArmhilError(f"the real-time factor paces lockstep and must be 0 < RTF <= 1000, got {rtf}")
        self.interface, self.channel = resolve(interface, channel)
        self.node = int(config.bus().get("node", 1)) if node is None else node
        self.lockstep = lockstep
        self.rtf = rtf
        self.realtime_sched = realtime_sched and not lockstep
        self.gains_name = gains
        self.gains = config.gains(gains)
        self.payload = payload
        self.robot = config.robot()
        self.rates = config.rates()
        self.allow = allow_real_network
        self.firmware = firmware if isinstance(firmware, Firmware) else Firmware.at(firmware)
        self.log_dir = Path(log_dir or ROOT / ".run")
        self.children: dict[str, Child] = {}
        self.plant_extra = list(plant_extra or [])       # e.g. fault injection flags
        self.firmware_extra = list(firmware_extra or [])

    @property
    def mode(self) -> str:
        if not self.lockstep:
            return "realtime"
        return "lockstep" if self.rtf is None else f"paced lockstep at real-time factor {self.rtf:g}"

    @property
    def lockstep_cpu(self) -> int | None:
        return lockstep_cpu(self.node) if self.lockstep else None

    def scheduling(self) -> dict[str, str]:
        """How each running child is scheduled, as the kernel says."""
        out = {}
        for name, c in self.children.items():
            try:
                pol = os.sched_getscheduler(c.pid)
                prio = os.sched_getparam(c.pid).sched_priority
                cpus = sorted(os.sched_getaffinity(c.pid))
            except OSError:
                continue
            kind = {os.SCHED_FIFO: f"SCHED_FIFO {prio}", os.SCHED_RR: f"SCHED_RR {prio}"}.get(
                pol, "normal (SCHED_OTHER)")
            out[name] = f"{kind}, CPU {','.join(map(str, cpus))}" + _locked_text(c.pid)
        return out

    def refuse_if_taken(self, bus: can.BusABC, listen_s: float = 0.3) -> None:
        """On a shared bus (vcan0) another stack may already drive this node."""
        s = read_status(bus, self.node, timeout_s=listen_s)
        if s is not None:
            raise ArmhilError(f"node {self.node} on {self.interface} {self.channel} already has a "
                              f"firmware ({s['state']}, {s['mode']}): another stack is running; "
                              "stop it, or start this one on another node (NODE=2)")

    def start(self, bus: can.BusABC, timeout_s: float | None = None, enable: bool = True):
        """Start plant and firmware; enable the firmware once it reports IDLE
        (it holds the pose the plant starts in) and return its status. Each
        step (the plant built and on the bus, the firmware ready, the
        firmware answering) may take timeout_s (default configs/bus.toml
        startup_timeout_s)."""
        if timeout_s is None:
            timeout_s = startup_timeout_s()
        cpu = self.lockstep_cpu
        last = None
        try:
            self.children["plant"] = Child.start(
                "plant", plant_cmd(self.interface, self.channel, self.node, self.lockstep,
                                   self.payload, self.allow, self.rtf) + self.plant_extra,
                self.log_dir / "plant.log", ready=True, ready_timeout_s=timeout_s,
                realtime_sched=self.realtime_sched, cpu=cpu)
            self.children["firmware"] = Child.start(
                "firmware", self.firmware.command(
                    link_spec(self.interface, self.channel), node=self.node, lockstep=self.lockstep,
                    gains=self.gains, robot=self.robot, rates=self.rates, payload=self.payload,
                    allow_real_network=self.allow, extra=self.firmware_extra),
                self.log_dir / "firmware.log", ready=True, ready_timeout_s=timeout_s,
                realtime_sched=self.realtime_sched, cpu=cpu)
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                self.check_alive()
                s = read_status(bus, self.node, timeout_s=0.5)
                if s:
                    last = s
                if s and (s["state"] == "ENABLED" or (s["state"] == "IDLE" and not enable)):
                    return s
                if s and s["state"] == "IDLE":
                    send_command(bus, self.node, "enable")
        except BaseException:
            self.stop()
            raise
        self.stop()
        seen = (f"its last status said {last['state']}" if last else
                f"no FW_STATUS from node {self.node} reached this process")
        raise ArmhilError(f"the firmware did not come up within {timeout_s:g} s ({seen}; "
                          f"logs in {self.log_dir}; a slow or emulated machine may need a longer "
                          "startup_timeout_s in configs/bus.toml or --startup-timeout)")

    def check_alive(self) -> None:
        for child in self.children.values():
            child.check()

    def stop(self) -> None:
        stop(self.children.values())
