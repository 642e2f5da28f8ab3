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
    from ..client import read_counters, read_status

    node = resolve_node(args)
    with open_bus(args) as bus:
        s = read_status(bus, node, args.timeout)
        counters = read_counters(bus, node, max(args.timeout, 0.5)) if s else None
    if s is None:
        print(f"armctl status: no heartbeat from node {node} within {args.timeout:g} s")
        return 1
    if counters:
        s.update(counters)   # full-width counters by cause replace the heartbeat's short ones
    if args.json:
        print(json.dumps(s))
        return 0
    print(f"node {node}: {s['state']} ({s['mode']}), fault {s['fault']}")
    print(f"  frames received {s['frames_rx']}, rejected {s['frames_rejected']}")
    if counters:
        print("  rejected by cause: "
              f"wrong length {s['bad_length']}, unknown id {s['unknown_id']}, "
              f"bad format (extended/RTR/FD/error) {s['bad_format']}, bad value {s['bad_value']}, "
              f"not allowed in this state {s['wrong_state']}, "
              f"repeated/stale/out of order {s['bad_sequence']}")
    print(f"  encoder frames lost {s['encoder_lost']}, deadline misses {s['deadline_misses']}"
          + (f", faults raised {s['faults']}" if counters else ""))
    if counters:
        print(f"  frames not sent: outbox full {s['outbox_overflow']}, "
              f"send errors {s['send_errors']}")
    return 0
