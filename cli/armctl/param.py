"""armctl param list|get|set: every tunable parameter of the firmware over
CAN (PARAM_GET/PARAM_SET), with the firmware's own ranges. `armctl gains` is
the short way for the PID gains."""

from __future__ import annotations

import json

from armproto import ArmhilError, RejectedError

from .common import add_bus_options, finite_float, open_bus, resolve_node

EXAMPLE = """examples:
  armctl param list
  armctl param get gravity_comp
  armctl param set effort_limit 1500 --joint 1
  armctl param set payload_kg 30

exit codes: 0 done, 1 the firmware refused or did not answer, 2 bad input"""


def add_subparser(subparsers):
    from armhil.client import PARAMS

    p = subparsers.add_parser("param", help="read and set any firmware parameter over CAN",
                              description=__doc__, epilog=EXAMPLE)
    sub = p.add_subparsers(dest="param_cmd", metavar="ACTION", required=True)
    ls = sub.add_parser("list", help="the parameters, their units and ranges (no bus needed)",
                        epilog="example:\n  armctl param list")
    ls.add_argument("--json", action="store_true")
    ls.set_defaults(uses_bus=False)
    g = sub.add_parser("get", help="read one parameter (every joint for a per-joint one)",
                       epilog="example:\n  armctl param get d_filter_hz")
    g.add_argument("name", choices=sorted(PARAMS), metavar="NAME", help="see `armctl param list`")
    g.add_argument("--joint", type=int, choices=(0, 1, 2), help="only this joint")
    g.add_argument("--json", action="store_true")
    add_bus_options(g)
    s = sub.add_parser("set", help="set one parameter; the firmware checks and reads it back",
                       epilog="example:\n  armctl param set max_speed 1.0")
    s.add_argument("name", choices=sorted(PARAMS), metavar="NAME", help="see `armctl param list`")
    s.add_argument("value", type=finite_float, help="in the parameter's unit (`armctl param list`)")
    s.add_argument("--joint", type=int, choices=(0, 1, 2),
                   help="the joint of a per-joint parameter (default: all three)")
    s.add_argument("--json", action="store_true")
    add_bus_options(s)
    p.set_defaults(func=_do_param)


def _joints(name: str, joint: int | None) -> list[int]:
    from armhil import fwcore

    if not fwcore.param_limits()[name].per_joint:
        if joint not in (None, 0):
            raise ArmhilError(f"{name} is one value for the whole arm: leave out --joint")
        return [0]
    return [joint] if joint is not None else [0, 1, 2]


#: Parameters whose limit is another parameter in force: (the other, which
#: way). No parameter moves another (fw/params.h), so the way out is to
#: change that one first.
_BOUND_BY = {"effort_limit": ("i_clamp", "below"), "i_clamp": ("effort_limit", "above")}


def _why(bus, node: int, joint: int, args, info) -> str:
    """Where a refused value breaks a limit set by another parameter: which,
    its value in force, and what to do."""
    from armhil.client import get_param

    other = _BOUND_BY.get(args.name)
    if other is None:
        return ""
    name, side = other
    try:
        v = get_param(bus, node, joint, name, seq=60 + joint, timeout_s=args.timeout)["value"]
    except ArmhilError:
        return ""
    if (side == "below" and args.value < v) or (side == "above" and args.value > v):
        unit = info[name].unit
        return (f": {side} joint {joint}'s {name} in force ({v:g} {unit}); change {name} first "
                f"(armctl param set {name} {args.value:g} --joint {joint})")
    return ""


def _do_param(args) -> int:
    from armhil import fwcore
    from armhil.client import get_param, param_value_q16, set_param

    info = fwcore.param_limits()
    if args.param_cmd == "list":
        if args.json:
            print(json.dumps({n: {"unit": i.unit, "per_joint": i.per_joint, "min": i.min,
                                  "max": i.max, "note": i.note} for n, i in info.items()}))
            return 0
        print(f"{'name':<18} {'per joint':<9} {'range':<18} {'unit':<12} also")
        for name, i in info.items():
            print(f"{name:<18} {'yes' if i.per_joint else 'no':<9} {f'{i.min:.4g}..{i.max:.4g}':<18} "
                  f"{i.unit:<12} {i.note}".rstrip())
        return 0
    node = resolve_node(args)
    joints = _joints(args.name, args.joint)
    if args.param_cmd == "set":
        param_value_q16(args.name, args.value)      # refuse what the firmware would: exit 2
    out = {}
    with open_bus(args, streams=False) as bus:
        for j in joints:
            if args.param_cmd == "set":
                r = set_param(bus, node, j, args.name, args.value, seq=40 + j, timeout_s=args.timeout)
                if r["result"] != "ok":
                    raise RejectedError(f"{args.name}={args.value:g} (joint {j}) refused: "
                                        f"{r['result']} (active value {r['value']:g})"
                                        + _why(bus, node, j, args, info))
            else:
                r = get_param(bus, node, j, args.name, seq=50 + j, timeout_s=args.timeout)
                if r["result"] != "ok":
                    raise RejectedError(f"reading {args.name} (joint {j}) refused: {r['result']}")
            out[j] = r["value"]
    unit = info[args.name].unit
    if args.json:
        print(json.dumps({"name": args.name, "unit": unit,
                          "values": {str(j): v for j, v in out.items()}}))
    else:
        for j, v in out.items():
            where = f"joint {j} " if info[args.name].per_joint else ""
            print(f"{where}{args.name} = {v:g} {unit}")
    return 0
