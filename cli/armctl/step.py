"""armctl step JOINT AMPLITUDE: a set-point step through the firmware, with
rise time (10-90 %), percent overshoot, settling time (2 %) and steady-state
error from the traced set point and measured position (seed Table 2)."""

from __future__ import annotations

import json

from .common import add_bus_options, finite_float, open_bus, positive_float, resolve_node


def add_subparser(subparsers):
    p = subparsers.add_parser("step", help="step one joint and report its response metrics",
                              description=__doc__,
                              epilog="examples:\n  armctl step 1 0.2\n  armctl step 0 -0.1 --duration 2 "
                              "--back --json\n\nexit codes: 0 measured, 1 refused or no answer, 2 bad input")
    p.add_argument("joint", type=int, choices=(0, 1, 2))
    p.add_argument("amplitude", type=finite_float,
                   help="rad, relative to the current set point, 0 < |a| <= 2")
    p.add_argument("--duration", type=positive_float, default=3.0, metavar="S",
                   help="simulated seconds to record after the step (default 3)")
    p.add_argument("--back", action="store_true", help="step back afterwards")
    p.add_argument("--json", action="store_true")
    add_bus_options(p)
    p.set_defaults(func=_do_step)


def fmt(v, unit, scale=1.0, digits=3):
    return "n/a (not within the window)" if v is None else f"{v * scale:.{digits}f} {unit}"


def _do_step(args) -> int:
    from armhil.stepresp import run_step

    node = resolve_node(args)
    with open_bus(args) as bus:
        r = run_step(bus, node, args.joint, args.amplitude, args.duration, timeout_s=args.timeout)
        if args.back:
            run_step(bus, node, args.joint, -args.amplitude, args.duration, seq=1,
                     timeout_s=args.timeout)
    d = r.as_dict()
    if args.json:
        print(json.dumps(d))
        return 0
    m = r.metrics
    print(f"joint {args.joint} step {args.amplitude:+.4f} rad:")
    print(f"  rise time (10-90 %)  {fmt(m.rise_time_s, 's')}")
    print(f"  overshoot            {m.overshoot_pct:.2f} %")
    print(f"  settling time (2 %)  {fmt(m.settling_time_s, 's')}")
    print(f"  steady-state error   {m.steady_state_error * 1000:.4f} mrad")
    print(f"  peak torque          {d['peak_torque_nm']:.1f} N*m")
    return 0
