"""make bench: armhil's speed, one table, every figure measured in this one run
(so ratios between them hold on a noisy machine). Writes build/bench.json.

Sections (--only picks some; each figure is explained in README "Benchmarks"):
  kin       ik_ns: fixed-point IK + selection (build/bench_kin), the seed's numpy IK
  tick      firmware_tick_ns, goal_ns: one control step / one CART_GOAL (build/bench_tick)
  rtt       rtt_us per transport: encoder sent -> torque received through the
            firmware (build/rtt_probe against armfw --lockstep)
  loop      baseline_ticks_per_s (bench/baseline.py), lockstep_ticks_per_s
            (firmware + plant, nobody else listening), lockstep_traced_ticks_per_s
            (the host tracing every frame to an .rrd with armhil.trace.Recorder),
            their ratios; cpu_pct of each process; ROUNDS rounds, medians
  realtime  60 s free-running at 1 kHz (SCHED_FIFO + a CPU each where
            permitted), host tracing: ticks, missed deadlines and lateness
            (jitter) of firmware and plant, cpu_pct; bus load measured
  busload   the DBC's worst-case bus load (computed)
  scale     ticks/s, CPU and frames/s with 1, 2 and 4 arms on one bus

Runs inside scripts/armhil-ns (mk/bench.mk). A benchmark, never a test.
ARMHIL_OLD_PATHS (armproto.hotpath) selects old paths; --ablation runs the
loop section once per old path (make bench-ablation).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from armproto import ROOT, config, hotpath  # noqa: E402
from armproto.bus import link_spec, open_bus, socketcan_available  # noqa: E402
from armproto.dbc import frames as frames_of  # noqa: E402

BUILD = ROOT / "build"
LOGS = BUILD / "bench-logs"
CLK_TCK = os.sysconf("SC_CLK_TCK")
GOAL = (1.2, 0.5, 1.4)
TARGETS = {"lockstep_traced_ticks_per_s": 10000, "traced_to_baseline": 2.0,
           "lockstep_ticks_per_s": 15000, "missed_pct": 0.1, "jitter_p99_us": 200,
           "host_cpu_pct_realtime": 25}


# ---- measuring helpers -----------------------------------------------------

def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process (all its threads) so far."""
    try:
        f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(f[11]) + int(f[12])) / CLK_TCK


class CpuWindow:
    """cpu_pct of named processes between start() and stop() (100 = one core)."""

    def __init__(self, pids: dict[str, int]):
        self.pids = pids

    def start(self):
        self.t0, self.c0 = time.monotonic(), {n: cpu_s(p) for n, p in self.pids.items()}

    def stop(self) -> dict[str, float]:
        dt = time.monotonic() - self.t0
        return {n: round(100.0 * (cpu_s(p) - self.c0[n]) / dt, 1) for n, p in self.pids.items()}


def rate_in(progress: list, t0: float, t1: float) -> float:
    """Ticks per wall second between t0 and t1 from [monotonic, ticks] samples
    (the samples nearest inside the window)."""
    inside = [(t, n) for t, n in progress if t0 <= t <= t1]
    if len(inside) < 2:
        raise RuntimeError(f"too few progress samples in the window ({len(inside)})")
    (ta, na), (tb, nb) = inside[0], inside[-1]
    return (nb - na) / (tb - ta)


def hist_stats(hist: dict, period_us: float) -> dict:
    """From a {us late: ticks} histogram: ticks, missed (> one period late),
    missed_pct, jitter p50/p99/max (us late after the slot)."""
    h = sorted((int(k), int(v)) for k, v in hist.items())
    total = sum(v for _, v in h)
    if total == 0:
        return {"ticks": 0}

    def pct(q):
        acc, want = 0, q * total
        for k, v in h:
            acc += v
            if acc >= want:
                return k
        return h[-1][0]

    missed = sum(v for k, v in h if k > period_us)
    return {"ticks": total, "missed": missed, "missed_pct": round(100.0 * missed / total, 4),
            "jitter_p50_us": pct(0.50), "jitter_p99_us": pct(0.99),
            "jitter_p999_us": pct(0.999), "jitter_max_us": h[-1][0]}


def socket_drops(bus) -> int | None:
    """Datagrams the kernel dropped for this bus's socket (receive buffer
    full: a reader that did not keep up), from /proc/net/udp."""
    sock = getattr(getattr(bus, "_multicast", None), "_socket", None)
    if sock is None:
        return None
    ino = str(os.fstat(sock.fileno()).st_ino)
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        f = line.split()
        if len(f) > 12 and f[9] == ino:
            return int(f[-1])
    return None


def read_json(path: Path, wait_s: float = 5.0) -> dict:
    end = time.monotonic() + wait_s
    while True:
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            if time.monotonic() > end:
                raise
            time.sleep(0.05)


def say(*a):
    print(*a, flush=True)


# ---- sections --------------------------------------------------------------

def sec_kin(args) -> dict:
    from bench_kin import SeedArm, time_numpy
    import numpy as np

    c = json.loads(subprocess.run([str(BUILD / "bench_kin"), "300000"], check=True,
                                  capture_output=True, text=True).stdout)
    rng = np.random.default_rng(1)
    arm = SeedArm((1.0, 1.0, 1.0))
    ps = [arm.getFK(rng.uniform(-3, 3, 3)) for _ in range(2000)]
    with np.errstate(invalid="ignore"):
        npy = time_numpy(arm.getIK, ps, repeats=3)
    return {"ik_ns": c["fixed_ik_select"], "ik_4_solutions_ns": c["fixed_ik"],
            "fk_ns": c["fixed_fk"], "numpy_seed_ik_ns": round(npy, 1)}


def sec_tick(args) -> dict:
    t = json.loads(subprocess.run([str(BUILD / "bench_tick"), "200000"], check=True,
                                  capture_output=True, text=True).stdout)
    return {"firmware_tick_ns": t["step_ns"], "firmware_lockstep_frame_ns": t["lockstep_ns"],
            "goal_ns": t["goal_ns"]}


def sec_rtt(args) -> dict:
    """Per transport and placement: the probe and the firmware on one CPU
    (as armhil.stack places a lockstep pair) and on two."""
    from armhil.stack import firmware_cmd

    out = {}
    transports = [("udp_multicast", config.bus()["udp_group"])]
    if socketcan_available(config.bus()["socketcan_channel"]):
        transports.append(("socketcan", config.bus()["socketcan_channel"]))
    else:
        out["socketcan"] = "not available here (no vcan0; the VM's timings are not representative)"
    cpus = sorted(os.sched_getaffinity(0))
    placements = {"one_cpu": ({cpus[-1]}, {cpus[-1]})}
    if len(cpus) >= 2:
        placements["two_cpus"] = ({cpus[-1]}, {cpus[0]})
    LOGS.mkdir(parents=True, exist_ok=True)
    for iface, ch in transports:
        for where, (fw_cpus, probe_cpus) in placements.items():
            cmd = firmware_cmd(iface, ch, 1, True, config.gains("default"), config.robot(),
                               config.rates()) + ["--quiet"]
            fw = subprocess.Popen(cmd, stdout=subprocess.DEVNULL,
                                  stderr=open(LOGS / "rtt-fw.log", "w"),
                                  preexec_fn=lambda c=fw_cpus: os.sched_setaffinity(0, c))
            try:
                time.sleep(0.3)
                r = subprocess.run([str(BUILD / "rtt_probe"), "--can", link_spec(iface, ch),
                                    "--count", str(args.rtt_count)], capture_output=True,
                                   text=True, timeout=120,
                                   preexec_fn=lambda c=probe_cpus: os.sched_setaffinity(0, c))
                if r.returncode != 0:
                    raise RuntimeError(f"rtt_probe on {iface}: {r.stderr.strip()}")
                out[f"{iface} {where.replace('_', ' ')}"] = json.loads(r.stdout)
            finally:
                fw.send_signal(signal.SIGTERM)
                fw.wait(timeout=10)
    return out


def _affinity(procs: dict, how: str):
    """--affinity: "stack" keeps armhil.stack's placement (lockstep: firmware
    and plant on one CPU); "os" gives both every CPU (the scheduler's choice);
    "split" puts them on different CPUs."""
    cpus = sorted(os.sched_getaffinity(0))
    if how == "stack" or len(cpus) < 2:
        return
    for name, p in procs.items():
        os.sched_setaffinity(p.pid, set(cpus) if how == "os" else
                             {cpus[-1] if name == "firmware" else cpus[0]})


def lockstep_run(args, traced: bool, tag: str, node: int = 1) -> dict:
    """One armhil lockstep stack; ticks/s and cpu over a window after warm-up."""
    from armhil.client import goal_frame
    from armhil.stack import Stack

    d = LOGS / tag
    d.mkdir(parents=True, exist_ok=True)
    pj, fj = d / "plant.json", d / "firmware.json"
    for f in (pj, fj):
        f.unlink(missing_ok=True)
    stack = Stack(lockstep=True, node=node, log_dir=d, plant_extra=["--stats-json", str(pj)],
                  firmware_extra=["--stats-json", str(fj)])
    bus = open_bus(stack.interface, stack.channel)
    recorder = None
    cpus_before = os.sched_getaffinity(0)
    drops0 = drops = None
    try:
        if traced:   # as `make run` does: the recording exists before the stack starts
            from armhil.trace import Recorder

            recorder = Recorder(d / "trace.rrd")
        stack.start(bus)
        _affinity(stack.procs, args.affinity)
        bus.send(goal_frame(node, 1, GOAL))
        pids = {n: p.pid for n, p in stack.procs.items()}
        frames = 0
        if traced:
            pids["host"] = os.getpid()
        else:
            bus.shutdown()
            bus = None
        cpu = CpuWindow(pids)
        t_warm = time.monotonic() + args.warmup
        t0 = t1 = None
        while True:
            now = time.monotonic()
            if t0 is None and now >= t_warm:
                t0 = now
                cpu.start()
                drops0 = socket_drops(bus) if bus is not None else None
            if t0 is not None and now >= t0 + args.seconds:
                t1 = now
                cpu_pct = cpu.stop()
                drops = socket_drops(bus) if bus is not None else None
                break
            if traced:   # what `make run` does (armhil.stack._monitor), minus the event lines
                for dd in frames_of(bus, node, 0.05):
                    recorder.feed(*dd)
                    frames += t0 is not None
            else:
                time.sleep(min(0.05, max(0.0, (t_warm if t0 is None else t0 + args.seconds) - now)))
        stack.check_alive()
    finally:
        stack.stop()
        if recorder is not None:
            recorder.close()
        if bus is not None:
            bus.shutdown()
        os.sched_setaffinity(0, cpus_before)
    ps = read_json(pj)
    out = {"ticks_per_s": round(rate_in(ps["progress"], t0, t1)), "cpu_pct": cpu_pct,
           "window_s": round(t1 - t0, 2)}
    if traced:
        out["host_frames_per_s"] = round(frames / (t1 - t0))
        out["host_drops"] = None if drops is None else drops - drops0
    return out


def baseline_run(args, tag: str) -> dict:
    d = LOGS / tag
    d.mkdir(parents=True, exist_ok=True)
    pj = d / "plant.json"
    pj.unlink(missing_ok=True)
    port = random.randint(20000, 40000)
    py = [sys.executable, str(HERE / "baseline.py")]
    plant = subprocess.Popen(py + ["plant", "--port", str(port), "--stats-json", str(pj)],
                             stdout=subprocess.PIPE, stderr=open(d / "plant.log", "w"), text=True)
    ctrl = subprocess.Popen(py + ["controller", "--port", str(port)], stdout=subprocess.DEVNULL,
                            stderr=open(d / "controller.log", "w"))
    try:
        line = plant.stdout.readline()
        if "running" not in line:
            raise RuntimeError(f"baseline did not start: {line!r} (logs in {d})")
        time.sleep(args.warmup)
        cpu = CpuWindow({"controller": ctrl.pid, "plant": plant.pid})
        t0 = time.monotonic()
        cpu.start()
        time.sleep(args.seconds)
        t1 = time.monotonic()
        cpu_pct = cpu.stop()
    finally:
        for p in (plant, ctrl):
            p.send_signal(signal.SIGTERM)
        for p in (plant, ctrl):
            p.wait(timeout=10)
    ps = read_json(pj)
    return {"ticks_per_s": round(rate_in(ps["progress"], t0, t1)), "cpu_pct": cpu_pct,
            "window_s": round(t1 - t0, 2)}


def sec_loop(args) -> dict:
    rounds = {"baseline": [], "lockstep": [], "traced": []}
    for r in range(args.rounds):
        for name in rounds:
            say(f"  loop round {r + 1}/{args.rounds}: {name} ...")
            res = (baseline_run(args, f"baseline-{r}") if name == "baseline"
                   else lockstep_run(args, name == "traced", f"{name}-{r}"))
            say(f"    {res['ticks_per_s']} ticks/s, cpu {res['cpu_pct']}"
                + (f", host {res['host_frames_per_s']} frames/s, {res['host_drops']} dropped"
                   if "host_drops" in res else ""))
            rounds[name].append(res)

    def med(name, key="ticks_per_s"):
        return statistics.median(x[key] for x in rounds[name])

    def med_cpu(name):
        keys = rounds[name][0]["cpu_pct"].keys()
        return {k: round(statistics.median(x["cpu_pct"][k] for x in rounds[name]), 1) for k in keys}

    b, u, t = med("baseline"), med("lockstep"), med("traced")
    return {"baseline_ticks_per_s": round(b), "lockstep_ticks_per_s": round(u),
            "lockstep_traced_ticks_per_s": round(t),
            "lockstep_to_baseline": round(u / b, 2), "traced_to_baseline": round(t / b, 2),
            "cpu_pct": {"baseline": med_cpu("baseline"), "lockstep": med_cpu("lockstep"),
                        "lockstep_traced": med_cpu("traced")},
            "host_frames_per_s": round(med("traced", "host_frames_per_s")),
            "rounds": rounds}


def sec_realtime(args) -> dict:
    from armhil.busload import measure
    from armhil.client import goal_frame
    from armhil.stack import Stack, read_goals
    from armhil.trace import Recorder

    d = LOGS / "realtime"
    d.mkdir(parents=True, exist_ok=True)
    pj, fj = d / "plant.json", d / "firmware.json"
    for f in (pj, fj):
        f.unlink(missing_ok=True)
    stack = Stack(lockstep=False, realtime_sched=True, log_dir=d,
                  plant_extra=["--stats-json", str(pj)], firmware_extra=["--stats-json", str(fj)])
    bus = open_bus(stack.interface, stack.channel)
    recorder = Recorder(d / "trace.rrd")
    goals = read_goals(ROOT / "configs" / "demo_path.csv")
    try:
        stack.start(bus)
        sched = stack.scheduling()
        bus.send(goal_frame(stack.node, 200, goals[0]))
        load = measure(bus, args.busload_seconds)     # before the window: nobody traces meanwhile
        pids = {n: p.pid for n, p in stack.procs.items()} | {"host": os.getpid()}
        cpu = CpuWindow(pids)
        t_mark = time.monotonic() + args.warmup
        t0 = None
        next_goal, k = time.monotonic(), 1
        frames = 0
        while True:
            now = time.monotonic()
            if t0 is None and now >= t_mark:
                for p in stack.procs.values():
                    p.send_signal(signal.SIGUSR1)      # the window starts: counters from zero
                t0 = now
                cpu.start()
            if t0 is not None and now >= t0 + args.realtime_seconds:
                cpu_pct = cpu.stop()
                for p in stack.procs.values():         # the window ends: stats written now
                    p.send_signal(signal.SIGTERM)
                break
            if now >= next_goal:                       # keep the arm moving along the demo path
                bus.send(goal_frame(stack.node, (k % 200) + 1, goals[k % len(goals)]))
                k += 1
                next_goal = now + 3.0
            for dd in frames_of(bus, stack.node, 0.05):
                recorder.feed(*dd)
                frames += t0 is not None
        t1 = time.monotonic()
    finally:
        stack.stop()
        if recorder is not None:
            recorder.close()
        bus.shutdown()
    period_us = 1e6 / float(config.rates()["control_hz"])
    fw, pl = read_json(fj), read_json(pj)
    both = sorted([[round(t, 4), "fw", us] for t, us in fw["missed_at"]] +
                  [[round(t, 4), "plant", us] for t, us in pl["missed_at"]])
    return {"seconds": round(t1 - t0, 1), "rate_hz": config.rates()["control_hz"],
            "missed_at": both, "stalls": stall_episodes(both),
            "firmware": hist_stats(fw["lateness_us"], period_us),
            "plant": hist_stats(pl["lateness_us"], period_us)
            | {"slips": pl["resyncs"] - pl["mark"].get("resyncs", 0),
               "torque_age_max": pl["torque_age_max"]},
            "cpu_pct": cpu_pct, "host_frames_per_s": round(frames / (t1 - t0)),
            "scheduling": sched, "bus_load_measured_pct": round(load.percent, 2),
            "bus_frames_per_s": round(load.frames_per_s)}


def stall_episodes(missed: list, gap_s: float = 0.2) -> dict:
    """Missed ticks grouped into episodes (misses less than gap_s apart); an
    episode in which firmware and plant, on different CPUs, both missed is
    the machine stopping them both (here: the VM's CPU quota, or another
    job), not either loop being slow."""
    eps: list[list] = []
    for ev in missed:
        if eps and ev[0] - eps[-1][-1][0] < gap_s:
            eps[-1].append(ev)
        else:
            eps.append([ev])
    shared = [e for e in eps if {w for _, w, _ in e} == {"fw", "plant"}]
    return {"episodes": len(eps), "both_processes": len(shared),
            "misses_in_those": sum(len(e) for e in shared),
            "longest_ms": round(max((us for e in eps for *_, us in e), default=0) / 1000, 1)}


def sec_busload(args) -> dict:
    from armhil.busload import computed_load

    c = computed_load(exact=True)
    return {"computed_pct": round(c.percent, 2), "computed_exact_pct": round(c.exact_percent, 2),
            "computed_frames_per_s": round(c.frames_per_s)}


def sec_scale(args) -> dict:
    from armhil.busload import computed_load
    from armhil.client import goal_frame
    from armhil.stack import Stack

    rows = []
    for n in args.arms:
        stacks, files = [], []
        bus = open_bus()
        try:
            for node in range(1, n + 1):
                dd = LOGS / f"scale-{n}" / f"node{node}"
                dd.mkdir(parents=True, exist_ok=True)
                pj, fj = dd / "plant.json", dd / "firmware.json"
                for f in (pj, fj):
                    f.unlink(missing_ok=True)
                s = Stack(lockstep=True, node=node, log_dir=dd,
                          plant_extra=["--stats-json", str(pj)],
                          firmware_extra=["--stats-json", str(fj)])
                s.start(bus)
                bus.send(goal_frame(node, 1, GOAL))
                stacks.append(s)
                files.append((pj, fj))
            bus.shutdown()
            bus = None
            time.sleep(args.warmup)
            pids = {f"{name}{i + 1}": p.pid for i, s in enumerate(stacks)
                    for name, p in s.procs.items()}
            for s in stacks:
                for p in s.procs.values():
                    p.send_signal(signal.SIGUSR1)
            cpu = CpuWindow(pids)
            t0 = time.monotonic()
            cpu.start()
            time.sleep(args.seconds)
            t1 = time.monotonic()
            cpu_pct = cpu.stop()
        finally:
            for s in stacks:
                s.stop()
            if bus is not None:
                bus.shutdown()
        rates, frames, span = [], 0.0, 0.0
        for pj, fj in files:
            ps, fw = read_json(pj), read_json(fj)
            rates.append(round(rate_in(ps["progress"], t0, t1)))
            m = ps["mark"]
            pl_frames = ((ps["encoder_sent"] - m["encoder_sent"]) + (ps["ee_sent"] - m["ee_sent"])
                         + (ps["status_sent"] - m["status_sent"]))
            frames += pl_frames / (ps["t_end"] - m["t"]) + fw["frames_tx"] / fw["wall_s"]
        per_tick_bits = computed_load(nodes=n).bits_per_s / 1000.0 / n   # per arm per 1 ms tick
        total = sum(rates)
        rows.append({"arms": n, "ticks_per_s_per_arm": rates, "ticks_per_s_total": total,
                     "cpu_pct_total": round(sum(cpu_pct.values()), 1),
                     "cpu_pct": cpu_pct, "frames_per_s": round(frames),
                     "bus_mbit_s_equivalent": round(total * per_tick_bits / 1e6, 2),
                     "bus_load_pct_at_1khz": round(computed_load(nodes=n).percent, 1)})
        say(f"  {n} arm(s): {rates} ticks/s, cpu total {rows[-1]['cpu_pct_total']} %")
    return {"rows": rows}


# ---- the table ---------------------------------------------------------------

def table(res: dict) -> str:
    L = []

    def row(name, value, note=""):
        L.append(f"  {name:<38} {value:>16}  {note}")

    def target(ok):
        return "" if ok is None else ("[target met]" if ok else "[TARGET MISSED]")

    lp = res.get("loop")
    if lp:
        row("baseline_ticks_per_s", lp["baseline_ticks_per_s"],
            "coursework loop: Python PID + numpy IK, python-can + cantools")
        row("lockstep_ticks_per_s", lp["lockstep_ticks_per_s"],
            f"x{lp['lockstep_to_baseline']} baseline  "
            + target(lp["lockstep_ticks_per_s"] >= TARGETS["lockstep_ticks_per_s"]))
        row("lockstep_traced_ticks_per_s", lp["lockstep_traced_ticks_per_s"],
            f"x{lp['traced_to_baseline']} baseline  "
            + target(lp["lockstep_traced_ticks_per_s"] >= TARGETS["lockstep_traced_ticks_per_s"]
                     and lp["traced_to_baseline"] >= TARGETS["traced_to_baseline"]))
        for k, v in lp["cpu_pct"].items():
            row(f"cpu_pct {k}", ", ".join(f"{n} {p:g}" for n, p in v.items()))
    rtt = res.get("rtt")
    if rtt:
        for k, v in rtt.items():
            if isinstance(v, dict):
                row(f"rtt_us {k}", f"{v['p50_us']:g} / {v['p99_us']:g} / {v['max_us']:g}",
                    f"p50 / p99 / max, {v['samples']} round trips")
            else:
                row(f"rtt_us {k}", "-", v)
    tk = res.get("tick")
    if tk:
        row("firmware_tick_ns", tk["firmware_tick_ns"], "3 PIDs + trajectory + gravity, + frames")
        row("firmware_lockstep_frame_ns", tk["firmware_lockstep_frame_ns"], "encoder in, torque out")
        row("goal_ns", tk["goal_ns"], "CART_GOAL: IK + select + workspace + plan")
    kn = res.get("kin")
    if kn:
        row("ik_ns", kn["ik_ns"], f"fixed IK + select (numpy seed IK: {kn['numpy_seed_ik_ns']:g} ns)")
    rt = res.get("realtime")
    if rt:
        for who in ("firmware", "plant"):
            r = rt[who]
            ok = (r.get("missed_pct", 100) <= TARGETS["missed_pct"]
                  and r.get("jitter_p99_us", 1e9) <= TARGETS["jitter_p99_us"])
            row(f"realtime {who}", f"{r['missed']}/{r['ticks']} missed",
                f"{r['missed_pct']:g} %, jitter p99 {r['jitter_p99_us']} us, max "
                f"{r['jitter_max_us']} us  " + target(ok))
        st = rt["stalls"]
        row("realtime stalls", f"{st['both_processes']}/{st['episodes']} shared",
            f"episodes of missed ticks hitting firmware and plant at once ({st['misses_in_those']} "
            f"misses), longest {st['longest_ms']} ms")
        c = rt["cpu_pct"]
        row("cpu_pct realtime", ", ".join(f"{n} {p:g}" for n, p in c.items()),
            target(c["host"] <= TARGETS["host_cpu_pct_realtime"]))
        row("realtime scheduling", "", "; ".join(f"{k}: {v}" for k, v in rt["scheduling"].items()))
        row("bus load measured (real time)", f"{rt['bus_load_measured_pct']:g} %",
            f"{rt['bus_frames_per_s']} frames/s, 1 Mbit/s classical CAN")
    bl = res.get("busload")
    if bl:
        row("bus load computed", f"{bl['computed_pct']:g} %",
            f"worst case (exact per id: {bl['computed_exact_pct']:g} %)")
    sc = res.get("scale")
    if sc:
        L.append("")
        L.append(f"  {'arms':>4}  {'ticks/s per arm':<24} {'total':>7} {'cpu % (all)':>11} "
                 f"{'frames/s':>9} {'Mbit/s equiv.':>13} {'bus % at 1 kHz':>14}")
        for r in sc["rows"]:
            L.append(f"  {r['arms']:>4}  {' '.join(map(str, r['ticks_per_s_per_arm'])):<24} "
                     f"{r['ticks_per_s_total']:>7} {r['cpu_pct_total']:>11} {r['frames_per_s']:>9} "
                     f"{r['bus_mbit_s_equivalent']:>13} {r['bus_load_pct_at_1khz']:>14}")
    return "\n".join(L)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", help="comma-separated sections (default: all)")
    ap.add_argument("--seconds", type=float, default=5.0, help="lockstep measuring window (s)")
    ap.add_argument("--warmup", type=float, default=1.0, help="wall seconds before a window")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of the loop section (medians)")
    ap.add_argument("--realtime-seconds", type=float, default=60.0)
    ap.add_argument("--busload-seconds", type=float, default=3.0)
    ap.add_argument("--rtt-count", type=int, default=20000)
    ap.add_argument("--arms", default="1,2,4")
    ap.add_argument("--affinity", choices=("stack", "os", "split"), default="stack",
                    help="lockstep CPU placement: armhil.stack's (default), the scheduler's, "
                    "or firmware and plant on different CPUs")
    ap.add_argument("--ablation", action="store_true",
                    help="the loop section once per old path of armproto.hotpath")
    ap.add_argument("--json", default=str(BUILD / "bench.json"))
    args = ap.parse_args(argv)
    args.arms = [int(x) for x in args.arms.split(",")]
    if os.environ.get("ARMHIL_IN_VM"):
        say("bench: inside a TCG VM: timings are not representative; not measuring")
        return 2
    if args.ablation:
        return ablation(args)
    order = ["kin", "tick", "rtt", "loop", "realtime", "busload", "scale"]
    only = order if not args.only else args.only.split(",")
    res = {"command": " ".join(sys.argv), "machine": {"cpus": os.cpu_count(),
           "processor": platform.processor() or platform.machine(), "python": platform.python_version()},
           "old_paths": os.environ.get(hotpath.ENV, "")}
    t_all = time.monotonic()
    for name in order:
        if name not in only:
            continue
        say(f"bench: {name} ...")
        t = time.monotonic()
        res[name] = globals()[f"sec_{name}"](args)
        say(f"bench: {name} done in {time.monotonic() - t:.0f} s")
    res["wall_s"] = round(time.monotonic() - t_all, 1)
    flat = {}
    if "loop" in res:
        flat.update({k: res["loop"][k] for k in ("baseline_ticks_per_s", "lockstep_ticks_per_s",
                     "lockstep_traced_ticks_per_s", "lockstep_to_baseline", "traced_to_baseline")})
    if "rtt" in res:
        flat["rtt_us"] = {k: ({q[:-3]: v[q] for q in ("p50_us", "p99_us", "max_us")}
                              if isinstance(v, dict) else v) for k, v in res["rtt"].items()}
    if "tick" in res:
        flat["firmware_tick_ns"] = res["tick"]["firmware_tick_ns"]
    if "kin" in res:
        flat["ik_ns"] = res["kin"]["ik_ns"]
    if "realtime" in res:
        flat["realtime"] = {w: {k: res["realtime"][w][k] for k in ("ticks", "missed", "missed_pct",
                                                                  "jitter_p99_us")}
                            for w in ("firmware", "plant")}
    cpu = {}
    if "loop" in res:
        cpu.update(res["loop"]["cpu_pct"])
    if "realtime" in res:
        cpu["realtime"] = res["realtime"]["cpu_pct"]
    if cpu:
        flat["cpu_pct"] = cpu
    if "busload" in res or "realtime" in res:
        flat["bus_load_pct"] = {"computed": res.get("busload", {}).get("computed_pct"),
                                "measured": res.get("realtime", {}).get("bus_load_measured_pct")}
    out = {**flat, "detail": res}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    say("")
    say(f"armhil bench ({res['machine']['cpus']} CPUs, {res['wall_s']:.0f} s, "
        f"{'old paths: ' + res['old_paths'] if res['old_paths'] else 'all optimisations on'})")
    say(table(res))
    say(f"\n(written to {args.json})")
    return 0


def ablation(args) -> int:
    """Each optimisation's before/after in one run: the lockstep loop (untraced
    and traced) with one old path selected at a time, beside all on and all
    off, interleaved over --rounds rounds (medians); then the real-time
    optimisations the same way over --realtime-seconds (default here 20 s)."""
    lock_names = [n for n in hotpath.NAMES if n not in ("plant_gc", "plant_rt_wait")]
    variants = [("all on", "")] + [(f"old {n}", n) for n in lock_names] + [("all old", "all")]
    runs: dict[str, list] = {label: [] for label, _ in variants}
    saved = os.environ.get(hotpath.ENV)

    def with_old(value, fn):
        os.environ[hotpath.ENV] = value
        try:
            return fn()
        finally:
            if saved is None:
                os.environ.pop(hotpath.ENV, None)
            else:
                os.environ[hotpath.ENV] = saved

    for r in range(args.rounds):
        for label, value in variants:
            u = with_old(value, lambda: lockstep_run(args, False, "ablation-u"))
            t = with_old(value, lambda: lockstep_run(args, True, "ablation-t"))
            runs[label].append((u, t))
            say(f"  round {r + 1} {label:<20} untraced {u['ticks_per_s']:>6}  traced "
                f"{t['ticks_per_s']:>6} (host dropped {t['host_drops']})")
    rows = []
    for label, value in variants:
        u = statistics.median(x[0]["ticks_per_s"] for x in runs[label])
        t = statistics.median(x[1]["ticks_per_s"] for x in runs[label])
        host = statistics.median(x[1]["cpu_pct"]["host"] / max(1, x[1]["host_frames_per_s"]) * 1e4
                                 for x in runs[label])     # % of a core per 1000 frames/s... as us
        rows.append({"variant": label, "old_paths": value, "lockstep_ticks_per_s": round(u),
                     "lockstep_traced_ticks_per_s": round(t), "host_us_per_frame": round(host, 2),
                     "runs": runs[label]})
    scale_rows = []
    n_arms = max(args.arms)
    for label, value in [("all on", ""), ("old fw_filter", "fw_filter"),
                         ("old plant_filter", "plant_filter"), ("old fw_mmsg", "fw_mmsg"),
                         ("old both filters", "fw_filter,plant_filter")]:
        sc = with_old(value, lambda: sec_scale(argparse.Namespace(**{**vars(args), "arms": [n_arms]})))
        r0 = sc["rows"][0]
        scale_rows.append({"variant": label, "old_paths": value, **r0})
        say(f"  {n_arms} arms {label:<18} {r0['ticks_per_s_total']} ticks/s in all, "
            f"cpu {r0['cpu_pct_total']} %")
    rt_rows = []
    rt_secs = args.realtime_seconds if args.realtime_seconds != 60.0 else 20.0
    rt_args = argparse.Namespace(**{**vars(args), "realtime_seconds": rt_secs})
    for label, value in [("all on", ""), ("old plant_rt_wait", "plant_rt_wait"),
                         ("old plant_gc", "plant_gc")]:
        rt = with_old(value, lambda: sec_realtime(rt_args))
        rt_rows.append({"variant": label, "old_paths": value, "firmware": rt["firmware"],
                        "plant": rt["plant"], "cpu_pct": rt["cpu_pct"]})
        say(f"  realtime {label:<18} plant {rt['plant']['missed']}/{rt['plant']['ticks']} missed, "
            f"p99 {rt['plant']['jitter_p99_us']} us, cpu {rt['cpu_pct']}")
    path = Path(args.json).with_name("bench_ablation.json")
    path.write_text(json.dumps({"lockstep": rows, "scale": scale_rows, "realtime": rt_rows},
                               indent=1) + "\n")
    base = rows[0]
    say(f"\nablation, lockstep ticks/s (medians of {args.rounds}; 'old X' = only X reverted):")
    say(f"  {'variant':<20} {'untraced':>9} {'traced':>9}   relative to all on   host us/frame")
    for r in rows:
        say(f"  {r['variant']:<20} {r['lockstep_ticks_per_s']:>9} {r['lockstep_traced_ticks_per_s']:>9}"
            f"   {r['lockstep_ticks_per_s'] / base['lockstep_ticks_per_s']:5.2f}x "
            f"{r['lockstep_traced_ticks_per_s'] / base['lockstep_traced_ticks_per_s']:5.2f}x"
            f"         {r['host_us_per_frame']:6.2f}")
    say(f"\nablation, {n_arms} arms on one bus, lockstep (one run each):")
    for r in scale_rows:
        say(f"  {r['variant']:<20} {r['ticks_per_s_total']:>7} ticks/s in all "
            f"({' '.join(map(str, r['ticks_per_s_per_arm']))}), cpu {r['cpu_pct_total']} %")
    say(f"\nablation, real time over {rt_secs:g} s at 1 kHz (host tracing):")
    for r in rt_rows:
        f, p_ = r["firmware"], r["plant"]
        say(f"  {r['variant']:<20} plant missed {p_['missed_pct']:g} % p99 {p_['jitter_p99_us']} us; "
            f"firmware missed {f['missed_pct']:g} % p99 {f['jitter_p99_us']} us; cpu {r['cpu_pct']}")
    say(f"\n(written to {path})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
