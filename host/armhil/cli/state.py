"""armctl enable|disable|estop|clear: the firmware's state machine."""

from __future__ import annotations

import json

from .common import add_bus_options, open_bus, resolve_node

HELP = {
    "enable": "IDLE -> ENABLED: hold the current pose, accept motion",
    "disable": "ENABLED -> IDLE: zero torque, brake",
    "clear": "FAULT/ESTOP -> IDLE: clear a latched fault",
    "estop": "emergency stop: zero torque and brake in the next control tick",
}


def add_subparser(subparsers):
    for name, text in HELP.items():
        p = subparsers.add_parser(name, help=text, description=text)
        p.add_argument("--json", action="store_true")
        add_bus_options(p)
        p.set_defaults(func=_do_state, state_cmd=name)


def _do_state(args) -> int:
    from ..client import read_status, send_command, send_estop

    node = resolve_node(args)
    with open_bus(args) as bus:
        if args.state_cmd == "estop":
            send_estop(bus, node)
            s = read_status(bus, node, 1.0)
            res = {"result": "sent", "state": s["state"] if s else "unknown"}
        else:
            res = send_command(bus, node, "clear" if args.state_cmd == "clear" else args.state_cmd)
    if args.json:
        print(json.dumps(res))
    else:
        print(f"{args.state_cmd}: {res['result']}, state {res['state']}")
    return 0 if res["result"] in ("ok", "sent") else 1
