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
    total = len(joints) * (1 + args.trials + (1 if args.start else 0)) + 4
    bar = Progress(total, "tune")
    opt.on_trial = bar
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
    g = report["gains"]
    print(f"armctl tune: payload {payload:g} kg, spec {report['spec']}, seed {args.seed}")
    for e in report["joints"]:
        j = e["joint"]
        print(f"  joint {j}: p {g['p'][j]:g}, i {g['i'][j]:g}, d {g['d'][j]:g}, i_clamp {g['i_clamp'][j]:g} "
              f"(J {e['inertia_kgm2']:g} kg*m^2, trial {e['best_trial']}, spec "
              f"{'met' if e['meets_spec'] else 'NOT met'})")
        if "start" in e:
            s = e["start"]
            print(f"    start p {s['p']:g}, i {s['i']:g}, d {s['d']:g}: {s['status']}"
                  + (f" ({s['reason']})" if s["reason"] else "") + f", cost {s['cost']:.3f}, spec "
                  + ("met" if s["meets_spec"] else "not met"))
    print()
    print(tuner.markdown(report))
    v = report["side_by_side"]["verdict"]
    print(f"\nversus {report['seed_preset']}: "
          + ("at least as good on every metric and faster settling, every joint and setting"
             if v["all_ok"] else "not better everywhere: " + "; ".join(
                 f"joint {c['joint']} gc {'on' if c['gravity_comp'] else 'off'}: worse on "
                 f"{', '.join(c['worse_on']) or '-'}" + ("" if c["better_settling"] else ", settling not shorter")
                 for c in v["cases"] if not c["ok"])))
    wrote = [p for p in (args.out, ros, args.report) if p]
    if wrote:
        print("wrote " + ", ".join(str(p) for p in wrote))
    return 0 if all(e["meets_spec"] for e in report["joints"]) else 1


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

