"""Lockstep speed of the whole loop (firmware + plant over the bus): simulated
ticks per wall second while the demo path runs.

    make bench-lockstep
"""

from __future__ import annotations

import time

from armproto.bus import open_bus
from armproto.dbc import decode
from armhil.stack import Stack, read_goals, run_goal
from armhil import ROOT


def main():
    stack = Stack(lockstep=True)
    bus = open_bus(stack.interface, stack.channel)
    try:
        stack.start(bus)
        ticks = 0
        t0 = time.monotonic()
        for k, xyz in enumerate(read_goals(ROOT / "configs" / "demo_path.csv")):
            run_goal(bus, stack.node, xyz, k + 1, 120, stack)
        # count encoder ticks over a fixed wall window while holding
        t1 = time.monotonic()
        while time.monotonic() - t1 < 3.0:
            rx = bus.recv(timeout=0.5)
            d = decode(rx, stack.node) if rx is not None else None
            if d and d[0] == "ENCODER_FEEDBACK":
                ticks += 1
        rate = ticks / (time.monotonic() - t1)
        print(f"demo path in {t1 - t0:.2f} s wall; holding: {rate:.0f} ticks/s "
              f"= {rate / 1000:.1f}x real time")
    finally:
        stack.stop()
        bus.shutdown()


if __name__ == "__main__":
    main()
