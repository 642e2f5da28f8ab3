"""The test as the firmware's lockstep plant: the real firmware (build/armfw)
on a bus of the test's own, and a scripted plant that sends exactly the
encoder frames a scenario needs and reads each answer. Every tick is the
test's to choose, so a watchdog's tick can be asserted exactly."""

from __future__ import annotations

import subprocess
import time
from contextlib import contextmanager

from armproto import config
from armproto.bus import link_spec, open_bus
from armproto.dbc import decode, encode
from armhil.launch import Firmware

from .bus import ANSWER_S, WAIT_S, fresh_group

HOME = (0.0, 0.6, -1.2)


@contextmanager
def scripted_firmware(interface: str, channel: str, log_dir, extra=(), lockstep: bool = True):
    """build/armfw on a bus of its own (channel, or a fresh group on
    udp_multicast) with the default configuration; yields a bus on it."""
    if interface == "udp_multicast":
        channel = fresh_group()[0]
    cmd = Firmware.at().command(link_spec(interface, channel), node=1, lockstep=lockstep,
                                gains=config.gains("default"), extra=extra)
    with open(log_dir / "fw.log", "w") as log:
        p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    bus = open_bus(interface, channel)
    try:
        yield bus
    finally:
        p.terminate()
        p.wait(10)
        bus.shutdown()


def enc(tick, q=HOME):
    return encode("ENCODER_FEEDBACK", 1, ENC_TICK=tick, ENC_Q0=q[0], ENC_Q1=q[1], ENC_Q2=q[2])


class FakePlant:
    """The test as the firmware's lockstep plant: one encoder frame, one answer.

    step() returns the answer to its own tick (matched by TQ_TICK). The rest
    of the firmware's step (trace, heartbeat, counters) follows its torque
    frame and is read on the way to the next answer, so a step's frames are
    in seen once the next step has returned, as on the rig (armrig)."""

    def __init__(self, bus):
        self.bus, self.tick, self.seen = bus, -1, []

    def send(self, tick, q=HOME):
        self.bus.send(enc(tick % 128, q))

    def step(self, q=HOME):
        """Next tick; returns the torque answer's raw frame (or None), keeping
        every frame read on the way in self.seen."""
        self.tick += 1
        self.send(self.tick, q)
        return self.collect(tick=self.tick)

    def collect(self, timeout=ANSWER_S, tick=None):
        """The next TORQUE_SETPOINT (of `tick`, if given: an answer to an
        older tick, a resend's, goes by) within timeout, else None; every
        decoded frame read goes to self.seen."""
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            rx = self.bus.recv(timeout=min(0.05, left))
            d = decode(rx, 1) if rx is not None else None
            if d is None:
                continue
            self.seen.append(d)
            if d[0] == "TORQUE_SETPOINT" and (tick is None or int(d[1]["TQ_TICK"]) == tick % 128):
                return rx
        return None

    def boot(self, q=HOME, enable=True, wall_s=WAIT_S):
        """Tick 0 until the firmware answers (it starts holding q), then ENABLE."""
        deadline = time.monotonic() + wall_s
        self.send(0, q)
        while self.collect(0.05) is None:
            assert time.monotonic() < deadline, "the firmware never answered"
            self.send(0, q)
        self.tick = 0
        if enable:
            assert self.command("enable") == {"result": "ok", "state": "ENABLED"}
        return self

    def command(self, name: str) -> dict:
        """COMMAND (enable, disable, clear) and its COMMAND_ACK, between ticks."""
        from armhil.client import send_command

        return send_command(self.bus, 1, name, timeout_s=ANSWER_S)

    def set_param(self, joint: int, name: str, value: float) -> dict:
        """PARAM_SET and its PARAM_ACK, between ticks."""
        from armhil.client import set_param

        return set_param(self.bus, 1, joint, name, value, timeout_s=ANSWER_S)

    def counters(self):
        """Step until all four FW_COUNTERS pages are fresh; merged counters."""
        self.seen.clear()
        pages = {}
        while len(pages) < 4:
            assert self.step() is not None
            for n, sig in self.seen:
                if n == "FW_COUNTERS":
                    pages[int(sig["FC_PAGE"])] = sig
            self.seen.clear()
        return {k: int(v) for p in pages.values() for k, v in p.items()}

    def last(self, name):
        return next(sig for n, sig in reversed(self.seen) if n == name)


def torque(frame) -> dict:
    """The signals of a TORQUE_SETPOINT frame."""
    d = decode(frame, 1)
    assert d is not None and d[0] == "TORQUE_SETPOINT", frame
    return d[1]


def stopped(frame) -> bool:
    """Zero torque and the brake: the firmware's category-0 stop."""
    s = torque(frame)
    return s["TQ_BRAKE"] == 1 and s["TQ_TAU0"] == s["TQ_TAU1"] == s["TQ_TAU2"] == 0
