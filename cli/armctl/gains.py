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


UNITS = {"p": "N*m/rad", "i": "N*m/(rad*s)", "d": "N*m*s/rad", "i_clamp": "N*m"}
FLAGS = {"p": "--kp", "i": "--ki", "d": "--kd", "i_clamp": "--i-clamp"}


def preset_names() -> list[str]:
    return sorted(p.stem for p in (config.CONFIG_DIR / "gains").glob("*.toml"))


def _limit_text(name: str) -> str:
    """'0..30000 N*m/rad' from the firmware's own parameter table (one place)."""
    from armhil.client import param_range

    lo, hi = param_range(name)
    return f"{lo:g}..{hi:g} {UNITS[name]}"


def add_subparser(subparsers):
    p = subparsers.add_parser("gains", help="read, set and load PID gains over CAN",
                              description=__doc__,
                              epilog="examples:\n  armctl gains get\n  armctl gains set 1 --kp 6000 "
                              "--ki 2000 --kd 1000\n  armctl gains load seed-unloaded\n  armctl gains "
                              "load-ros configs/ros/controller_settings.yaml\n  armctl gains list")
    sub = p.add_subparsers(dest="gains_cmd", metavar="ACTION", required=True)

    g = sub.add_parser("get", help="show the active gains of every joint",
                       epilog="example:\n  armctl gains get --json")
    g.add_argument("--json", action="store_true")
    add_bus_options(g)

    s = sub.add_parser("set", help="set gains of one joint (only those given)",
                       description="Set the PID gains of one joint; each is checked by the "
                       "firmware and read back.",
                       epilog="example:\n  armctl gains set 2 --kp 3000 --kd 800 --i-clamp 200\n\n"
                       "-i is the bus interface (as in python-can's tools); the integral gain is --ki.")
    s.add_argument("joint", type=int, choices=(0, 1, 2))
    for k in GAIN_NAMES:
        s.add_argument(FLAGS[k], dest=k, type=finite_float, metavar="V",
                       help=f"{k} gain, {_limit_text(k)}" if k != "i_clamp" else
                       f"integral clamp, {_limit_text(k)} and at most the effort limit "
                       "(0 switches the integral off, as in ros_control)")
    s.add_argument("--json", action="store_true")
    add_bus_options(s)

    names = preset_names()
    ld = sub.add_parser("load", help="load a preset from configs/gains",
                        description="Load a gain preset (configs/gains/NAME.toml, or a path).",
                        epilog="presets: " + ", ".join(names) + "\nexample:\n  armctl gains load seed-30kg")
    ld.add_argument("preset", help="one of: " + ", ".join(names) + " (or a .toml path)")
    ld.add_argument("--json", action="store_true")
    add_bus_options(ld)

    ls = sub.add_parser("list", help="list the presets in configs/gains with their gains",
                        epilog="example:\n  armctl gains list")
    ls.add_argument("--json", action="store_true")
    ls.set_defaults(uses_bus=False)

    lr = sub.add_parser("load-ros", help="load a ros_control controller_settings.yaml",
                        epilog="example:\n  armctl gains load-ros configs/ros/controller_settings.yaml")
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


def _apply(bus, node, joint: int, gains: dict[str, float], timeout_s: float) -> dict[str, float]:
    from armhil.client import set_param

    active = {}
    for k, v in gains.items():
        if v is None:
            continue
        r = set_param(bus, node, joint, k, v, seq=joint * 16 + GAIN_NAMES.index(k),
                      timeout_s=timeout_s)
        if r["result"] != "ok":
            raise RejectedError(f"joint {joint} {k}={v:g} rejected: {r['result']} "
                              f"(active {k} is {r['value']:g})")
        active[k] = r["value"]
    return active


def _read_all(bus, node, timeout_s: float) -> dict[int, dict[str, float]]:
    from armhil.client import get_param

    out = {}
    for j in range(3):
        out[j] = {}
        for k in GAIN_NAMES:
            r = get_param(bus, node, j, k, seq=100 + j * 4 + GAIN_NAMES.index(k),
                          timeout_s=timeout_s)
            if r["result"] != "ok":
                raise ArmhilError(f"reading joint {j} {k} failed: {r['result']}")
            out[j][k] = r["value"]
    return out


def _print(table: dict[int, dict[str, float]], as_json: bool, indent: str = ""):
    if as_json:
        print(json.dumps({str(j): g for j, g in table.items()}))
        return
    print(indent + f"{'joint':>5} " + " ".join(f"{k + ' [' + UNITS[k] + ']':>20}" for k in GAIN_NAMES))
    for j, g in sorted(table.items()):
        print(indent + f"{j:>5} " + " ".join(f"{g.get(k, float('nan')):>20.6g}" for k in GAIN_NAMES))


def _do_gains(args) -> int:
    if args.gains_cmd == "list":
        table = {n: config.gains(n) for n in preset_names()}
        if args.json:
            print(json.dumps(table))
            return 0
        for n, g in table.items():
            print(f"{n}:")
            _print({j: {k: float(g[k][j]) for k in GAIN_NAMES} for j in range(3)}, False, indent="  ")
        return 0
    node = resolve_node(args)
    with open_bus(args, streams=False) as bus:
        if args.gains_cmd == "get":
            _print(_read_all(bus, node, args.timeout), args.json)
            return 0
        if args.gains_cmd == "set":
            gains = {k: getattr(args, k) for k in GAIN_NAMES}
            if all(v is None for v in gains.values()):
                raise ArmhilError("nothing to set: give at least one of --kp --ki --kd --i-clamp")
            _apply(bus, node, args.joint, gains, args.timeout)
            _print({args.joint: _read_all(bus, node, args.timeout)[args.joint]}, args.json)
            return 0
        if args.gains_cmd == "load":
            preset = config.gains(args.preset)
            table = {j: {k: float(preset[k][j]) for k in GAIN_NAMES} for j in range(3)}
        else:
            table = ros_gains(args.yaml_file)
        # i_clamp last, so that it is checked against the new effort ceiling only
        _print({j: _apply(bus, node, j, g, args.timeout) for j, g in sorted(table.items())}, args.json)
    return 0
