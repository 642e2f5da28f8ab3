"""The whole stack in one process tree: firmware (build/armfw) and plant
(sim_bridge) as child processes on one bus, this process as the host.

    python -m armhil.stack run   [--gains P] [--payload KG] [--rrd F]
    python -m armhil.stack demo  --goals F.csv --summary F.json [...]

`make run` and `make demo` call these inside scripts/armhil-ns, so on a
machine without vcan0 every frame stays in a private network namespace.
"""

from __future__ import annotations

import argparse
import csv
import ctypes
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import can

from armproto import ROOT, ArmhilError, config
from armproto.bus import link_spec, open_bus, resolve
from .client import GoalWaiter, goal_frame, read_status, send_command
from .firmware_args import firmware_cmd
from .geometry import expected_reachable
from armproto.dbc import decode

FIRMWARE = ROOT / "build" / "armfw"


def plant_cmd(interface: str, channel: str, node: int, lockstep: bool,
              payload: float | None, allow_real_network: bool = False) -> list[str]:
    cmd = [sys.executable, "-m", "sim_bridge", "-i", interface, "-c", channel,
           "--node", str(node), "--quiet"]
    if lockstep:
        cmd.append("--lockstep")
    if payload is not None:
        cmd += ["--payload", repr(float(payload))]
    if allow_real_network:
        cmd.append("--allow-real-network")
    return cmd


def _die_with_parent():
    """Children get SIGTERM if this process dies, so nothing is left running."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


class Stack:
    def __init__(self, *, lockstep: bool, gains: str = "default", payload: float | None = None,
                 interface: str | None = None, channel: str | None = None, node: int | None = None,
                 log_dir: Path | None = None, allow_real_network: bool = False,
                 plant_extra: list[str] | None = None, firmware_extra: list[str] | None = None):
        self.interface, self.channel = resolve(interface, channel)
        self.node = int(config.bus().get("node", 1)) if node is None else node
        self.lockstep = lockstep
        self.gains_name = gains
        self.gains = config.gains(gains)
        self.payload = payload
        self.robot = config.robot()
        self.rates = config.rates()
        self.allow = allow_real_network
        self.log_dir = Path(log_dir or ROOT / ".run")
        self.procs: dict[str, subprocess.Popen] = {}
        self.plant_extra = list(plant_extra or [])       # e.g. fault injection flags
        self.firmware_extra = list(firmware_extra or [])

    def start(self, bus: can.BusABC, timeout_s: float = 60.0, enable: bool = True):
        """Start plant and firmware; enable the firmware once it reports IDLE
        (it holds the pose the plant starts in) and return its status."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        cmds = {
            "plant": plant_cmd(self.interface, self.channel, self.node, self.lockstep,
                               self.payload, self.allow) + self.plant_extra,
            "firmware": firmware_cmd(self.interface, self.channel, self.node, self.lockstep,
                                     self.gains, self.robot, self.rates, self.allow,
                                     self.payload) + self.firmware_extra,
        }
        for name, cmd in cmds.items():
            log = open(self.log_dir / f"{name}.log", "w")
            self.procs[name] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                                stdin=subprocess.DEVNULL,
                                                preexec_fn=_die_with_parent)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.check_alive()
            s = read_status(bus, self.node, timeout_s=0.5)
            if s and (s["state"] == "ENABLED" or (s["state"] == "IDLE" and not enable)):
                return s
            if s and s["state"] == "IDLE":
                send_command(bus, self.node, "enable")
        self.stop()
        raise ArmhilError(f"firmware did not come up within {timeout_s:g} s "
                          f"(logs in {self.log_dir})")

    def check_alive(self):
        for name, p in self.procs.items():
            if p.poll() is not None:
                tail = (self.log_dir / f"{name}.log").read_text()[-2000:].strip()
                raise ArmhilError(f"{name} exited with code {p.returncode}: {tail}")

    def stop(self):
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs.values():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def read_goals(path: str | Path) -> list[tuple[float, float, float]]:
    goals = []
    try:
        f = open(path, newline="")
    except OSError as e:
        raise ArmhilError(f"cannot read goals: {e}") from None
    with f:
        for lineno, row in enumerate(csv.reader(f), 1):
            if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
                continue
            try:
                xyz = tuple(float(v) for v in row)
            except ValueError:
                raise ArmhilError(f"{path}:{lineno}: expected x,y,z numbers, got {row}") from None
            if len(xyz) != 3 or not all(math.isfinite(v) for v in xyz):
                raise ArmhilError(f"{path}:{lineno}: expected three finite numbers x,y,z, got {row}")
            goals.append(xyz)
    if not goals:
        raise ArmhilError(f"{path}: no goals")
    return goals


def run_goal(bus, node, xyz, goal_id, recorder, wall_timeout_s: float, stack: Stack,
             dwell_ticks: int = 500) -> dict:
    """Send one goal, pump the bus until it ends; the result row of the summary.

    After the firmware reports the goal reached, the arm is held for
    dwell_ticks more physics ticks and the final error is the plant's
    ground-truth distance at the end of that hold."""
    waiter = GoalWaiter(goal_id)
    ee = None
    dwell_left = None
    try:
        bus.send(goal_frame(node, goal_id, xyz))
    except ArmhilError as e:
        return {"goal": list(xyz), "status": "rejected", "reason": f"not sendable: {e}",
                "error_mm": None, "time_s": None}
    deadline = time.monotonic() + wall_timeout_s
    last_check = 0.0
    while time.monotonic() < deadline:
        rx = bus.recv(timeout=0.2)
        now = time.monotonic()
        if now - last_check > 1.0:
            stack.check_alive()
            last_check = now
        if rx is None:
            continue
        d = decode(rx, node)
        if d is None:
            continue
        name, sig = d
        if recorder:
            recorder.feed(name, sig)
        if name == "PLANT_EE":
            ee = (sig["EE_X"], sig["EE_Y"], sig["EE_Z"])
        waiter.feed(name, sig)
        final = waiter.final
        if final is not None and final.status == "reached" and dwell_ticks > 0:
            if dwell_left is None:
                dwell_left = dwell_ticks
            if name == "ENCODER_FEEDBACK":
                dwell_left -= 1
            if dwell_left > 0 or name != "PLANT_EE":
                continue
        if final is not None:
            if recorder:
                recorder.log_goal(xyz, final.status)
            row = {"goal": list(xyz), "status": final.status, "reason": final.reason,
                   "error_mm": None, "time_s": None}
            if final.status in ("reached", "aborted") and ee is not None:
                row["error_mm"] = round(math.dist(ee, xyz) * 1000.0, 3)
                row["time_s"] = round(final.elapsed_s, 3)
            return row
    return {"goal": list(xyz), "status": "timeout", "reason": "no final status within "
            f"{wall_timeout_s:g} s of wall time", "error_mm": None, "time_s": None}


def cmd_demo(args) -> int:
    goals = read_goals(args.goals)
    robot = config.robot()
    stack = Stack(lockstep=True, gains=args.gains, payload=args.payload,
                  allow_real_network=args.allow_real_network)
    rrd = Path(args.rrd or ROOT / "build" / "demo.rrd")
    from .trace import Recorder

    bus = open_bus(stack.interface, stack.channel, allow_real_network=args.allow_real_network)
    recorder = Recorder(rrd)
    rows = []
    try:
        print(f"demo: lockstep stack on {stack.interface} {stack.channel}, node {stack.node}, "
              f"gains {stack.gains_name}, payload {stack.payload if stack.payload is not None else robot['mass']['ee_mass_kg']} kg",
              flush=True)
        stack.start(bus)
        for k, xyz in enumerate(goals):
            row = run_goal(bus, stack.node, xyz, (k + 1) & 0xFF, recorder, args.goal_timeout, stack,
                           dwell_ticks=int(round(args.dwell * 1000)))
            row["expected"] = "reachable" if expected_reachable(robot, xyz) else "unreachable"
            rows.append(row)
            extra = (f"error {row['error_mm']:.3f} mm, {row['time_s']:.3f} s" if row["error_mm"] is not None
                     else (row["reason"] or ""))
            print(f"  [{k + 1}/{len(goals)}] {xyz}: {row['status']} {extra}", flush=True)
    finally:
        stack.stop()
        recorder.close()
        bus.shutdown()
    ok = all((r["status"] == "reached") if r["expected"] == "reachable" else (r["status"] == "rejected")
             for r in rows)
    summary = {"goals": [{k: r[k] for k in ("goal", "status", "reason", "error_mm", "time_s")}
                         for r in rows]}
    out = Path(args.summary)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(summary, indent=2) + "\n")
    print(f"demo: summary in {out}, recording in {rrd}: {'OK' if ok else 'FAILED'}")
    return 0 if ok else 1


def cmd_run(args) -> int:
    stack = Stack(lockstep=False, gains=args.gains, payload=args.payload,
                  allow_real_network=args.allow_real_network)
    rrd = Path(args.rrd or ROOT / ".run" / "armhil.rrd")
    from .trace import Recorder

    bus = open_bus(stack.interface, stack.channel, allow_real_network=args.allow_real_network)
    recorder = Recorder(rrd, flush_every=500)
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    try:
        print(f"armhil: starting firmware and plant (real time) on {stack.interface} "
              f"{stack.channel}, node {stack.node}, gains {stack.gains_name} ...", flush=True)
        stack.start(bus)
        prefix = "scripts/armhil-ns exec -- " if os.environ.get("ARMHIL_NETNS") == "1" else ""
        print("armhil: running. From another terminal in this directory:\n"
              f"    {prefix}.venv/bin/armctl goal 1.2 0.5 1.4 --wait\n"
              f"    {prefix}.venv/bin/armctl status\n"
              f"Recording set points and measured joints to {rrd}\n"
              f"    (view: .venv/bin/rerun {rrd})\n"
              "Ctrl-C stops everything.", flush=True)
        last_check = 0.0
        while not stop["now"]:
            rx = bus.recv(timeout=0.2)
            now = time.monotonic()
            if now - last_check > 1.0:
                stack.check_alive()
                last_check = now
            if rx is not None:
                d = decode(rx, stack.node)
                if d:
                    recorder.feed(*d)
    except KeyboardInterrupt:
        pass
    finally:
        stack.stop()
        recorder.close()
        bus.shutdown()
        print(f"armhil: stopped; recording in {rrd} ({recorder.samples} samples)")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m armhil.stack")
    sub = p.add_subparsers(dest="cmd", required=True)
    for name in ("run", "demo"):
        s = sub.add_parser(name)
        s.add_argument("--gains", default="default", help="gain preset in configs/gains")
        s.add_argument("--payload", type=float, default=None, help="end-effector mass, kg")
        s.add_argument("--rrd", default=None, help="Rerun recording to write")
        s.add_argument("--allow-real-network", action="store_true")
        if name == "demo":
            s.add_argument("--goals", default=str(ROOT / "configs" / "demo_path.csv"))
            s.add_argument("--summary", default=str(ROOT / "build" / "demo_summary.json"))
            s.add_argument("--goal-timeout", type=float, default=120.0,
                           help="wall-clock seconds per goal before giving up")
            s.add_argument("--dwell", type=float, default=0.5,
                           help="simulated seconds to hold a reached goal before measuring "
                                "its final error (default 0.5)")
    args = p.parse_args(argv)
    try:
        return cmd_demo(args) if args.cmd == "demo" else cmd_run(args)
    except ArmhilError as e:
        print(f"armhil: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
