"""armctl: the host tool. `armctl --help` lists the subcommands."""

from __future__ import annotations

import sys
import traceback

from .. import ArmhilError, __version__
from .common import Parser

SUBCOMMANDS = ("goal", "status", "state", "gains", "step", "kin", "busload", "monitor", "trace",
               "log", "replay")


def build_parser() -> Parser:
    import importlib

    parser = Parser(prog="armctl", description="Drive the armhil firmware over CAN.")
    parser.add_argument("--version", action="version", version=f"armctl {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"armhil.cli.{name}").add_subparser(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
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
