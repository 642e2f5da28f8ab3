"""Shared CLI pieces: one-line errors, number parsing, bus options."""

from __future__ import annotations

import argparse
import math
import os
import sys

from armproto import ArmhilError


class Parser(argparse.ArgumentParser):
    """argparse that reports a bad argument as one line and exit code 2."""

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


def node_id(text: str) -> int:
    try:
        v = int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"node id must be an integer 0..15: {text!r}") from None
    if not 0 <= v <= 15:
        raise argparse.ArgumentTypeError(f"node id must be 0..15, got {v}")
    return v


def add_bus_options(p: argparse.ArgumentParser):
    """-i/--interface and -c/--channel as in python-can's own tools."""
    g = p.add_argument_group("bus")
    g.add_argument("-i", "--interface", help="socketcan, udp_multicast or auto "
                   "(default: $ARMHIL_INTERFACE, else configs/bus.toml)")
    g.add_argument("-c", "--channel", help="vcan0, can0 or a multicast group "
                   "(default: $ARMHIL_CHANNEL, else configs/bus.toml)")
    g.add_argument("--node", type=node_id, default=None,
                   help="node id of the arm, 0..15 (default: $ARMHIL_NODE, else configs/bus.toml)")
    g.add_argument("--allow-real-network", action="store_true",
                   help="let udp_multicast run while a non-loopback interface is up")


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


def open_bus(args):
    from armproto.bus import open_bus as _open
    return _open(args.interface, args.channel, allow_real_network=args.allow_real_network)
