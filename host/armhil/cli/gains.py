"""armctl gains get|set|load|load-ros: PID gains over CAN.

Gains have ros_control's units and meaning (control_toolbox::Pid as used by
effort_controllers/JointPositionController): p N*m/rad, i N*m/(rad*s),
d N*m*s/rad, i_clamp N*m (0 disables the integral, as in ros_control).
"""

from __future__ import annotations

import json
import re

from armproto import ArmhilError, RejectedError, config
from .common import add_bus_options, finite_float, open_bus, resolve_node

GAIN_NAMES = ("p", "i", "d", "i_clamp")


def add_subparser(subparsers):
    p = subparsers.add_parser("gains", help="read, set and load PID gains over CAN",
                              description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="gains_cmd", metavar="ACTION", required=True)

    g = sub.add_parser("get", help="show the active gains of every joint")
    g.add_argument("--json", action="store_true")
    add_bus_options(g)

    s = sub.add_parser("set", help="set gains of one joint (only those given)")
    s.add_argument("joint", type=int, choices=(0, 1, 2))
    s.add_argument("--p", type=finite_float)
    s.add_argument("--i", type=finite_float)
    s.add_argument("--d", type=finite_float)
    s.add_argument("--i-clamp", dest="i_clamp", type=finite_float)
    s.add_argument("--json", action="store_true")
    add_bus_options(s)

    ld = sub.add_parser("load", help="load a preset from configs/gains (e.g. seed-unloaded)")
    ld.add_argument("preset")
    ld.add_argument("--json", action="store_true")
    add_bus_options(ld)

    lr = sub.add_parser("load-ros", help="load a ros_control controller_settings.yaml")
    lr.add_argument("yaml_file")
    lr.add_argument("--json", action="store_true")
    add_bus_options(lr)
    p.set_defaults(func=_do_gains)


def ros_gains(path: str) -> dict[int, dict[str, float]]:
    """Gains per joint from a ros_control YAML (the seed's controller_settings.yaml
    layout): every `*_position_controller` with `joint: joint_N` and `pid: {p, i, d,
    i_clamp}`. A missing i_clamp is 0, as in ros_control (so the integral is off);
    i_clamp_min/i_clamp_max give i_clamp = max(|min|, |max|)."""
    import yaml

    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
    except OSError as e:
        raise ArmhilError(f"cannot read {path}: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise ArmhilError(f"{path}: not valid YAML: {e}") from None
    found: dict[int, dict[str, float]] = {}

    def walk(node):
        if not isinstance(node, dict):
            return
        if isinstance(node.get("pid"), dict) and "joint" in node:
            m = re.search(r"(\d+)$", str(node["joint"]))
            if not m or int(m.group(1)) not in (0, 1, 2):
                raise ArmhilError(f"{path}: joint {node['joint']!r} is not joint_0..joint_2")
            pid = node["pid"]
            gains = {}
            for k in ("p", "i", "d"):
                v = pid.get(k, 0.0)
                if not isinstance(v, (int, float)):
                    raise ArmhilError(f"{path}: {node['joint']}: pid {k} is not a number: {v!r}")
                gains[k] = float(v)
            clamp = pid.get("i_clamp")
            if clamp is None and ("i_clamp_max" in pid or "i_clamp_min" in pid):
                clamp = max(abs(float(pid.get("i_clamp_max", 0))), abs(float(pid.get("i_clamp_min", 0))))
            gains["i_clamp"] = abs(float(clamp or 0.0))
            found[int(m.group(1))] = gains
        for v in node.values():
            walk(v)

    walk(doc)
    if not found:
        raise ArmhilError(f"{path}: no position controller with `joint:` and `pid:` found")
    return found


def _apply(bus, node, joint: int, gains: dict[str, float]) -> dict[str, float]:
    from ..client import set_param

    active = {}
    for k, v in gains.items():
        if v is None:
            continue
        r = set_param(bus, node, joint, k, v, seq=joint * 16 + GAIN_NAMES.index(k))
        if r["result"] != "ok":
            raise RejectedError(f"joint {joint} {k}={v:g} rejected: {r['result']} "
                              f"(active {k} is {r['value']:g})")
        active[k] = r["value"]
    return active


def _read_all(bus, node) -> dict[int, dict[str, float]]:
    from ..client import get_param

    out = {}
    for j in range(3):
        out[j] = {}
        for k in GAIN_NAMES:
            r = get_param(bus, node, j, k, seq=100 + j * 4 + GAIN_NAMES.index(k))
            if r["result"] != "ok":
                raise ArmhilError(f"reading joint {j} {k} failed: {r['result']}")
            out[j][k] = r["value"]
    return out


def _print(table: dict[int, dict[str, float]], as_json: bool):
    if as_json:
        print(json.dumps({str(j): g for j, g in table.items()}))
        return
    print(f"{'joint':>5} {'p':>10} {'i':>10} {'d':>10} {'i_clamp':>10}")
    for j, g in sorted(table.items()):
        print(f"{j:>5} " + " ".join(f"{g.get(k, float('nan')):>10.4g}" for k in GAIN_NAMES))


def _do_gains(args) -> int:
    node = resolve_node(args)
    with open_bus(args) as bus:
        if args.gains_cmd == "get":
            _print(_read_all(bus, node), args.json)
            return 0
        if args.gains_cmd == "set":
            gains = {k: getattr(args, k) for k in GAIN_NAMES}
            if all(v is None for v in gains.values()):
                raise ArmhilError("nothing to set: give at least one of --p --i --d --i-clamp")
            _apply(bus, node, args.joint, gains)
            _print({args.joint: _read_all(bus, node)[args.joint]}, args.json)
            return 0
        if args.gains_cmd == "load":
            preset = config.gains(args.preset)
            table = {j: {k: float(preset[k][j]) for k in GAIN_NAMES} for j in range(3)}
        else:
            table = ros_gains(args.yaml_file)
        # i_clamp last, so that it is checked against the new effort ceiling only
        _print({j: _apply(bus, node, j, g) for j, g in sorted(table.items())}, args.json)
    return 0
