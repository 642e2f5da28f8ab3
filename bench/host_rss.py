"""Memory over a long run, for `make bench`'s rss rows: the real `armctl run`
(the host's loop as make run has it: the stack, every frame to the tracer
and the event reporter, a recording on disk), its resident set size and the
firmware's and the plant's sampled from /proc/PID/status (VmRSS) every
second, reported as kB per hour of simulated time.

    python bench/host_rss.py [--seconds S] [--rtf R] [--json OUT] [--logs DIR]

The run is paced at --rtf (default 4: simulated time 4x the wall clock, as
`make run RTF=4`), so a minute of wall time is four of simulated time while
the host still reads every frame (at RTF=0 a Python reader of a free-running
lockstep bus falls behind, and what it would keep is the kernel's queue, not
its own memory). Growth is the slope of a least-squares line through the
lowest samples of six windows after the first 20 % of the run (start-up:
imports, the recording's first chunks, allocator pools; the troughs, since
the tracer's buffer fills and empties at every flush), scaled by the run's simulated time per wall
second (from armctl run's own summary line). Goals along the demo path keep
the arm moving (armctl goal, from this process, on the stack's bus).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def rss_kb(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return None


def children_of(pid: int) -> list[int]:
    try:
        return [int(x) for x in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def comm(pid: int) -> str:
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return ""
    words = [w.decode(errors="replace") for w in cmd if w]
    if any("sim_bridge" in w for w in words):
        return "plant"
    if words and (words[0].endswith("armfw") or "armhil.m4" in words):
        return "firmware"
    return ""


def slope_per_s(samples: list[tuple[float, int]]) -> float | None:
    if len(samples) < 3:
        return None
    n = len(samples)
    mt = sum(t for t, _ in samples) / n
    mr = sum(r for _, r in samples) / n
    var = sum((t - mt) ** 2 for t, _ in samples)
    if var == 0:
        return None
    return sum((t - mt) * (r - mr) for t, r in samples) / var


def run(seconds: float, rtf: float, logs: Path) -> dict:
    from armhil.client import goal_frame
    from armhil.geometry import read_goals
    from armproto.bus import open_bus

    logs.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, ARMHIL_RUN_ROOT=str(logs / "runs"))
    rrd = logs / f"run-{os.getpid()}-{int(time.time())}.rrd"
    argv = [str(ROOT / ".venv" / "bin" / "armctl"), "run", "--run", "bench-rss", "--rtf", repr(rtf),
            "--viewer", "none", "--rrd", str(rrd)]
    out_path = logs / "armctl-run.out"
    with open(out_path, "w") as out:
        proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, env=env, cwd=ROOT)
    goals = read_goals(ROOT / "configs" / "demo_path.csv")
    bus = open_bus()
    samples: dict[str, list] = {"host": [], "firmware": [], "plant": []}
    try:
        deadline = time.monotonic() + 60
        while "armhil: running" not in out_path.read_text():     # the stack is up
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("armctl run did not start: " + out_path.read_text()[-500:])
            time.sleep(0.2)
        pids = {"host": proc.pid}
        for c in children_of(proc.pid):
            if comm(c):
                pids[comm(c)] = c
        t0 = time.monotonic()
        k, next_goal = 0, t0
        while (now := time.monotonic()) < t0 + seconds:
            if proc.poll() is not None:
                raise RuntimeError("armctl run stopped: " + out_path.read_text()[-500:])
            for who, pid in pids.items():
                r = rss_kb(pid)
                if r is not None:
                    samples[who].append((now - t0, r))
            if now >= next_goal:
                bus.send(goal_frame(1, (k % 150) + 1, goals[k % len(goals)]))
                k += 1
                next_goal = now + 3.0 / rtf       # three simulated seconds a goal
            time.sleep(1.0)
        wall = time.monotonic() - t0
    finally:
        bus.shutdown()
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    text = out_path.read_text()
    m = re.search(r"stopped after ([0-9.]+) s simulated in ([0-9.]+) s", text)
    if not m:
        raise RuntimeError("no summary line from armctl run: " + text[-500:])
    sim_total, wall_total = float(m.group(1)), float(m.group(2))
    sim_per_wall = sim_total / wall_total if wall_total > 0 else None
    out = {"rtf_asked": rtf, "sim_s": round(sim_total, 1), "wall_s": round(wall, 1),
           "sim_per_wall": None if sim_per_wall is None else round(sim_per_wall, 3),
           "goals_sent": k, "command": " ".join(argv[1:])}
    for who, s in samples.items():
        if not s:
            out[who] = None
            continue
        kept = [x for x in s if x[0] >= 0.2 * wall]
        # the lower envelope: the tracer's buffer fills and empties at each
        # flush (a sawtooth of a few MB); what stays is its troughs' slope
        w = max(1, len(kept) // 6)
        troughs = [min(kept[k:k + w], key=lambda x: x[1]) for k in range(0, len(kept), w)]
        sl = slope_per_s(troughs)
        out[who] = {"first_kb": s[0][1], "last_kb": s[-1][1], "samples": len(s),
                    "series_kb": [r for _, r in s[::max(1, len(s) // 20)]],
                    "kb_per_wall_s": None if sl is None else round(sl, 3),
                    "kb_per_sim_hour": None if sl is None or not sim_per_wall
                    else round(sl / sim_per_wall * 3600)}
    try:
        rrd.unlink()
    except OSError:
        pass
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rtf", type=float, default=4.0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--logs", default=str(ROOT / "build" / "bench-logs" / "rss"))
    args = ap.parse_args(argv)
    out = run(args.seconds, args.rtf, Path(args.logs))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
