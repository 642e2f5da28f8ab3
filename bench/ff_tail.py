"""What the feed-forward does to the 30 kg settling tail: smooth 0.5 rad
moves of each joint (the firmware's quintic, JOINT_TARGET MOVE) and the demo
path, with 30 kg, gravity compensation on, feed-forward off and on, for the
seed's Table 8 and the tuned 30 kg gains. Tail: settling time (2 % of the
move) counted from the end of the set point's move.

    make bench-ff
"""

from __future__ import annotations

import argparse
import json

from armtune import runner
from armtune.trial import demo_goals, joint_move, make_spec, path_move


def fmt(v, nd=3):
    return "n/a" if v is None else f"{v:.{nd}f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gains", nargs="+", default=["seed-30kg", "tuned-30kg"])
    ap.add_argument("--payload", type=float, default=30.0)
    ap.add_argument("--amplitude", type=float, default=0.5)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    goals = demo_goals()
    specs, keys = [], []
    for g in args.gains:
        for ff in (False, True):
            moves = [joint_move(j, args.amplitude, feedforward=ff, window_s=2.5) for j in range(3)]
            moves.append(path_move(goals, feedforward=ff))
            specs.append(make_spec(g, moves, payload_kg=args.payload, label=f"{g}, ff {'on' if ff else 'off'}"))
            keys.append((g, ff))
    results = runner.run_trials(specs)
    rows = []
    print(f"{'gains, feed-forward':26} joint  tracking_mrad  move_s  tail_s  settling_s  overshoot_%  sse_mrad")
    for (g, ff), r in zip(keys, results):
        for m in r["moves"][:3]:
            rows.append({"gains": g, "feedforward": ff, **{k: m.get(k) for k in (
                "joint", "tracking_mrad", "move_s", "tail_s", "settling_s", "overshoot_pct", "sse_mrad",
                "status", "reason")}})
            print(f"{r['label']:26} {m['joint']:5}  {fmt(m.get('tracking_mrad'), 4):>13}  {fmt(m.get('move_s')):>6}  "
                  f"{fmt(m.get('tail_s')):>6}  {fmt(m.get('settling_s')):>10}  {fmt(m.get('overshoot_pct'), 3):>11}  "
                  f"{fmt(m.get('sse_mrad'), 4):>8}" + ("" if m["status"] == "ok" else f"  {m['reason']}"))
        p = r["moves"][3]
        rows.append({"gains": g, "feedforward": ff, "path_error_mm": p.get("path_error_mm"),
                     "path_time_s": p.get("path_time_s"), "status": p["status"], "reason": p["reason"]})
        print(f"{r['label']:26} demo path: worst error {fmt(p.get('path_error_mm'))} mm, "
              f"time to reach (sum) {fmt(p.get('path_time_s'))} s" + ("" if p["status"] == "ok" else f"  {p['reason']}"))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
