"""armctl status: the firmware's heartbeat (and the plant's) in words."""

from __future__ import annotations

import json

from .common import add_bus_options, open_bus, resolve_node

EXAMPLE = """examples:
  armctl status
  armctl status --json | jq .state

exit codes: 0 a heartbeat came, 1 none within --timeout, 2 bad input"""


def add_subparser(subparsers):
    p = subparsers.add_parser("status", help="show the firmware's state, fault and counters",
                              description="Read the firmware's heartbeat (FW_STATUS), its "
                              "counters by cause (FW_COUNTERS) and the plant's heartbeat "
                              "(PLANT_STATUS), and say what to do about a fault.",
                              epilog=EXAMPLE)
    p.add_argument("--json", action="store_true")
    add_bus_options(p)
    p.set_defaults(func=_do_status)


def _do_status(args) -> int:
    from armhil.client import no_answer, read_counters, read_plant_status, read_status
    from armhil.explain import fault_text, state_words, way_out

    node = resolve_node(args)
    with open_bus(args, streams=False) as bus:
        s = read_status(bus, node, args.timeout)
        counters = read_counters(bus, node, args.timeout) if s else None
        plant = read_plant_status(bus, node, args.timeout) if s else None
    if s is None:
        raise no_answer("status (no FW_STATUS heartbeat)", node, args.timeout)
    if counters:
        s.update(counters)   # full-width counters by cause replace the heartbeat's short ones
    if plant:
        s["plant"] = plant
    if args.json:
        print(json.dumps(s))
        return 0
    print(f"node {node}: {state_words(s['state'], s['fault'])}, {s['mode']}")
    if s["fault"] != "NONE":
        print(f"  fault {s['fault']}: {fault_text(s['fault'])}")
    if (w := way_out(s["state"])) is not None:
        print(f"  way out: {w}")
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
    if plant:
        print(f"  plant: {plant['mode']}, real-time factor {plant['rtf']:.3f}, late ticks "
              f"{plant['late']}, slips {plant['slips']}, oldest torque {plant['torque_age_max']} "
              f"tick(s), resends {plant['resends']}")
    return 0
