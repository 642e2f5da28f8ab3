"""armctl goal X Y Z: send a Cartesian goal and report what happened."""

from __future__ import annotations

import json
import os
import time

from .common import add_bus_options, finite_float, open_bus, resolve_node


def add_subparser(subparsers):
    p = subparsers.add_parser("goal", help="send a Cartesian goal (metres, base frame)",
                              description="Send a Cartesian end-effector goal and print "
                              "whether the firmware accepted it, rejected it (and why) or "
                              "reached it (and the final error).")
    p.add_argument("x", type=finite_float, help="m")
    p.add_argument("y", type=finite_float, help="m")
    p.add_argument("z", type=finite_float, help="m")
    p.add_argument("--wait", action="store_true", help="wait until the goal is reached or aborted")
    p.add_argument("--branch", choices=["nearest", "a", "b"], default="nearest",
                   help="IK branch: nearest to the current pose, elbow A (q2<=0) or B (q2>=0)")
    p.add_argument("--line", action="store_true",
                   help="move along a straight Cartesian line (IK every tick)")
    p.add_argument("--move-time", type=finite_float, default=0.0, metavar="S",
                   help="move duration in s, 0..6.3 (default 0: from the speed limit)")
    p.add_argument("--timeout", type=finite_float, default=15.0, metavar="S",
                   help="give up after S seconds of wall time (default 15)")
    p.add_argument("--json", action="store_true", help="print the final event as JSON")
    add_bus_options(p)
    p.set_defaults(func=_do_goal)


def _do_goal(args) -> int:
    from ..client import send_goal

    node = resolve_node(args)
    goal_id = (os.getpid() + int(time.time() * 1000)) & 0xFF
    xyz = (args.x, args.y, args.z)

    def show(ev):
        if args.json:
            return
        if ev.status == "accepted":
            print(f"goal {goal_id} accepted: ({args.x:.4f}, {args.y:.4f}, {args.z:.4f}) m")
        elif ev.status == "rejected":
            print(f"goal {goal_id} rejected: {ev.reason}")
        elif ev.status == "reached":
            print(f"goal {goal_id} reached: error {ev.error_mm:.2f} mm after {ev.elapsed_s:.3f} s")
        else:
            print(f"goal {goal_id} aborted: {ev.reason or 'superseded'}, error {ev.error_mm:.2f} mm")

    with open_bus(args) as bus:
        w = send_goal(bus, node, xyz, goal_id=goal_id, branch=args.branch,
                      move_time_s=args.move_time, line=args.line, wait=args.wait,
                      timeout_s=args.timeout,
                      on_event=show)
    last = w.events[-1] if w.events else None
    if args.json:
        print(json.dumps({"goal": list(xyz), "goal_id": goal_id,
                          "status": last.status if last else "no_answer",
                          "reason": last.reason if last else None,
                          "error_mm": last.error_mm if last else None,
                          "time_s": last.elapsed_s if last else None}))
    if last is None:
        print(f"armctl goal: no answer from node {node} within {args.timeout:g} s "
              "(is the firmware running on this bus?)")
        return 1
    if args.wait and last.status == "accepted":
        print(f"armctl goal: goal {goal_id} not finished within {args.timeout:g} s")
        return 1
    return 0 if last.status in ("accepted", "reached") else 1
