"""armctl verify FILE.rrd...: is a recording whole (see armhil.recording)."""

from __future__ import annotations

from armproto import RejectedError

EXAMPLE = """examples:
  armctl verify .run/latest.rrd
  armctl verify build/demo.rrd

exit codes: 0 every recording is whole, 1 one is damaged or unclosed, 2 bad input"""


def add_subparser(subparsers):
    p = subparsers.add_parser("verify", help="check that recordings are whole (manifest + rerun rrd verify)",
                              description="Check each recording against the manifest its writer left "
                              "beside it (size, SHA-256 at close) and with `rerun rrd verify`.",
                              epilog=EXAMPLE)
    p.add_argument("files", nargs="+", metavar="FILE.rrd")
    p.set_defaults(func=_do_verify)


def _do_verify(args) -> int:
    from armhil.recording import check

    bad = 0
    for f in args.files:
        problems = check(f)
        if problems:
            bad += 1
            print(f"{f}: DAMAGED: " + "; ".join(problems))
        else:
            print(f"{f}: ok")
    if bad:
        raise RejectedError(f"{bad} of {len(args.files)} recording(s) damaged or unclosed")
    return 0
