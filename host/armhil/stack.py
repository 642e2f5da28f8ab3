"""The whole stack in one process tree: firmware (build/armfw) and plant
(sim_bridge) as child processes on one bus, this process as the host.

    python -m armhil.stack run   [--run NAME] [--mode lockstep|realtime] [--rtf R]
                                 [--gains P] [--payload KG] [--rrd F]
    python -m armhil.stack demo  --goals F.csv --summary F.json [...]

`make run` and `make demo` call these inside scripts/armhil-ns, so on a
machine without vcan0 every frame stays in a private network namespace.

Modes of `run` (the plant's and the firmware's timing):
  lockstep, paced (default)  the plant steps only when the firmware has
      answered the tick, held to the wall clock at real-time factor --rtf:
      the loop is closed every tick whatever else the machine does, so the
      arm holds as still as in plain lockstep; a busy machine slows simulated
      time (reported) instead of opening the loop.
  lockstep, --rtf 0          as fast as the loop runs (demo, tests, sweeps).
  realtime                   both free-running at 1 kHz on their own clocks,
      SCHED_FIFO and a CPU each where permitted: for latency and jitter
      work. Misses are counted on both sides (FW_STATUS, PLANT_STATUS) and
      printed; the loop delay the firmware really sees is measured.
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

from armproto import ROOT, ArmhilError, config, hotpath
from armproto.bus import open_bus, resolve
from armproto.dbc import decode
from armproto.ticks import DT_S

from . import procs
from .client import GoalWaiter, goal_frame, read_status, send_command
from .events import EventReporter
from .firmware_args import firmware_cmd
from .geometry import expected_reachable
from .recording import write_manifest



def plant_cmd(interface: str, channel: str, node: int, lockstep: bool,
              payload: float | None, allow_real_network: bool = False,
              rtf: float | None = None) -> list[str]:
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


#: SCHED_FIFO priorities of the free-running real-time mode, where permitted
#: (root, CAP_SYS_NICE, or an rtprio limit): the firmware above the plant,
#: both above everything else a busy laptop runs.
RT_PRIORITY = {"firmware": 20, "plant": 10}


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


def _child_setup(name: str, realtime_sched: bool, lockstep_cpu: int | None = None):
    """Runs in each child before exec: die with the parent; in real-time mode
    ask for SCHED_FIFO and a CPU of its own (2+ cores: firmware on the last,
    plant on the one before), silently keeping normal scheduling if refused
    (the stack reports what it got, see Stack.scheduling). In lockstep,
    firmware and plant share lockstep_cpu (see Stack.lockstep_cpu)."""
    def setup():
        try:
            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG: no orphans
        except OSError:
            pass
        if lockstep_cpu is not None:
            try:
                os.sched_setaffinity(0, {lockstep_cpu})
            except OSError:
                pass
        if realtime_sched:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(RT_PRIORITY[name]))
            except (PermissionError, OSError):
                pass
            cpus = sorted(os.sched_getaffinity(0))
            if len(cpus) >= 2:
                try:
                    os.sched_setaffinity(0, {cpus[-1] if name == "firmware" else cpus[-2]})
                except OSError:
                    pass
    return setup


class Stack:
    def __init__(self, *, lockstep: bool, gains: str = "default", payload: float | None = None,
                 interface: str | None = None, channel: str | None = None, node: int | None = None,
                 log_dir: Path | None = None, allow_real_network: bool = False,
                 plant_extra: list[str] | None = None, firmware_extra: list[str] | None = None,
                 rtf: float | None = None, realtime_sched: bool = False):
        """lockstep with rtf: paced to the wall clock at that real-time factor;
        lockstep without: as fast as the loop runs; not lockstep: free-running
        real time (realtime_sched asks for SCHED_FIFO and CPU affinity)."""
        if payload is not None and not (math.isfinite(payload) and 0.0 <= payload <= 200.0):
            raise ArmhilError(f"payload must be 0..200 kg, got {payload}")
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
        self.log_dir = Path(log_dir or ROOT / ".run")
        self.procs: dict[str, subprocess.Popen] = {}
        self.plant_extra = list(plant_extra or [])       # e.g. fault injection flags
        self.firmware_extra = list(firmware_extra or [])

    @property
    def mode(self) -> str:
        if not self.lockstep:
            return "realtime"
        return "lockstep" if self.rtf is None else f"paced lockstep at real-time factor {self.rtf:g}"

    @property
    def lockstep_cpu(self) -> int | None:
        """Lockstep: the CPU firmware and plant share, or None (one CPU, or
        ARMHIL_OLD_PATHS=affinity). The two only ever run in turn (encoder
        frame, step, torque frame, step), so on one CPU each hands over to
        the other by a local wake-up; on two, every hand-over wakes an idle
        CPU (an inter-processor interrupt and, in a VM, an exit), which cost
        more than the work itself (make bench-ablation: old affinity). The
        host, and the other CPUs, stay free for tracing. Arms on one bus
        (node ids) take the CPUs in turn from the last."""
        if not self.lockstep or hotpath.old("affinity"):
            return None
        cpus = sorted(os.sched_getaffinity(0))
        if len(cpus) < 2:
            return None
        return cpus[-1 - (max(self.node, 1) - 1) % len(cpus)]

    def scheduling(self) -> dict[str, str]:
        """How each running child is scheduled, as the kernel says."""
        out = {}
        for name, p in self.procs.items():
            try:
                pol = os.sched_getscheduler(p.pid)
                prio = os.sched_getparam(p.pid).sched_priority
                cpus = sorted(os.sched_getaffinity(p.pid))
            except OSError:
                continue
            kind = {os.SCHED_FIFO: f"SCHED_FIFO {prio}", os.SCHED_RR: f"SCHED_RR {prio}"}.get(
                pol, "normal (SCHED_OTHER)")
            out[name] = f"{kind}, CPU {','.join(map(str, cpus))}" + _locked_text(p.pid)
        return out

    def refuse_if_taken(self, bus: can.BusABC, listen_s: float = 0.3) -> None:
        """On a shared bus (vcan0) another stack may already drive this node."""
        s = read_status(bus, self.node, timeout_s=listen_s)
        if s is not None:
            raise ArmhilError(f"node {self.node} on {self.interface} {self.channel} already has a "
                              f"firmware ({s['state']}, {s['mode']}): another stack is running; "
                              "stop it, or start this one on another node (NODE=2)")

    def start(self, bus: can.BusABC, timeout_s: float = 60.0, enable: bool = True):
        """Start plant and firmware; enable the firmware once it reports IDLE
        (it holds the pose the plant starts in) and return its status."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        cmds = {
            "plant": plant_cmd(self.interface, self.channel, self.node, self.lockstep,
                               self.payload, self.allow, self.rtf) + self.plant_extra,
            "firmware": firmware_cmd(self.interface, self.channel, self.node, self.lockstep,
                                     self.gains, self.robot, self.rates, self.allow,
                                     self.payload) + self.firmware_extra,
        }
        for name, cmd in cmds.items():
            log = open(self.log_dir / f"{name}.log", "w")
            self.procs[name] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                                stdin=subprocess.DEVNULL,
                                                preexec_fn=_child_setup(name, self.realtime_sched,
                                                                        self.lockstep_cpu))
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
        procs.stop(self.procs.values())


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


def _received(stack: Stack, bus, keep_going):
    """The frames of bus while keep_going(), checking about once a second
    that firmware and plant are still running (Stack.check_alive)."""
    last_check = 0.0
    while keep_going():
        rx = bus.recv(timeout=0.2)
        now = time.monotonic()
        if now - last_check > 1.0:
            stack.check_alive()
            last_check = now
        if rx is not None:
            yield rx


def run_goal(bus, node, xyz, goal_id, wall_timeout_s: float, stack: Stack,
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
    for rx in _received(stack, bus, lambda: time.monotonic() < deadline):
        d = decode(rx, node)
        if d is None:
            continue
        name, sig = d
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
                  allow_real_network=args.allow_real_network, log_dir=ROOT / "build" / "demo-logs")
    rrd = Path(args.rrd or ROOT / "build" / "demo.rrd")
    bus = open_bus(stack.interface, stack.channel, allow_real_network=args.allow_real_network)
    # the tracer and the CAN log listen on a socket of their own, which also
    # hears the goals this process sends
    from .canlog import Tap

    recorder, listeners = open_trace(rrd, args, stack)
    tap = Tap(open_bus(stack.interface, stack.channel, allow_real_network=args.allow_real_network),
              listeners)
    rows = []
    try:
        print(f"demo: lockstep stack on {stack.interface} {stack.channel}, node {stack.node}, "
              f"gains {stack.gains_name}, payload {stack.payload if stack.payload is not None else robot['mass']['ee_mass_kg']} kg",
              flush=True)
        print(f"demo: logs in {stack.log_dir}", flush=True)
        stack.start(bus)
        for k, xyz in enumerate(goals):
            row = run_goal(bus, stack.node, xyz, (k + 1) & 0xFF, args.goal_timeout, stack,
                           dwell_ticks=int(round(args.dwell * 1000)))
            row["expected"] = "reachable" if expected_reachable(robot, xyz) else "unreachable"
            rows.append(row)
            extra = (f"error {row['error_mm']:.3f} mm, {row['time_s']:.3f} s" if row["error_mm"] is not None
                     else (row["reason"] or ""))
            print(f"  [{k + 1}/{len(goals)}] {xyz}: {row['status']} {extra}", flush=True)
    finally:
        stack.stop()
        tap.close()
        tap.bus.shutdown()
        bus.shutdown()
        write_manifest(rrd, samples=recorder.samples, **recorder.counters())
    ok = all((r["status"] == "reached") if r["expected"] == "reachable" else (r["status"] == "rejected")
             for r in rows)
    summary = {"goals": [{k: r[k] for k in ("goal", "status", "reason", "error_mm", "time_s")}
                         for r in rows]}
    out = Path(args.summary)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(summary, indent=2) + "\n")
    print(f"demo: summary in {out}, recording in {rrd}: {'OK' if ok else 'FAILED'}")
    return 0 if ok else 1


def shown(path: Path) -> str:
    """A path as a user in the checkout types it."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def bus_words(interface: str, channel: str) -> str:
    if interface == "udp_multicast":
        port = config.bus().get("udp_port")
        where = ("a private network namespace" if os.environ.get("ARMHIL_NETNS") == "1"
                 else "THE REAL NETWORK (--allow-real-network)")
        return f"udp_multicast {channel}:{port} inside {where}"
    return f"{interface} {channel}"


def _monitor(stack: Stack, bus, listeners, reporter: EventReporter, stop: dict,
             say=print) -> None:
    """Pump the bus until stop: every frame to the tracer and CAN log, every
    event said."""
    for rx in _received(stack, bus, lambda: not stop["now"]):
        for listener in listeners:
            listener.on_message_received(rx)
        d = decode(rx, stack.node)
        if d is not None:
            for line in reporter.feed(*d):
                say(line, flush=True)


def open_trace(rrd: Path, args, stack: "Stack"):
    """The run's tracer (RRD= always, VIEWER=, CONNECT=; through the
    namespace bridge where there is one) and CAN log (CANLOG=)."""
    from .canlog import CanLog
    from .nsbridge import rerun_sinks
    from .trace import open_tracer

    viewer, connect = rerun_sinks(args.viewer, args.connect)
    if viewer == "auto":
        from .trace_sinks import default_viewer
        viewer = default_viewer()
    tracer = open_tracer(rrd, viewer, connect, node=stack.node, payload_kg=stack.payload,
                         decimate=args.decimate)
    if connect != args.connect:         # through the namespace bridge
        tracer.live_words = ("live to " + (args.connect or f"the {args.viewer} viewer")
                             + " (out of the private namespace through armhil.nsbridge)")
    elif tracer.plan.url:
        tracer.live_words = "live to " + tracer.plan.describe()
    else:
        tracer.live_words = None
    listeners = [tracer]
    if args.canlog:
        listeners.append(CanLog(args.canlog))
    return tracer, listeners


def close_trace(listeners) -> None:
    for listener in listeners:
        listener.stop()


def cmd_run(args) -> int:
    from .rundir import new_session, point_latest, run_name

    name = run_name(args.run)
    lockstep = args.mode == "lockstep"
    rtf = None if not lockstep or args.rtf == 0 else args.rtf
    stack = Stack(lockstep=lockstep, rtf=rtf, realtime_sched=not lockstep and args.sched == "fifo",
                  gains=args.gains,
                  payload=args.payload, allow_real_network=args.allow_real_network)
    for what, path in (("RRD", args.rrd), ("CANLOG", args.canlog)):
        if path and Path(path).exists():
            raise ArmhilError(f"{what}={path} exists: a run never overwrites a recording "
                              f"(choose another {what}=" + (", or leave RRD= out for a timestamped one)"
                                                            if what == "RRD" else ")"))
    bus = open_bus(stack.interface, stack.channel, allow_real_network=args.allow_real_network)
    try:
        stack.refuse_if_taken(bus)
    except BaseException:
        bus.shutdown()
        raise
    session = new_session(name)
    stack.log_dir = session.dir
    rrd = Path(args.rrd) if args.rrd else session.recording
    tracer, listeners = open_trace(rrd, args, stack)
    point_latest(session, rrd)
    reporter = EventReporter(stack.gains)
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    t_wall = time.monotonic()
    rc = 0
    try:
        payload = stack.payload if stack.payload is not None else stack.robot["mass"]["ee_mass_kg"]
        print(f"armhil: run '{name}': firmware and plant in {stack.mode}, gains {stack.gains_name}, "
              f"payload {payload:g} kg\n"
              f"armhil: on {bus_words(stack.interface, stack.channel)}, node {stack.node}; "
              f"logs in {shown(session.dir)}", flush=True)
        stack.start(bus)
        if not stack.lockstep:
            for proc, how in stack.scheduling().items():
                print(f"armhil: {proc} scheduling: {how}"
                      + ("" if "FIFO" in how or not stack.realtime_sched
                         else " (real-time priority not permitted here)"),
                      flush=True)
        run_opt = f" --run {name}" if name != "default" else ""  # a bus option: after the subcommand
        ns = "scripts/armhil-ns exec" + run_opt + " -- " if os.environ.get("ARMHIL_NETNS") == "1" else ""
        print("armhil: running. From another terminal in this directory:\n"
              f"    .venv/bin/armctl goal 1.2 0.5 1.4 --wait{run_opt}\n"
              f"    .venv/bin/armctl status{run_opt}\n"
              + (f"    {ns}CMD ...      (any other tool, on the same bus)\n" if ns else "")
              + f"armhil: recording to {shown(rrd)} (also .run/latest.rrd; view: .venv/bin/rerun "
              ".run/latest.rrd)\n"
              + (f"armhil: trace {tracer.live_words}\n" if tracer.live_words else "")
              + (f"armhil: CAN log: {shown(Path(args.canlog))}\n" if args.canlog else "")
              + "armhil: every state change, fault and goal is printed below. Ctrl-C stops everything.",
              flush=True)
        _monitor(stack, bus, listeners, reporter, stop)
    except KeyboardInterrupt:
        pass
    except ArmhilError as e:
        print(f"armhil: error: {e}", file=sys.stderr, flush=True)
        rc = 1
    finally:
        stack.stop()
        close_trace(listeners)
        bus.shutdown()
        write_manifest(rrd, samples=tracer.samples, **tracer.counters())
        wall = time.monotonic() - t_wall
        sim = (reporter.clock.step or 0) * DT_S
        print(f"armhil: stopped after {sim:.1f} s simulated in {wall:.1f} s "
              f"(real-time factor {sim / wall if wall > 0 else 0:.3f}"
              + (f", lowest {reporter.rtf_min:.2f}" if reporter.rtf_min is not None else "") + "); "
              f"faults: {', '.join(reporter.faults) or 'none'}; firmware deadline misses "
              f"{reporter.misses_total}; plant late ticks {reporter.late_total}, slips "
              f"{reporter.slips_total}\n"
              f"armhil: recording {shown(rrd)} ({tracer.samples} samples, {tracer.lost()} trace frames "
              f"lost; check: "
              f".venv/bin/armctl verify {shown(rrd)})",
              flush=True)
    return rc


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m armhil.stack")
    sub = p.add_subparsers(dest="cmd", required=True)
    for name in ("run", "demo"):
        s = sub.add_parser(name)
        s.add_argument("--gains", default="default", help="gain preset in configs/gains")
        s.add_argument("--payload", type=float, default=None, help="end-effector mass, kg")
        s.add_argument("--rrd", default=None, help="Rerun recording to write")
        s.add_argument("--viewer", choices=("auto", "none", "spawn", "web"), default="auto",
                       help="also stream live to a native viewer (spawn) or the web viewer (web); "
                       "auto: spawn where a display exists")
        s.add_argument("--connect", default=None, metavar="URL",
                       help="also stream live to a Rerun viewer/sink at this gRPC URL on loopback")
        s.add_argument("--decimate", type=int, default=1, metavar="N",
                       help="trace every Nth control tick of the series (long runs; default 1: all)")
        s.add_argument("--canlog", default=None, metavar="FILE",
                       help="record every frame of the bus with python-can (.blf .asc .log .csv .mf4)")
        s.add_argument("--allow-real-network", action="store_true")
        if name == "run":
            s.add_argument("--run", default=None, help="name of this stack (default $ARMHIL_RUN, "
                           "else 'default')")
            s.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                           help="lockstep (default): the plant steps when the firmware has answered, "
                           "paced to the wall clock at --rtf; realtime: both free-running at 1 kHz")
            s.add_argument("--sched", choices=("fifo", "normal"), default="fifo",
                           help="realtime: ask for SCHED_FIFO and a CPU per process where permitted "
                           "(default), or keep normal scheduling, as an unprivileged user gets")
            s.add_argument("--rtf", type=float, default=1.0,
                           help="lockstep: real-time factor to pace to (default 1.0; 0: as fast as it runs)")
        if name == "demo":
            s.add_argument("--goals", default=str(ROOT / "configs" / "demo_path.csv"))
            s.add_argument("--summary", default=str(ROOT / "build" / "demo_summary.json"))
            s.add_argument("--goal-timeout", type=float, default=120.0,
                           help="wall-clock seconds per goal before giving up")
            s.add_argument("--dwell", type=float, default=0.5,
                           help="simulated seconds to hold a reached goal before measuring "
                                "its final error (default 0.5)")
    args = p.parse_args(argv)
    if getattr(args, "rtf", None) is not None and not (math.isfinite(args.rtf) and 0 <= args.rtf <= 1000):
        print(f"armhil: error: RTF must be 0..1000 (0: as fast as it runs), got {args.rtf}", file=sys.stderr)
        return 2
    if not 1 <= args.decimate <= 1000:
        print(f"armhil: error: DECIMATE must be 1..1000, got {args.decimate}", file=sys.stderr)
        return 2
    if args.payload is not None and not (math.isfinite(args.payload) and 0 <= args.payload <= 200):
        print(f"armhil: error: PAYLOAD must be 0..200 kg, got {args.payload}", file=sys.stderr)
        return 2
    try:
        return cmd_demo(args) if args.cmd == "demo" else cmd_run(args)
    except ArmhilError as e:
        print(f"armhil: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
