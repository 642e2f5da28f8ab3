"""armctl: the host tool. `armctl --help` lists the subcommands; each
subcommand's --help shows an example. Exit codes: 0 done, 1 the firmware said
no (or did not answer in time), 2 bad input or set-up."""

from __future__ import annotations

import signal
import sys
import traceback

from armproto import ArmhilError

from armhil import __version__
from .common import Parser, join_stack_namespace

SUBCOMMANDS = ("run", "demo", "goal", "status", "monitor", "state", "gains", "param", "step", "kin",
               "busload", "trace", "log", "replay", "verify", "scenario", "explore", "diff", "tune",
               "sweep")

EPILOG = """examples:
  armctl run                          firmware + plant, every event printed (make run)
  armctl goal 1.2 0.5 1.4 --wait      move the tip there and report the error
  armctl status                       state, fault and counters
  armctl gains set 1 --kp 6000 --kd 1000
  armctl clear && armctl enable       out of FAULT or ESTOP
  armctl scenario run scenarios/*.toml   the scenario suite against the firmware
  armctl explore --seconds 120        search for fault schedules that break an invariant
  armctl diff A.log B.log             what changed between two runs

Where the bus lives in a private network namespace (no vcan0), armctl joins
the running `make run` stack's namespace by itself (--run NAME picks one).
Bus options (-i, -c, --node, --run, --timeout) go before or after the subcommand.
exit codes: 0 done, 1 the firmware said no or did not answer, 2 bad input"""


def build_parser() -> Parser:
    import importlib

    parser = Parser(prog="armctl", description="Drive the armhil firmware over CAN.", epilog=EPILOG)
    parser.add_argument("--version", action="version", version=f"armctl {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"armctl.{name}").add_subparser(sub)
    return parser


#: Bus options (armctl.common.add_bus_options) and whether each takes a value:
#: given before the subcommand (`armctl --run NAME status`, as most CLIs
#: allow), they are moved to the end, where the subcommand's parser reads them.
BUS_OPTIONS = {"-i": True, "--interface": True, "-c": True, "--channel": True, "--node": True,
               "--run": True, "--timeout": True, "--allow-real-network": False}


def bus_options_last(argv: list[str]) -> list[str]:
    """argv with the bus options that come before the subcommand moved to its end."""
    moved, rest, k = [], [], 0
    while k < len(argv):
        a = argv[k]
        name = a.split("=", 1)[0]
        if a in SUBCOMMANDS:
            return rest + argv[k:] + moved
        if name in BUS_OPTIONS:
            takes = BUS_OPTIONS[name] and "=" not in a
            moved += argv[k:k + 1 + takes]
            k += 1 + takes
            continue
        rest.append(a)
        k += 1
    return argv


def main(argv=None) -> int:
    if argv is None:
        # As a command: a closed pipe (`armctl status | head -1`) ends armctl
        # quietly, as it ends any Unix tool, instead of with a BrokenPipeError
        # traceback. (Not when called as a function: the caller's process.)
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    argv = bus_options_last(list(sys.argv[1:] if argv is None else argv))
    try:
        parser = build_parser()       # its help texts read limits from the firmware core's build
    except ArmhilError as e:
        print(f"armctl: error: {e}", file=sys.stderr)
        return e.exit_code
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        uses_bus = getattr(args, "uses_bus", False)
        if callable(uses_bus):
            uses_bus = uses_bus(args)
        if uses_bus:
            join_stack_namespace(args, argv)
        return int(args.func(args) or 0)
    except ArmhilError as e:
        if args.debug:
            traceback.print_exc()
        print(f"armctl {args.command}: error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
