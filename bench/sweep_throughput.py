"""Trials per minute of armctl sweep's runners, side by side in one run: the
same 8 trials (each: a step of every joint, 3 s windows, and the demo path)
on 1 worker, on the local pool (as many workers as cores) and as Ray tasks
(--ray local, which includes starting Ray). Run it under the shared CPU lock:

    make bench-sweep
"""

from __future__ import annotations

import argparse
import json
import time

from armtune import runner, sweep
from armtune.trial import outcome


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--json", default=None)
    ap.add_argument("--no-ray", action="store_true", help="leave the Ray runner out")
    args = ap.parse_args(argv)
    grid = [("payload", [30.0 * k / max(1, args.trials - 1) for k in range(args.trials)])]
    specs = sweep.specs_for(grid, gains="seed-30kg")
    cores = runner.default_workers()
    rows, first = [], None
    runners = [("1 worker", {"workers": 1}), (f"local pool ({cores} workers)", {"workers": cores})]
    if not args.no_ray:
        runners.append((f"ray local ({cores} CPUs)", {"workers": cores, "ray": "local"}))
    for label, kw in runners:
        t0 = time.monotonic()
        try:
            results = runner.run_trials(specs, **kw)
        except Exception as e:          # a runner that cannot run (Ray missing) has a row saying why
            rows.append({"runner": label, "trials": len(specs), "ok": 0, "wall_s": None,
                         "trials_per_min": None, "same_results": None,
                         "error": f"{type(e).__name__}: {e}"})
            print(f"{label:28} failed: {e}", flush=True)
            continue
        wall = time.monotonic() - t0
        same = first is None or [outcome(r) for r in results] == first
        first = first or [outcome(r) for r in results]
        ok = sum(r["status"] == "ok" for r in results)
        rows.append({"runner": label, "trials": len(specs), "ok": ok, "wall_s": round(wall, 2),
                     "trials_per_min": round(60 * len(specs) / wall, 2), "same_results": same})
        print(f"{label:28} {len(specs)} trials ({ok} ok) in {wall:6.1f} s: "
              f"{60 * len(specs) / wall:6.2f} trials/min; results identical to the first: {same}", flush=True)
        if args.json:                   # after every runner: a later one that hangs loses only its row
            with open(args.json, "w") as f:
                json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
