"""armctl kin: the firmware core's kinematics (build/libfwcore.so), offline.

    armctl kin fk Q0 Q1 Q2            end-effector position (m) of joint angles (rad)
    armctl kin ik X Y Z               the IK solutions within the joint limits
    armctl kin ws X Y Z               workspace check and the failed constraint
    armctl kin jac Q0 Q1 Q2 --qdot A B C   Jacobian and xdot = J qdot

Every number is computed by the C core through armhil.fwcore, never by a
Python re-implementation. Exit codes: 0 ok, 1 unreachable (ik, ws), 2 bad input.
"""

from __future__ import annotations

import json
import sys

from armproto import ArmhilError

from .common import finite_float


EXAMPLES = {"fk": "armctl kin fk 0 0.6 -1.2", "ik": "armctl kin ik 1.2 0.5 1.4 --json",
            "ws": "armctl kin ws 0 -2 1", "jac": "armctl kin jac 0 0.6 -1.2 --qdot 0.1 0 0"}


def _leaf(sub, name: str, help_: str, names: tuple[str, str, str], unit: str):
    p = sub.add_parser(name, help=help_, description=help_,
                       epilog=f"example:\n  {EXAMPLES[name]}\n\nexit codes: 0 ok, 1 unreachable, 2 bad input")
    for n in names:
        p.add_argument(n, type=finite_float, help=unit)
    p.add_argument("--links", nargs=3, type=finite_float, metavar=("L0", "L1", "L2"),
                   help="link lengths in m (default: configs/robot.toml)")
    p.add_argument("--json", action="store_true", help="print JSON")
    return p


def add_subparser(subparsers):
    p = subparsers.add_parser("kin", help="kinematics of the firmware core (offline)",
                              description="Evaluate the firmware core's fixed-point "
                              "kinematics (build/libfwcore.so) for the configured arm.",
                              epilog="examples:\n  " + "\n  ".join(EXAMPLES.values()))
    sub = p.add_subparsers(dest="kin_command", metavar="{fk,ik,ws,jac}", required=True)
    _leaf(sub, "fk", "forward kinematics: EE position of joint angles",
          ("Q0", "Q1", "Q2"), "rad")
    ik = _leaf(sub, "ik", "inverse kinematics: all solutions within the joint limits",
               ("X", "Y", "Z"), "m")
    ik.add_argument("--q0-hint", type=finite_float, default=0.0, metavar="RAD",
                    help="q0 to keep on the z axis, where it is free (default 0)")
    _leaf(sub, "ws", "workspace check: reachable, or which constraint fails",
          ("X", "Y", "Z"), "m")
    jac = _leaf(sub, "jac", "Jacobian dp/dq and xdot = J qdot", ("Q0", "Q1", "Q2"), "rad")
    jac.add_argument("--qdot", nargs=3, type=finite_float, metavar=("A", "B", "C"),
                     default=[0.0, 0.0, 0.0], help="joint rates in rad/s (default 0 0 0)")
    p.set_defaults(func=_do_kin)


def _fmt(v: float) -> str:
    return f"{v:+.6f}"


def _do_kin(args) -> int:
    from armhil import fwcore

    try:
        robot = fwcore.Robot.from_config(links=args.links)
        robot.cfg()  # validates the model in the core
        return _COMMANDS[args.kin_command](args, robot, fwcore)
    except ValueError as e:  # out of the core's range, unsupported model
        raise ArmhilError(str(e)) from None


def _fk(args, robot, fw) -> int:
    p = fw.fk((args.Q0, args.Q1, args.Q2), robot)
    if args.json:
        print(json.dumps({"p": list(p)}))
    else:
        for n, v in zip("xyz", p):
            print(f"{n}  {_fmt(v)} m")
    return 0


def _ik(args, robot, fw) -> int:
    res = fw.ik((args.X, args.Y, args.Z), robot, q0_hint=args.q0_hint)
    valid = res.valid
    if args.json:
        print(json.dumps({"reachable": res.reachable, "solutions": [list(q) for q in valid]}))
    else:
        labels = ("elbow A", "elbow B", "elbow A, q0+pi", "elbow B, q0+pi")
        print(f"{'solution':<16}{'q0/rad':>11}{'q1/rad':>11}{'q2/rad':>11}  limits")
        for lab, q, ok in zip(labels, res.solutions, res.within_limits):
            print(f"{lab:<16}" + "".join(f"{_fmt(v):>11}" for v in q) + ("  ok" if ok else "  outside"))
    if not res.reachable:
        print(f"armctl kin ik: unreachable: {res.reason.name.lower()}", file=sys.stderr)
        return 1
    return 0


def _ws(args, robot, fw) -> int:
    r = fw.workspace((args.X, args.Y, args.Z), robot)
    reason = None if r == fw.Reason.OK else r.name.lower()
    if args.json:
        print(json.dumps({"reachable": reason is None, "reason": reason}))
    else:
        print("reachable" if reason is None else f"unreachable: {reason}")
    return 0 if reason is None else 1


def _jac(args, robot, fw) -> int:
    q = (args.Q0, args.Q1, args.Q2)
    J = fw.jacobian(q, robot)
    xd = fw.xdot(q, args.qdot, robot)
    if args.json:
        print(json.dumps({"J": J, "xdot": list(xd)}))
    else:
        print(f"{'J (m/rad)':<10}{'dq0':>11}{'dq1':>11}{'dq2':>11}   xdot (m/s)")
        for n, row, v in zip("xyz", J, xd):
            print(f"{n:<10}" + "".join(f"{_fmt(x):>11}" for x in row) + f"   {_fmt(v)}")
        m = fw.manipulability(q, robot)
        print(f"det J {m['det_j']:+.6f} m^3, distance from singularity "
              f"{m['measure']:.4f} (|sin q2| {m['elbow_sin']:.4f}, r {m['axis_dist']:.4f} m)")
    return 0


_COMMANDS = {"fk": _fk, "ik": _ik, "ws": _ws, "jac": _jac}


def main(argv=None) -> int:
    """Stand-alone entry (python -m armctl.kin ...), same as armctl kin."""
    from .common import Parser

    parser = Parser(prog="armctl")
    add_subparser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ArmhilError as e:
        print(f"armctl kin: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
