"""The test as the firmware's lockstep plant: the real firmware (build/armfw)
on a bus of the test's own, and a scripted plant that sends exactly the
encoder frames a scenario needs and reads each answer. Every tick is the
test's to choose, so a watchdog's tick can be asserted exactly."""

from __future__ import annotations

import random
import subprocess
import time

from armproto import config
from armproto.bus import link_spec, open_bus
from armproto.dbc import decode, encode
from armhil.launch import Firmware

HOME = (0.0, 0.6, -1.2)


def channel():
    return f"239.74.{random.randint(0, 255)}.{random.randint(1, 254)}"


def start_firmware(interface, tmp_path, extra=(), lockstep=True):
    ch = channel()
    cmd = Firmware.at().command(link_spec(interface, ch), node=1, lockstep=lockstep,
                                gains=config.gains("default"), extra=extra)
    log = open(tmp_path / "fw.log", "w")
    p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    return p, open_bus(interface, ch)


def enc(tick, q=HOME):
    return encode("ENCODER_FEEDBACK", 1, ENC_TICK=tick, ENC_Q0=q[0], ENC_Q1=q[1], ENC_Q2=q[2])


def answer(bus, timeout=1.0):
    """The next TORQUE_SETPOINT, or None."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rx = bus.recv(timeout=0.05)
        d = decode(rx, 1) if rx is not None else None
        if d and d[0] == "TORQUE_SETPOINT":
            return rx, d[1]
    return None


class FakePlant:
    """The test as the firmware's lockstep plant: one encoder frame, one answer."""

    def __init__(self, bus):
        self.bus, self.tick, self.seen = bus, -1, []

    def send(self, tick, q=HOME):
        self.bus.send(enc(tick % 128, q))

    def step(self, q=HOME):
        """Next tick; returns the torque answer's raw frame (or None) and keeps
        every other frame the firmware sent meanwhile in self.seen."""
        self.tick += 1
        self.send(self.tick, q)
        return self.collect()

    def collect(self, timeout=1.0):
        deadline = time.monotonic() + timeout
        got = None
        while time.monotonic() < deadline:
            rx = self.bus.recv(timeout=0.02 if got else 0.05)
            if rx is None:
                if got is not None:
                    return got
                continue
            d = decode(rx, 1)
            if d is None:
                continue
            self.seen.append(d)
            if d[0] == "TORQUE_SETPOINT" and got is None:
                got = rx
        return got

    def boot(self, q=HOME, enable=True, wall_s=20.0):
        """Tick 0 until the firmware answers (it starts holding q), then ENABLE."""
        from armhil.client import send_command

        deadline = time.monotonic() + wall_s
        self.send(0, q)
        while self.collect(0.05) is None:
            assert time.monotonic() < deadline, "the firmware never answered"
            self.send(0, q)
        self.tick = 0
        if enable:
            assert send_command(self.bus, 1, "enable") == {"result": "ok", "state": "ENABLED"}
        return self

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
