"""armctl status: the firmware's heartbeat in words."""

from __future__ import annotations

import json

from .common import add_bus_options, finite_float, open_bus, resolve_node


def add_subparser(subparsers):
    p = subparsers.add_parser("status", help="show the firmware's state and counters")
    p.add_argument("--timeout", type=finite_float, default=1.0, metavar="S",
                   help="wait this long for a heartbeat (default 1 s)")
    p.add_argument("--json", action="store_true")
    add_bus_options(p)
    p.set_defaults(func=_do_status)


def _do_status(args) -> int:
    from ..client import read_status

    node = resolve_node(args)
    with open_bus(args) as bus:
        s = read_status(bus, node, args.timeout)
    if s is None:
        print(f"armctl status: no heartbeat from node {node} within {args.timeout:g} s")
        return 1
    if args.json:
        print(json.dumps(s))
    else:
        print(f"node {node}: {s['state']} ({s['mode']}), fault {s['fault']}")
        print(f"  frames received {s['frames_rx']}, rejected {s['frames_rejected']}, "
              f"encoder frames lost {s['encoder_lost']}, deadline misses {s['deadline_misses']}")
    return 0
