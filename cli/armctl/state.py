"""armctl enable|disable|estop|clear: the firmware's state machine."""

from __future__ import annotations

import json

from armproto import RejectedError

from .common import add_bus_options, open_bus, resolve_node

HELP = {
    "enable": "IDLE -> ENABLED: hold the current pose, accept motion",
    "disable": "ENABLED -> IDLE: zero torque, brake",
    "clear": "FAULT/ESTOP -> IDLE: clear a latched fault or e-stop (then enable)",
    "estop": "emergency stop: zero torque and brake in the next control tick; "
             "reports the state from the firmware's acknowledgement",
}


def add_subparser(subparsers):
    for name, text in HELP.items():
        p = subparsers.add_parser(name, help=text, description=text,
                                  epilog=f"example:\n  armctl {name}\n\nexit codes: 0 done, 1 "
                                  "refused in this state or no acknowledgement, 2 bad input")
        p.add_argument("--json", action="store_true")
        add_bus_options(p)
        p.set_defaults(func=_do_state, state_cmd=name)


def _do_state(args) -> int:
    from armhil.client import read_status, send_command, send_estop
    from armhil.explain import not_enabled, state_words, way_out

    node = resolve_node(args)
    with open_bus(args, streams=False) as bus:
        if args.state_cmd == "estop":
            res = send_estop(bus, node, args.timeout)
        else:
            res = send_command(bus, node, args.state_cmd, timeout_s=args.timeout)
        fault = None
        if res["state"] == "FAULT":
            s = read_status(bus, node, args.timeout)
            fault = s["fault"] if s else None
    if args.json:
        print(json.dumps({**res, "fault": fault}))
    elif res["result"] == "ok":
        print(f"{args.state_cmd}: ok, state {state_words(res['state'], fault)}")
    if res["result"] == "ok":
        return 0
    if res["result"] == "wrong_state":
        if args.state_cmd == "enable":
            why = not_enabled(res["state"], fault)
        else:
            why = f"the firmware is {state_words(res['state'], fault)}"
            if (w := way_out(res["state"])) is not None:
                why += f"; way out: {w}"
        raise RejectedError(f"{args.state_cmd} refused: {why}")
    raise RejectedError(f"{args.state_cmd} refused: {res['result']}")
