"""The work behind `armctl tune` and `armctl sweep` (cli/armctl/tune.py
and sweep.py parse the command line and call these)."""

from __future__ import annotations

import json
from pathlib import Path

from armproto import ArmhilError, config

from .progress import Progress


def _write(path: str | Path, text: str) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text)
    return p


def _workers(args) -> int | None:
    if args.workers is not None and args.workers < 1:
        raise ArmhilError(f"--workers must be >= 1, got {args.workers}")
    return args.workers


def ros_path_for(out: str | None, ros: str | None) -> Path | None:
    if ros:
        return Path(ros)
    if not out:
        return None
    p = Path(out)
    if p.parent.resolve() == (config.CONFIG_DIR / "gains").resolve():
        return config.CONFIG_DIR / "ros" / f"{p.stem}.yaml"
    return p.with_suffix(".yaml")


#: armctl tune's exit codes (host/armhil/cli/tune.py's help says the same).
EXIT_IMPROVED = 0       # new gains on every tuned joint, no worse than the seed anywhere, in the spec's bounds
EXIT_SPEC_NOT_MET = 1   # new gains on every tuned joint, no worse than the seed, outside the spec's bounds
EXIT_BAD_INPUT = 2      # bad input or set-up (ArmhilError's code): nothing written
EXIT_KEPT_SEED = 3      # on some joint nothing at least as good as the seed: its gains kept


def exit_code(report: dict) -> int:
    if any(e["kept_seed"] for e in report["joints"]):
        return EXIT_KEPT_SEED
    return EXIT_IMPROVED if all(e["meets_bounds"] for e in report["joints"]) else EXIT_SPEC_NOT_MET


def _gc(v: bool) -> str:
    return "gc on" if v else "gc off"


#: result key -> how the summary names it, and its unit
_NAMES = {"rise_s": ("rise", " s"), "overshoot_pct": ("overshoot", " %"), "settling_s": ("settling", " s"),
          "sse_mrad": ("sse", " mrad"), "status": ("status", "")}


def _v(key: str, v) -> str:
    return "n/a" if v is None else f"{v:g}{_NAMES[key][1]}" if isinstance(v, (int, float)) else str(v)


def _by_metric(items: list[dict]) -> str:
    """[{metric, gravity_comp}] -> "rise (gc on, off), sse (gc on)"."""
    out: dict[str, list[str]] = {}
    for b in items:
        out.setdefault(b["metric"], []).append("on" if b["gravity_comp"] else "off")
    return ", ".join(f"{_NAMES[k][0]} (gc {', '.join(sorted(set(v), reverse=True))})"
                     for k, v in sorted(out.items(), key=lambda kv: list(_NAMES).index(kv[0])))


def _worse(items: list[dict], j: int, seed: str) -> str:
    def one(w):
        whose = "" if w["joint"] == j else f"joint {w['joint']}'s step "
        return (f"worse on {whose}{_NAMES[w['metric']][0]} ({_gc(w['gravity_comp'])}): "
                f"{_v(w['metric'], w['candidate'])} vs {_v(w['metric'], w['seed'])} ({seed})")
    return "; ".join(one(w) for w in items)


def summary(report: dict) -> list[str]:
    """What armctl tune prints per joint: the gains written, and why."""
    g, seed = report["gains"], report["seed_preset"]
    out = []
    for e in report["joints"]:
        j = e["joint"]
        gains = f"p {g['p'][j]:g}, i {g['i'][j]:g}, d {g['d'][j]:g}, i_clamp {g['i_clamp'][j]:g}"
        spec = ("spec met" if e["meets_spec"] else "spec missed on " + _by_metric(e["misses"])
                if e["misses"] else "spec not met")
        if not e["kept_seed"]:
            out.append(f"  joint {j}: new gains {gains} (trial {e['best_trial']}, J {e['inertia_kgm2']:g} "
                       f"kg*m^2, {spec}): no worse than {seed} on any metric, better on "
                       + _by_metric(e["better_on"]))
        else:
            r = e["rejected"]
            where = ("in its search" if e["kept_at"] == "search"
                     else "re-measured side by side with the whole preset")
            out.append(f"  joint {j}: kept {seed}'s gains {gains} ({spec}): nothing at least as good found "
                       f"{where}; the best candidate (trial {r['trial']}: p {r['p']:g}, i {r['i']:g}, "
                       f"d {r['d']:g}, i_clamp {r['i_clamp']:g}) is")
            if e["blocked_by"]:
                for b in e["blocked_by"]:
                    out.append("    " + _worse([b], j, seed))
            else:
                out.append(f"    no better than {seed} on any metric (equal within the ties)")
        skip = 1 if e["kept_at"] == "side by side" else 0     # the best candidate, above
        for t in e.get("turned_down", [])[skip:]:
            out.append(f"    trial {t['trial']} (p {t['p']:g}, i {t['i']:g}, d {t['d']:g}, i_clamp "
                       f"{t['i_clamp']:g}) turned down side by side: " + _worse(t["worse"], j, seed))
        for a in e.get("at_limit", []):
            if "trials_clipped" in a:
                out.append(f"    {a['gain']} {a['value']:g} is {a['why']}: "
                           f"{a['trials_clipped']} of {a['trials']} trials asked for more")
            else:
                out.append(f"    the search ended at {a['why']} ({a['gain']} {a['value']:g})")
        if "start" in e:
            s = e["start"]
            out.append(f"    start p {s['p']:g}, i {s['i']:g}, d {s['d']:g}: {s['status']}"
                       + (f" ({s['reason']})" if s["reason"] else "") + f", cost {s['cost']:.3f}, spec "
                       + ("met" if s["meets_spec"] else "not met"))
    return out


def do_tune(args) -> int:
    from . import tuner
    from .score import parse_spec

    if args.joint == "all":
        joints = [0, 1, 2]
    elif args.joint in ("0", "1", "2"):
        joints = [int(args.joint)]
    else:
        raise ArmhilError(f"--joint must be 0, 1, 2 or all, got {args.joint!r}")
    payload = args.payload if args.payload is not None else float(config.robot()["mass"]["ee_mass_kg"])
    if not 0 <= payload <= 200:
        raise ArmhilError(f"--payload must be 0..200 kg, got {payload:g}")
    if args.trials < 1 or args.batch < 1:
        raise ArmhilError("--trials and --batch must be >= 1")
    if not 0 < abs(args.amplitude) <= 2 or not 0.1 <= args.window <= 30:
        raise ArmhilError("--amplitude must be 0 < |a| <= 2 rad and --window 0.1..30 s")
    if args.base:
        config.gains(args.base)      # a clear error now, not after the identification
    opt = tuner.TuneOptions(joints=joints, payload_kg=payload, spec=parse_spec(args.spec),
                            trials=args.trials, seed=args.seed, base=args.base,
                            start=tuner.parse_start(args.start) if args.start else None,
                            gc=args.gc, amplitude=args.amplitude, window_s=args.window,
                            batch=args.batch, workers=_workers(args), ray=args.ray)
    # identification (+ start), per joint the seed's step and the trials, the side by side;
    # a joint that goes back to the seed's gains there adds a run of the preset (2 trials)
    total = len(joints) * (2 + args.trials + (1 if args.start else 0)) + 4
    bar = Progress(total, "tune")

    def on_trial(what, r):
        if what == "compare" and bar.n >= bar.total:
            bar.grow(2)
        bar(what, r)
    opt.on_trial = on_trial
    try:
        report = tuner.tune(opt)
    finally:
        bar.close()
    if args.report:
        _write(args.report, json.dumps(report, indent=1) + "\n")
    if args.out:
        _write(args.out, tuner.preset_toml(report))
    ros = ros_path_for(args.out, args.ros)
    if ros:
        _write(ros, tuner.ros_yaml(report))
    print(f"armctl tune: payload {payload:g} kg, spec {report['spec']}, gc {report['gravity_comp']}, "
          f"{report['trials_per_joint']} trials per joint, seed {args.seed}")
    print("\n".join(summary(report)))
    print()
    print(tuner.markdown(report))
    acc = report["acceptance"]
    modes = ", ".join(_gc(m) for m in acc["gravity_comp"])
    bad = [c for c in report["side_by_side"]["verdict"]["cases"] if c["judged"] and not c["ok"]]
    print(f"\nversus {report['seed_preset']}, both run again side by side (one lockstep run each per gc "
          f"setting: the same spec gives the same result), {modes}, overshoot up to "
          f"{acc['overshoot_allowance_pct']:g} % counted as no worse: "
          + ("no worse on any metric, every joint" if not bad else "worse: " + "; ".join(
              f"joint {c['joint']} {_gc(c['gravity_comp'])} on {', '.join(c['worse_on'])}" for c in bad))
          + (f" (after {acc['reruns']} more run(s) of the preset, a joint turned down each time)"
             if acc["reruns"] else ""))
    wrote = [p for p in (args.out, ros, args.report) if p]
    if wrote:
        print("wrote " + ", ".join(str(p) for p in wrote))
    code = exit_code(report)
    kept = [e["joint"] for e in report["joints"] if e["kept_seed"]]
    print(f"exit {code}: " + {
        EXIT_IMPROVED: "new gains on every tuned joint, no worse than the seed, within the spec's bounds",
        EXIT_SPEC_NOT_MET: "new gains on every tuned joint, no worse than the seed, outside the spec's "
                           "bounds on some",
        EXIT_KEPT_SEED: f"the seed's gains kept on joint {', '.join(map(str, kept))} "
                        "(nothing at least as good found there)"}[code])
    return code


def do_sweep(args) -> int:
    from . import sweep

    grid = sweep.parse_sets(args.set)
    if args.gains:
        config.gains(args.gains)
    specs = sweep.specs_for(grid, gains=args.gains or "default", path=not args.no_path,
                            amplitude=args.amplitude, window_s=args.window, goals=args.goals)
    bar = Progress(len(specs), "sweep")
    try:
        from .runner import run_trials

        results = run_trials(specs, workers=_workers(args), ray=args.ray,
                             progress=lambda k, r: bar("trial", r))
    finally:
        bar.close()
    rows = sweep.rows_for(grid, results)
    out = Path(args.out)
    sweep.write_csv(out, grid, rows)
    js = Path(args.json) if args.json else out.with_suffix(".json")
    _write(js, json.dumps({"set": {k: v for k, v in grid}, "gains": args.gains or "default",
                           "runner": f"ray {args.ray}" if args.ray else "local pool",
                           "rows": rows, "trials": results}, indent=1) + "\n")
    wrote = [out, js]
    if not args.no_plot:
        png = Path(args.png) if args.png else out.with_suffix(".png")
        sweep.plot(png, grid, rows)
        wrote.append(png)
    if not args.no_rrd:
        rrd = Path(args.rrd) if args.rrd else out.with_suffix(".rrd")
        sweep.record(rrd, grid, rows)
        wrote.append(rrd)
    failed = [r for r in rows if r["status"] != "ok"]
    print(f"armctl sweep: {len(rows)} trials, {len(rows) - len(failed)} ok, {len(failed)} failed")
    for r in failed:
        print("  failed: " + ", ".join(f"{k}={r[k]}" for k, _ in grid) + f": {r['reason']}")
    print("wrote " + ", ".join(str(p) for p in wrote))
    return 0 if not failed else 1

