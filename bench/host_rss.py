"""Memory over a long run, for `make bench`'s rss rows: the real `armctl run`
(the host's loop as make run has it: the stack, every frame to the
recording's segments and the event reporter) for at least --sim-hours of
simulated time, the resident set size of each of its processes sampled
from outside once a second (/proc/PID/status, VmRSS): the host, the
firmware, the plant, and the segment tracers (one process per segment,
armhil.trace_worker: their peak, since each ends with its segment).

    python bench/host_rss.py [--sim-hours H] [--rtf R] [--segment-s S] [--json OUT] [--logs DIR]

Goals along the demo path keep the arm moving (a goal once the one before
it has ended, armctl run's own lines saying so). Simulated time is read
from the stamps armctl run prints with those lines; growth is per simulated
hour, three ways (bench/longrun.growth: least squares through every sample,
through the troughs, and last tenth against first tenth), after the first
--skip of the run (start-up: imports, allocator pools). The recording is
deleted at the end; its manifest's figures (segments, bytes per simulated
hour, frames lost) stay in the JSON.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

from longrun import ROOT, LongRun, growth


def drive(run: LongRun, sim_target_s: float, max_wall_s: float, goals, on_cycle=None,
          stopping=lambda: False, on_progress=None, progress_s: float = 60.0) -> dict:
    """Goals one after another until sim_target_s of simulated time (or
    max_wall_s of wall time, or the run stopping, or stopping() true: the
    user's Ctrl-C). on_cycle(run, k) runs after each round of the path (the
    soak's gain changes and e-stops); on_progress(run, outcome), if given,
    every progress_s of wall time, after a sample. A goal whose answer the
    run's end cut off is counted as cut_short, not unanswered."""
    def going() -> bool:
        return run.alive() and not stopping()

    k = gid = 0
    outcome = {"sent": 0, "reached": 0, "rejected": 0, "aborted": 0, "unanswered": 0, "cut_short": 0}
    next_sample = 0.0
    next_progress = time.monotonic() + progress_s
    while going() and run.sim_s() < sim_target_s and time.monotonic() - run.t0 < max_wall_s:
        gid = gid % 250 + 1
        run.goal(gid, goals[k % len(goals)])
        outcome["sent"] += 1
        deadline = time.monotonic() + 60
        got = None
        while got is None and time.monotonic() < deadline and going():
            if time.monotonic() >= next_sample:
                run.sample()
                next_sample = time.monotonic() + 1.0
                if on_progress is not None and time.monotonic() >= next_progress:
                    on_progress(run, outcome)
                    next_progress = time.monotonic() + progress_s
            got = run.wait_line(rf"\bgoal {gid}: (reached|rejected|aborted)", 0.5)
        if got is None:
            outcome["unanswered" if going() else "cut_short"] += 1
        else:
            for word in ("reached", "rejected", "aborted"):
                if f"goal {gid}: {word}" in got:
                    outcome[word] += 1
        k += 1
        if on_cycle is not None and k % len(goals) == 0:
            on_cycle(run, k // len(goals))
    run.sample()
    return outcome


def report(run: LongRun, skip: float, outcome: dict) -> dict:
    sim = run.summary.get("sim_s") or run.sim_s()
    wall = run.summary.get("wall_s")
    out = {"rtf_asked": run.rtf, "sim_s": sim, "wall_s": wall,
           "sim_per_wall": round(sim / wall, 3) if wall else None, "goals": outcome,
           "command": " ".join(run.argv[1:]), "summary": run.summary,
           "socket_drops": getattr(run, "drops_at_end", None)}
    for who, s in run.samples.items():
        out[who] = growth(s, skip_s=skip * sim) if s else None
        if out[who] and who != "tracer":
            # make bench's row: the trough slope (what stays after each flush's buffer goes)
            out[who]["kb_per_sim_hour"] = out[who].get("trough_kb_per_h")
            out[who]["series_kb"] = [r for _, r in s[::max(1, len(s) // 20)]]
    if out.get("tracer"):
        out["tracer"] = {"processes": len(run.tracer_peaks),
                         "peak_kb_max": max(run.tracer_peaks.values(), default=None),
                         "peak_kb_min": min(run.tracer_peaks.values(), default=None)}
    m = run.manifest()
    if m:
        segs = m["segments"]
        b = sum(e.get("bytes") or 0 for e in segs)
        out["recording"] = {"segments": len(segs), "bytes": b,
                            "mb_per_sim_hour": round(b / 2**20 / (sim / 3600), 1) if sim else None,
                            "lost": sum(e.get("lost") or 0 for e in segs),
                            "encoder_gaps": sum(e.get("encoder_gaps") or 0 for e in segs),
                            "failed": [e["index"] for e in segs if e.get("state") == "failed"]}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sim-hours", type=float, default=1.0, help="simulated time to run (default 1 h)")
    ap.add_argument("--rtf", type=float, default=0.0,
                    help="real-time factor to pace to (default 0: as fast as the loop runs)")
    ap.add_argument("--segment-s", type=float, default=600.0, help="--max-bag-duration (simulated s)")
    ap.add_argument("--skip", type=float, default=0.1, help="fraction of the run left out as start-up")
    ap.add_argument("--max-wall-s", type=float, default=3600.0, help="stop after this much wall time anyway")
    ap.add_argument("--json", default=None)
    ap.add_argument("--logs", default=str(ROOT / "build" / "bench-logs" / "rss"))
    ap.add_argument("--keep-recording", action="store_true")
    args = ap.parse_args(argv)
    from armhil.geometry import read_goals

    goals = read_goals(ROOT / "configs" / "demo_path.csv")
    run = LongRun(Path(args.logs), rtf=args.rtf, name="bench-rss",
                  extra=["--max-bag-duration", f"{args.segment_s:g}", "--keep", "all"])
    try:
        with run:
            outcome = drive(run, args.sim_hours * 3600, args.max_wall_s, goals)
        out = report(run, args.skip, outcome)
    finally:
        if not args.keep_recording:
            shutil.rmtree(run.rrd, ignore_errors=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
