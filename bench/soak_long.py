"""make soak-long: make run's stack for many simulated hours at a high
real-time factor, driven as a user would and checked at the end.

    python bench/soak_long.py [--sim-hours 8] [--rtf R] [--segment-s 600] [--logs DIR]

`armctl run` (paced lockstep at --rtf; 0: as fast as the loop runs) with
its recording and a CAN log in segments, and from outside it, in this
process: goals along configs/demo_path.csv one after another, after each
round of the path a gain change (joint 0's p between the default preset's
value and 1.2 times it), every --estop-every rounds an e-stop, a clear and
an enable, each checked in armctl run's own lines. Every second: each
process's VmRSS (/proc/PID/status). At the end (its exit status says
whether all hold):

  faults      none it did not ask for (armctl run's summary: no FAULT; its
              e-stops are the ones asked for)
  frames      none lost by the tracer or the CAN log: per segment, no trace
              frame lost, no encoder tick missing, every frame sent to its
              tracer arrived; the host's socket dropped nothing; the CAN log's
              segments hold the frames the run counted into them (read back)
  verify      every segment of both sets: `armctl verify`
  memory      RSS growth per simulated hour of host, firmware and plant, and
              the segment tracers' peak (bench/longrun.growth); the host's
              target: <= 2 MB per simulated hour
  disk        bytes per simulated hour, recording and CAN log

The report: DIR/STAMP/report.json and report.md (and printed); the
recording and the CAN log stay beside it unless --delete-recording.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

from host_rss import drive
from longrun import ARMCTL, ROOT, LongRun, growth

HOST_TARGET_KB_PER_H = 2048


class Events:
    """The soak's asked-for changes, each checked in armctl run's lines."""

    def __init__(self, estop_every: int, p_default: float):
        self.estop_every = estop_every
        self.p_values = (p_default, p_default * 1.2)     # round 1 changes it, round 2 changes it back
        self.asked = {"gain_changes": 0, "estops": 0, "clears": 0, "enables": 0}
        self.seen = {k: 0 for k in self.asked}
        self.seq = 0

    def __call__(self, run: LongRun, rounds: int) -> None:
        self.seq = (self.seq + 1) % 256
        p = self.p_values[rounds % 2]
        run.set_param(0, "p", p, seq=self.seq)
        self.asked["gain_changes"] += 1
        if run.wait_line(rf"parameter: joint 0 p = {p:g}\b", 30):
            self.seen["gain_changes"] += 1
        if self.estop_every and rounds % self.estop_every == 0:
            run.estop()
            self.asked["estops"] += 1
            if run.wait_line(r"firmware: .*-> ESTOP", 30):
                self.seen["estops"] += 1
            run.command("clear", seq=self.seq)
            self.asked["clears"] += 1
            if run.wait_line(r"firmware: .*ESTOP.* -> .*IDLE", 30):
                self.seen["clears"] += 1
            run.command("enable", seq=self.seq)
            self.asked["enables"] += 1
            if run.wait_line(r"firmware: .*IDLE.* -> .*ENABLED", 30):
                self.seen["enables"] += 1


def progress_line(sim_s: float, target_s: float, wall_s: float, outcome: dict,
                  host_kb: int | None, drops: int | None) -> str:
    """One line of how far the soak is: simulated hours, the rate, the goals
    answered, the host's RSS, the socket's drops, and the wall time to go at
    the rate so far."""
    rtf = sim_s / wall_s if wall_s > 0 else 0.0
    answered = sum(outcome[k] for k in ("reached", "rejected", "aborted"))
    left = (target_s - sim_s) / rtf if rtf > 0 else None
    eta = "?" if left is None else f"{int(max(left, 0)) // 3600} h {int(max(left, 0)) % 3600 // 60:02d} min"
    host = "?" if host_kb is None else f"{host_kb / 1024:.1f} MB"
    return (f"soak-long: {sim_s / 3600:.2f} of {target_s / 3600:g} simulated hours (RTF {rtf:.2f}), "
            f"{answered} goals answered, {outcome['unanswered']} unanswered, host {host}, "
            f"socket drops {'?' if drops is None else drops}; about {eta} to go")


def read_back_canlog(canlog: Path) -> dict:
    """Each CAN log segment's frames as python-can reads them, against the manifest."""
    import can

    doc = json.loads((canlog / "manifest.json").read_text())
    out = {"segments": 0, "frames": 0, "mismatched": []}
    for e in doc["segments"]:
        if e.get("state") != "closed":
            continue
        with can.LogReader(str(canlog / e["file"])) as r:
            n = sum(1 for _ in r)
        out["segments"] += 1
        out["frames"] += n
        if n != e.get("frames"):
            out["mismatched"].append({"segment": e["index"], "read": n, "manifest": e.get("frames")})
    return out


def verdicts(run: LongRun, outcome: dict, events: Events, skip: float,
             host_target_kb_per_h: float = HOST_TARGET_KB_PER_H) -> dict:
    sim = run.summary.get("sim_s") or run.sim_s()
    wall = run.summary.get("wall_s")
    hours = sim / 3600 if sim else None
    rep: dict = {"sim_s": sim, "sim_hours": round(hours, 3) if hours else None, "wall_s": wall,
                 "rtf_asked": run.rtf, "rtf_achieved": round(sim / wall, 3) if wall else None,
                 "command": " ".join(run.argv[1:]), "goals": outcome,
                 "events": {"asked": events.asked, "seen": events.seen}, "summary": run.summary}
    out = run.output()
    faults = run.summary.get("faults")
    rep["faults"] = {"ok": faults == "none" and "-> FAULT" not in out, "summary": faults}

    doc = run.manifest("rrd") or {"segments": []}
    segs = doc["segments"]
    bad = []
    for e in segs:
        w = e.get("written") or {}
        if e.get("state") != "closed" or e.get("lost") or e.get("encoder_gaps") or e.get("error"):
            bad.append({"segment": e["index"], "state": e.get("state"), "lost": e.get("lost"),
                        "encoder_gaps": e.get("encoder_gaps"), "error": e.get("error")})
        elif abs(w.get("torque", 0) - w.get("measured", 0)) > 1:
            bad.append({"segment": e["index"], "torque": w.get("torque"), "measured": w.get("measured")})
    drops = getattr(run, "drops_at_end", None)
    back = read_back_canlog(run.canlog) if run.canlog and (run.canlog / "manifest.json").exists() else None
    rep["frames"] = {"ok": not bad and drops == 0 and back is not None and not back["mismatched"]
                     and outcome["unanswered"] == 0,
                     "segments": len(segs), "bad_segments": bad, "socket_drops": drops,
                     "trace_frames_lost": sum(e.get("lost") or 0 for e in segs),
                     "encoder_ticks_missing": sum(e.get("encoder_gaps") or 0 for e in segs),
                     "samples": sum(e.get("samples") or 0 for e in segs), "canlog_read_back": back}

    v = subprocess.run([str(ARMCTL), "verify", str(run.rrd), *([str(run.canlog)] if run.canlog else [])],
                       capture_output=True, text=True, timeout=3600, cwd=ROOT)
    rep["verify"] = {"ok": v.returncode == 0, "output": v.stdout.strip().splitlines()}

    mem = {who: growth(s, skip_s=skip * sim) for who, s in run.samples.items() if s and who != "tracer"}
    for who, s in run.samples.items():          # the curve itself, ~100 points: (sim s, kB)
        if s and who in mem:
            mem[who]["series"] = [(round(t, 1), r) for t, r in s[::max(1, len(s) // 100)]]
    mem["tracer"] = {"processes": len(run.tracer_peaks),
                     "peak_kb_max": max(run.tracer_peaks.values(), default=None),
                     "peak_kb_min": min(run.tracer_peaks.values(), default=None)}
    host = mem.get("host", {})
    worst = max((host.get(k) for k in ("slope_kb_per_h", "trough_kb_per_h", "net_kb_per_h")
                 if host.get(k) is not None), default=None)
    mem["ok"] = worst is not None and worst <= host_target_kb_per_h
    mem["host_target_kb_per_h"] = host_target_kb_per_h
    rep["memory"] = mem

    def set_bytes(p):
        return sum(f.stat().st_size for f in p.iterdir()) if p and p.is_dir() else 0

    rb, cb = set_bytes(run.rrd), set_bytes(run.canlog)
    rep["disk"] = {"recording_bytes": rb, "canlog_bytes": cb,
                   "recording_mb_per_sim_hour": round(rb / 2**20 / hours, 1) if hours else None,
                   "canlog_mb_per_sim_hour": round(cb / 2**20 / hours, 1) if hours else None}
    asked_ok = all(events.seen[k] == events.asked[k] for k in events.asked)
    rep["events"]["ok"] = asked_ok
    rep["ok"] = all(rep[k]["ok"] for k in ("faults", "frames", "verify", "memory")) and asked_ok
    return rep


def markdown(rep: dict) -> str:
    m, d, f = rep["memory"], rep["disk"], rep["frames"]
    verdict = "PASS" if rep["ok"] else "FAIL"
    if not rep.get("complete", True):
        verdict = (f"STOPPED after {rep['sim_hours']} of {rep['sim_hours_asked']:g} simulated hours"
                   + (f" ({rep['stopped_by']})" if rep.get("stopped_by") else "")
                   + ": no verdict on the whole run; the checks below hold for what it made")
    lines = [f"# make soak-long: {verdict}", "",
             f"{rep['sim_hours']} simulated hours in {rep['wall_s']} s wall "
             f"(RTF asked {rep['rtf_asked']:g}, achieved {rep['rtf_achieved']}); `{rep['command']}`", "",
             f"- faults: {'ok' if rep['faults']['ok'] else 'FAIL'} (armctl run: {rep['faults']['summary']})",
             f"- goals: {rep['goals']}",
             f"- asked for: {rep['events']['asked']}, seen: {rep['events']['seen']}",
             f"- frames: {'ok' if f['ok'] else 'FAIL'}: {f['segments']} segments, {f['samples']} samples, "
             f"{f['trace_frames_lost']} trace frames lost, {f['encoder_ticks_missing']} encoder ticks "
             f"missing, socket drops {f['socket_drops']}, CAN log read back {f['canlog_read_back']}",
             f"- verify: {'ok' if rep['verify']['ok'] else 'FAIL'}: " + " / ".join(rep["verify"]["output"]),
             f"- memory ({'ok' if m['ok'] else 'FAIL'}, host target <= {m['host_target_kb_per_h']} kB per "
             "simulated hour):"]
    for who in ("host", "firmware", "plant"):
        g = m.get(who) or {}
        lines.append(f"  - {who}: {g.get('first_kb')} -> {g.get('last_kb')} kB (max {g.get('max_kb')}); "
                     f"per simulated hour: slope {g.get('slope_kb_per_h')}, troughs "
                     f"{g.get('trough_kb_per_h')}, net {g.get('net_kb_per_h')} kB")
    t = m["tracer"]
    lines += [f"  - segment tracers: {t['processes']} processes, peak {t['peak_kb_min']}-{t['peak_kb_max']} kB",
              f"- disk: recording {d['recording_mb_per_sim_hour']} MB and CAN log "
              f"{d['canlog_mb_per_sim_hour']} MB per simulated hour "
              f"({d['recording_bytes'] + d['canlog_bytes']} bytes in all)", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sim-hours", type=float, default=8.0)
    ap.add_argument("--rtf", type=float, default=0.0,
                    help="real-time factor to pace to (0: as fast as the loop runs)")
    ap.add_argument("--segment-s", type=float, default=600.0, help="--max-bag-duration (simulated s)")
    ap.add_argument("--estop-every", type=int, default=5, help="an e-stop every N rounds of the path")
    ap.add_argument("--skip", type=float, default=0.05, help="fraction of the run left out as start-up")
    ap.add_argument("--max-wall-s", type=float, default=48 * 3600.0)
    ap.add_argument("--logs", default=str(ROOT / "build" / "soak-long"))
    ap.add_argument("--delete-recording", action="store_true")
    ap.add_argument("--host-target-kb-per-h", type=float, default=HOST_TARGET_KB_PER_H,
                    help="the host's RSS growth allowed per simulated hour (default: the issue's "
                         "2 MB; a run of minutes grows faster: its start-up is most of it)")
    ap.add_argument("--progress-s", type=float, default=60.0,
                    help="a line of progress on stderr every this many wall seconds (0: none)")
    args = ap.parse_args(argv)
    from armhil.geometry import read_goals
    from armproto import config

    logs = Path(args.logs) / time.strftime("%Y%m%d-%H%M%S")
    goals = read_goals(ROOT / "configs" / "demo_path.csv")
    events = Events(args.estop_every, float(config.gains("default")["p"][0]))
    run = LongRun(logs, rtf=args.rtf, name="soak-long", canlog=True,
                  extra=["--max-bag-duration", f"{args.segment_s:g}", "--keep", "all"])
    # Ctrl-C or SIGTERM: stop driving, stop the run, and still report the
    # hours it made (as a stopped run, not a pass)
    from armctl.common import stop_on_signals
    stop = stop_on_signals()
    t0 = time.monotonic()
    def progress(run: LongRun, outcome: dict) -> None:
        host = run.samples["host"]
        print(progress_line(run.sim_s(), args.sim_hours * 3600, time.monotonic() - run.t0, outcome,
                            host[-1][1] if host else None, run.drops_last),
              file=sys.stderr, flush=True)

    print(f"soak-long: {args.sim_hours:g} simulated hours at RTF {args.rtf:g} "
          f"({'unpaced' if not args.rtf else f'about {args.sim_hours / args.rtf:.1f} h'}); "
          f"report and recording in {logs}; Ctrl-C stops it with a report", file=sys.stderr,
          flush=True)
    with run:
        outcome = drive(run, args.sim_hours * 3600, args.max_wall_s, goals, on_cycle=events,
                        stopping=lambda: stop["now"],
                        on_progress=progress if args.progress_s > 0 else None,
                        progress_s=args.progress_s or 60.0)
    rep = verdicts(run, outcome, events, args.skip, args.host_target_kb_per_h)
    rep["sim_hours_asked"] = args.sim_hours
    rep["stopped_by"] = stop["by"]
    rep["complete"] = bool(rep["sim_hours"]) and rep["sim_hours"] >= args.sim_hours * 0.999
    rep["ok"] = rep["ok"] and rep["complete"]
    rep["driver_wall_s"] = round(time.monotonic() - t0, 1)
    rep["finished"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    (logs / "report.json").write_text(json.dumps(rep, indent=1) + "\n")
    md = markdown(rep)
    (logs / "report.md").write_text(md)
    print(md, flush=True)
    if args.delete_recording:
        for p in (run.rrd, run.canlog):
            if p is not None:
                shutil.rmtree(p, ignore_errors=True)
    return 0 if rep["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
