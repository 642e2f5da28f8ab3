"""Shared CLI pieces: one-line errors, number parsing, bus options, and
joining the running stack's private network namespace by itself."""

from __future__ import annotations

import argparse
import math
import os
import re
import sys

from armproto import ROOT, ArmhilError, RejectedError

#: What a negative number looks like on a command line: -1, -.5, -1e-3, -inf,
#: -nan. argparse's own pattern misses the last three and takes them for
#: options ("goal -inf 0 0": "unrecognized arguments").
_NEGATIVE = re.compile(r"^-(\d+\.?\d*([eE][-+]?\d+)?|\.\d+([eE][-+]?\d+)?|inf(inity)?|nan)$",
                       re.IGNORECASE)


class Parser(argparse.ArgumentParser):
    """argparse that reports a bad argument as one line and exit code 2,
    reads every negative number as a number, and never guesses an option
    from its prefix (`--i` is not `--interface`)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE

    def _parse_optional(self, arg_string):
        # "-inf" would otherwise be read as "-i nf" (short options take
        # attached values); no option of armctl looks like a number.
        if _NEGATIVE.match(arg_string) and arg_string not in self._option_string_actions:
            return None
        return super()._parse_optional(arg_string)

    def error(self, message: str):
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return v


def positive_float(text: str) -> float:
    v = finite_float(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return v


INTERFACES = ("auto", "socketcan", "udp_multicast", "virtual")


def interface_name(text: str) -> str:
    if text not in INTERFACES:
        hint = ""
        try:
            float(text)
            hint = " (-i is the bus interface, as in python-can's tools; the integral gain is --ki)"
        except ValueError:
            pass
        raise argparse.ArgumentTypeError(f"unsupported interface {text!r}: use "
                                         f"{', '.join(INTERFACES[:3])}{hint}")
    return text


def node_id(text: str) -> int:
    from armproto.dbc import NODE_MASK

    try:
        v = int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"node id must be an integer 0..{NODE_MASK}: {text!r}") from None
    if not 0 <= v <= NODE_MASK:
        raise argparse.ArgumentTypeError(f"node id must be 0..{NODE_MASK}, got {v}")
    return v


def add_bus_options(p: argparse.ArgumentParser, timeout: bool = True):
    """-i/--interface and -c/--channel as in python-can's own tools, the node,
    the named stack to join, and how long to wait for the firmware."""
    from armhil.client import ANSWER_TIMEOUT_S

    g = p.add_argument_group("bus")
    g.add_argument("-i", "--interface", type=interface_name, help="socketcan, udp_multicast or auto "
                   "(default: $ARMHIL_INTERFACE, else configs/bus.toml)")
    g.add_argument("-c", "--channel", help="vcan0, can0 or a multicast group "
                   "(default: $ARMHIL_CHANNEL, else configs/bus.toml)")
    g.add_argument("--node", type=node_id, default=None,
                   help="node id of the arm, 0..15 (default: $ARMHIL_NODE, else configs/bus.toml)")
    g.add_argument("--run", metavar="NAME", default=None,
                   help="where the bus is a private namespace: the `make run RUN=NAME` stack to "
                   "join (default: $ARMHIL_RUN, else the only one running)")
    g.add_argument("--allow-real-network", action="store_true",
                   help="let udp_multicast run while a non-loopback interface is up")
    if timeout:
        g.add_argument("--timeout", type=positive_float, default=ANSWER_TIMEOUT_S, metavar="S",
                       help=f"give up when the firmware has not answered within S seconds of wall "
                       f"time (default {ANSWER_TIMEOUT_S:g}); exit code 1")
    p.set_defaults(uses_bus=True)


def resolve_node(args) -> int:
    if args.node is not None:
        return args.node
    env = os.environ.get("ARMHIL_NODE")
    if env:
        try:
            return node_id(env)
        except argparse.ArgumentTypeError as e:
            raise ArmhilError(f"ARMHIL_NODE: {e}") from None
    from armproto import config
    return int(config.bus().get("node", 1))


def join_stack_namespace(args, argv: list[str]) -> None:
    """Where the bus is udp_multicast and this process is not inside an
    armhil namespace, run this same command again inside the running named
    stack's namespace (scripts/armhil-ns exec), so that a user types plain
    `armctl goal ...` in a second terminal. Returns only when no re-run is
    needed; raises when there is no stack to join."""
    from armproto import bus, netguard

    if os.environ.get("ARMHIL_NETNS") == "1" or args.allow_real_network \
            or netguard.allow_real_network_from_env():
        return
    interface, _ = bus.resolve(args.interface, args.channel)
    if interface != "udp_multicast" or not netguard.interfaces_up_not_loopback():
        return
    import subprocess

    from armhil.rundir import run_root

    ns = ROOT / "scripts" / "armhil-ns"
    os.environ["ARMHIL_RUN_ROOT"] = str(run_root())   # the same .run whatever the cwd
    runs = subprocess.run([str(ns), "list"], capture_output=True, text=True).stdout.split()
    name = args.run or os.environ.get("ARMHIL_RUN")
    if name is None:
        if not runs:
            raise RejectedError("no armhil stack is running (start one with `make run`); "
                                "its bus lives in a private network namespace")
        if len(runs) > 1:
            raise ArmhilError(f"several armhil stacks are running ({', '.join(runs)}): "
                              "pick one with --run NAME")
        name = runs[0]
    elif name not in runs:
        raise RejectedError(f"no armhil stack named {name!r} is running"
                            + (f" (running: {', '.join(runs)})" if runs else "")
                            + f"; start it with `make run RUN={name}`")
    viewer, connect = getattr(args, "viewer", None), getattr(args, "connect", None)
    if viewer not in (None, "none") or connect:
        # a live trace (armctl trace): the viewer, or the URL's sink, is on this
        # namespace's loopback; bridge the Rerun stream out (armhil.nsbridge)
        from armhil.nsbridge import BRIDGE_ENV, start_outside

        sock = f"/tmp/armhil-trace-{os.getpid()}.sock"
        start_outside(sock, viewer or "none", connect, getattr(args, "grpc_port", None),
                      getattr(args, "web_port", None))
        os.environ[BRIDGE_ENV] = sock
    sys.stdout.flush()
    os.execv(str(ns), [str(ns), "exec", "--run", name, "--",
                       sys.executable, "-m", "armctl.main", *argv])


def open_bus(args, streams: bool = True):
    """The command's bus. streams=False: answers and heartbeats only
    (armproto.dbc.answer_filters), for commands that never read the per-tick
    frames."""
    from armproto.bus import open_bus as _open
    from armproto.dbc import answer_filters
    kw = {} if streams else {"can_filters": list(answer_filters())}
    return _open(args.interface, args.channel, allow_real_network=args.allow_real_network, **kw)


def stop_on_signals() -> dict:
    """{"now": False, "by": None}, set to True and the signal's name
    ("SIGINT", "SIGTERM") by Ctrl-C or SIGTERM from now on, for a loop that
    checks it. Handlers of its own, not Python's KeyboardInterrupt: a
    script's background job starts with SIGINT ignored, and Python then
    leaves it ignored."""
    import signal

    stop = {"now": False, "by": None}
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda n, _f: stop.update(now=True, by=stop["by"] or signal.Signals(n).name))
    return stop


def tap_until_stopped(bus, sinks, duration_s: float | None) -> None:
    """Feed every frame on bus to sinks (armhil.canlog.Tap) until duration_s
    has passed (None: forever), Ctrl-C or SIGTERM; the tap is closed, so the
    sinks have every frame it read, whichever way it ends."""
    import time

    from armhil.canlog import Tap
    stop = stop_on_signals()
    tap = Tap(bus, sinks)
    deadline = None if duration_s is None else time.monotonic() + duration_s
    try:
        while not stop["now"] and (deadline is None or time.monotonic() < deadline):
            time.sleep(0.05)
    finally:
        tap.close()
