"""Writes the fuzzers' seed corpus (fuzz/corpus/, checked in) from real frames:
payloads encoded from dbc/arm.dbc by cantools, datagrams packed by python-can's
own udp_multicast pack_message(). Deterministic: `make fuzz-corpus` rewrites
the same bytes.

  fuzz/corpus/ctrl/*           programs for fuzz/fuzz_ctrl.c: two config bytes,
                               then operations (see run_op() there)
  fuzz/corpus/pycan_msgpack/*  udp_multicast datagrams for fuzz_pycan_msgpack.c
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import shutil
from pathlib import Path

import can
import cantools
from can.interfaces.udp_multicast.utils import pack_message

NODE = 1
# fuzz_ctrl.c config byte 0: bit0 lockstep, bits1-4 node, bit5 gravity comp,
# bit6 d on measurement, bit7 short timers; byte 1: bits0-1 effort (3000, 10,
# 0.5, 3276 N*m), bit2 d filter, bits3-4 rate (1000, 10, 20000, 250 Hz), bit5 no trace,
# bit6 watchdogs off (the default has them all on), bit7 a floor at 0.5 m and no
# shell tolerance
LOCKSTEP, GRAV, DMEAS, SHORT = 0x01, 0x20, 0x40, 0x80
NO_WATCHDOGS, HIGH_FLOOR = 0x40, 0x80
# operations: well-formed frame of kind k (0x40 | k, then its payload),
# encoder following the set point (0x90 | tick step, 3 offset bytes),
# e-stop (0xA0), command (0xA0 | code, seq), ticks (0xC0 | n-1),
# long run with a following plant (0xE0 | n, 16 n + 1 steps)
KIND = {"ESTOP": 0, "ENCODER_FEEDBACK": 1, "JOINT_TARGET": 2, "CART_GOAL": 3, "COMMAND": 4,
        "PARAM_SET": 5, "PARAM_GET": 6}


class Program:
    def __init__(self, db, cfg0: int, cfg1: int = 0, node: int = NODE):
        self.db, self.b = db, bytearray([cfg0 | node << 1, cfg1])

    def msg(self, name: str, **signals) -> "Program":
        m = self.db.get_message_by_name(name)
        self.b += bytes([0x40 | KIND[name]]) + m.encode(signals, strict=True)
        return self

    def raw(self, can_id: int, data: bytes, flags: int = 0) -> "Program":
        self.b += bytes([0x00, flags]) + can_id.to_bytes(4 if flags & 1 else 2, "little")
        self.b += bytes([len(data)]) + data
        return self

    def encoder(self, q=(0.0, 0.6, -1.2), tick: int = 0) -> "Program":
        return self.msg("ENCODER_FEEDBACK", ENC_TICK=tick, ENC_Q0=q[0], ENC_Q1=q[1], ENC_Q2=q[2])

    def follow(self, n: int = 1) -> "Program":
        self.b += bytes([0x91, 0, 0, 0]) * n
        return self

    def command(self, code: int, seq: int = 0) -> "Program":
        self.b += bytes([0xA0 | code, seq])
        return self

    def estop(self) -> "Program":
        self.b += bytes([0xA0])
        return self

    def ticks(self, n: int) -> "Program":
        while n > 0:                     # 28 at most: 0xDC..0xDF are bus states
            self.b += bytes([0xC0 | (min(n, 28) - 1)])
            n -= 28
        return self

    def bus_state(self, state: int) -> "Program":
        """The controller's state (0 error-active, 1 error-passive, 2 bus-off)."""
        self.b += bytes([0xDC | state])
        return self

    def run(self, n: int) -> "Program":
        self.b += bytes([0xE0 | n])
        return self


def ctrl_programs(db) -> dict[str, bytes]:
    def p(cfg0: int, cfg1: int = 0, node: int = NODE) -> Program:
        return Program(db, cfg0, cfg1, node)

    goal = dict(GOAL_X=1.2, GOAL_Y=0.3, GOAL_Z=1.4, GOAL_ID=7, GOAL_BRANCH=0, GOAL_LINE=0,
                GOAL_MOVE_TIME=0.4)
    progs = {
        "boot_idle": p(0).encoder().ticks(5),
        "enable_goal_realtime": p(SHORT).encoder().command(1).msg("CART_GOAL", **goal).run(15),
        "enable_goal_lockstep": p(LOCKSTEP | SHORT).encoder().command(1)
            .msg("CART_GOAL", **goal).run(15),
        "line_goal": p(LOCKSTEP | SHORT).encoder().command(1)
            .msg("CART_GOAL", **{**goal, "GOAL_LINE": 1, "GOAL_BRANCH": 1}).run(12),
        "unreachable_goals": p(0).encoder().command(1)
            .msg("CART_GOAL", **{**goal, "GOAL_X": 3.0})
            .msg("CART_GOAL", **{**goal, "GOAL_BRANCH": 3})
            .msg("CART_GOAL", GOAL_X=0, GOAL_Y=0, GOAL_Z=1.0, GOAL_ID=1, GOAL_BRANCH=0,
                 GOAL_LINE=1, GOAL_MOVE_TIME=0),
        "joint_targets": p(LOCKSTEP).encoder().command(1)
            .msg("JOINT_TARGET", JT_Q0=0.5, JT_Q1=0.2, JT_Q2=-0.5, JT_MODE=0, JT_SEQ=1).run(4)
            .msg("JOINT_TARGET", JT_Q0=-1.0, JT_Q1=0.0, JT_Q2=0.0, JT_MODE=1, JT_SEQ=2).follow(3)
            .msg("JOINT_TARGET", JT_Q0=3.9, JT_Q1=0.0, JT_Q2=0.0, JT_MODE=2, JT_SEQ=3).follow(3)
            .msg("JOINT_TARGET", JT_Q0=0.0, JT_Q1=0.0, JT_Q2=0.0, JT_MODE=3, JT_SEQ=4),
        "estop_clear": p(0).encoder().command(1).ticks(3).estop().ticks(3).command(1)
            .command(3).command(1).command(2).msg("ESTOP", ESTOP_REQUEST=0),
        "encoder_timeout": p(SHORT).encoder().command(1).ticks(10).command(1).command(3),
        # lockstep on a bus model's clock (nodes 8..15): the timer's encoder watchdog
        "sim_clock_timeout": p(LOCKSTEP | SHORT, node=9).encoder().command(1).run(3).ticks(10)
            .command(3).command(1).encoder(tick=3),
        "bus_off": p(LOCKSTEP, node=9).encoder().command(1).follow(2).bus_state(1).bus_state(2)
            .follow(1).bus_state(0).command(3).command(1).bus_state(2),
        "resend_tick": p(LOCKSTEP).encoder(tick=5).command(1).encoder(tick=6).encoder(tick=6)
            .encoder(tick=9).encoder(tick=9),
        "gravity_filter": p(GRAV | DMEAS | SHORT, 0x04 | 0x01).encoder().command(1)
            .msg("CART_GOAL", **goal).run(10),
        "slow_rate_low_effort": p(SHORT, 0x08 | 0x02).encoder().command(1)
            .msg("JOINT_TARGET", JT_Q0=2.0, JT_Q1=-2.0, JT_Q2=2.0, JT_MODE=1, JT_SEQ=5).run(8),
        # the shells' edge: on the outer shell, one resolution outside, beyond it
        "outer_shell": p(LOCKSTEP | SHORT).encoder().command(1)
            .msg("CART_GOAL", **{**goal, "GOAL_X": 1.2, "GOAL_Y": 0.0, "GOAL_Z": 2.6}).run(12)
            .msg("CART_GOAL", **{**goal, "GOAL_X": 2.0001, "GOAL_Y": 0.0, "GOAL_Z": 1.0}).run(12)
            .msg("CART_GOAL", **{**goal, "GOAL_X": 2.0003, "GOAL_Y": 0.0, "GOAL_Z": 1.0}),
        # a floor the elbow meets, and a line along it
        "floor_line": p(LOCKSTEP | SHORT, HIGH_FLOOR).encoder().command(1)
            .msg("CART_GOAL", **{**goal, "GOAL_X": 1.5, "GOAL_Y": 0.0, "GOAL_Z": 0.7,
                                 "GOAL_LINE": 1}).run(12)
            .msg("CART_GOAL", **{**goal, "GOAL_X": 1.0, "GOAL_Y": 0.0, "GOAL_Z": 0.4}),
        # the watchdogs off: a plant that does not follow runs into what they
        # would have stopped first
        "no_watchdogs_stuck": p(SHORT, NO_WATCHDOGS).encoder().command(1)
            .msg("JOINT_TARGET", JT_Q0=2.5, JT_Q1=-2.5, JT_Q2=2.5, JT_MODE=1, JT_SEQ=6)
            .encoder(q=(-3.0, 3.0, -3.0), tick=1).ticks(60)
            .msg("JOINT_TARGET", JT_Q0=0.1, JT_Q1=0.1, JT_Q2=0.1, JT_MODE=2, JT_SEQ=7).ticks(60),
        # the watchdogs on, the same abuse: a jump, a following error, a stream that stops
        "watchdogs_trip": p(SHORT).encoder().command(1)
            .msg("JOINT_TARGET", JT_Q0=2.5, JT_Q1=-2.5, JT_Q2=2.5, JT_MODE=1, JT_SEQ=6).ticks(40)
            .command(3).command(1).encoder(q=(0.5, 0.6, -1.2), tick=2).command(3).command(1)
            .msg("JOINT_TARGET", JT_Q0=0.1, JT_Q1=0.1, JT_Q2=0.1, JT_MODE=2, JT_SEQ=8)
            .follow(5).ticks(60),
        "malformed": p(0).encoder()
            .raw(0x51, b"\x01")                       # COMMAND with DLC 1
            .raw(0x51, b"\x01\x00", flags=0x02)       # RTR
            .raw(0x51, b"\x01\x00", flags=0x01)       # extended id
            .raw(0x11, bytes(12), flags=0x04)         # FD length
            .raw(0x7F1, b"\x00" * 8)                  # unknown id at our node
            .raw(0x52, b"\x01\x00")                   # another node
            .raw(0x00, b"\x01"),                      # e-stop broadcast
    }
    params = p(0).encoder()
    for param, value in [(0, 2500.0), (1, 500.0), (2, 800.0), (3, 100.0), (4, 1000.0), (5, 50.0),
                         (6, 1.0), (7, 1.0), (8, 30.0), (9, 2.0), (4, 65535.0), (10, 1.0)]:
        params.msg("PARAM_SET", PS_SEQ=param, PS_JOINT=1, PS_PARAM=param, PS_VALUE=value)
        params.msg("PARAM_GET", PG_SEQ=param, PG_JOINT=1, PG_PARAM=param)
    params.command(1).run(4)
    progs["params"] = params
    out = {name: bytes(prog.b) for name, prog in progs.items()}
    # Found by make fuzz (30 s, CI, 2026-12-23): a Cartesian line goal whose
    # check refuses it in a later control step; that step's encoder frame
    # looked like a rejected frame that changed the control (fuzz_ctrl.c's
    # check now tells the line's refusal from the frame's)
    out["line_refused_in_step"] = base64.b64decode(
        "g4BBAAAAaGY6vcYF/n8AAKKZ2aEAQ5g6AABYGwcU7EMQJwAAoA8HEA==")
    # and in real time, a tick's step refusing a line (two in one run: the
    # harness allowed one rejection a frame and none a tick)
    out["line_refused_in_tick"] = base64.b64decode(
        "4gVBAAAAaOXbXfRmopnZoQBD4gVBAAAAaGZymdmhABwADw/gLrgJsDYPDw8PDw8PDw8PDw8PDw8PDw8PDw8PDw/q")
    out["line_refused_in_tick_2"] = base64.b64decode(
        "gkBBAAAAaGaimdmhAEIAgAIALACgMkEBAIACAAwAoN/bQpoZ0MyAZgY839s=")
    # Found by make fuzz (60 s, CI, 2026-12-24): a line goal whose check ends
    # in the step whose limit check faults: ACCEPTED, then ABORTED by the
    # fault, and the line flag stayed set in FAULT (ctrl.c's enter() now
    # ends the move; the harness checks a line only ever runs in ENABLED)
    out["line_accepted_then_faulted"] = base64.b64decode("gy//oQBDmDoAAKlVBxT/")
    return out


def pycan_datagrams(db) -> dict[str, bytes]:
    enc = db.get_message_by_name("ENCODER_FEEDBACK")
    tq = db.get_message_by_name("TORQUE_SETPOINT")
    cmd = db.get_message_by_name("COMMAND")
    msgs = {
        "encoder": can.Message(arbitration_id=enc.frame_id | NODE, is_extended_id=False,
                               data=enc.encode({"ENC_TICK": 3, "ENC_Q0": 0.1, "ENC_Q1": 0.6,
                                                "ENC_Q2": -1.2})),
        "torque": can.Message(arbitration_id=tq.frame_id | NODE, is_extended_id=False,
                              data=tq.encode({"TQ_TICK": 3, "TQ_BRAKE": 0, "TQ_TAU0": 12.5,
                                              "TQ_TAU1": -300.0, "TQ_TAU2": 0.0})),
        "command": can.Message(arbitration_id=cmd.frame_id | NODE, is_extended_id=False,
                               data=cmd.encode({"CMD_CODE": 1, "CMD_SEQ": 9})),
        "estop_empty": can.Message(arbitration_id=0, is_extended_id=False, data=b"\x01"),
        "extended": can.Message(arbitration_id=0x1ABCDEF1, is_extended_id=True, data=bytes(8)),
        "remote": can.Message(arbitration_id=0x51, is_extended_id=False, is_remote_frame=True,
                              dlc=2),
        "error": can.Message(arbitration_id=0x4, is_extended_id=False, is_error_frame=True,
                             data=bytes(8)),
        "fd64": can.Message(arbitration_id=0x123, is_extended_id=False, is_fd=True,
                            bitrate_switch=True, data=bytes(range(64))),
        "fd12_ext": can.Message(arbitration_id=0x1F, is_extended_id=True, is_fd=True,
                                error_state_indicator=True, data=bytes(12)),
        "empty": can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b""),
    }
    out = {}
    for name, m in msgs.items():
        m.timestamp = 1700000000.25
        out[name] = pack_message(m)
    return out


def write(dir_: Path, items: dict[str, bytes]) -> None:
    if dir_.exists():
        shutil.rmtree(dir_)
    dir_.mkdir(parents=True)
    for name, blob in items.items():
        digest = hashlib.sha1(blob).hexdigest()[:8]
        (dir_ / f"{name}-{digest}").write_bytes(blob)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dbc", type=Path, default=Path("dbc/arm.dbc"))
    ap.add_argument("--out", type=Path, default=Path("fuzz/corpus"))
    args = ap.parse_args(argv)
    db = cantools.database.load_file(args.dbc)
    write(args.out / "ctrl", ctrl_programs(db))
    write(args.out / "pycan_msgpack", pycan_datagrams(db))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
