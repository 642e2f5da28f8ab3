"""Step-response metrics per joint for the gain presets, measured on the plant
(the step table): rise time (10-90 %), overshoot, settling time (2 %) and
steady-state error for a +0.2 rad set-point step of each joint through the
firmware, in lockstep.

    make bench-steps          (runs inside scripts/armhil-ns)
"""

from __future__ import annotations

import argparse
import json
import time

from armproto.bus import open_bus
from armhil.client import send_command, set_param
from armhil.launch import Stack
from armhil.stepresp import run_step

CASES = [  # (label, preset, payload kg, gravity compensation)
    ("seed-unloaded, gc off (as the seed)", "seed-unloaded", 0.01, False),
    ("seed-unloaded, gc on", "seed-unloaded", 0.01, True),
    ("seed-30kg, gc off (as the seed)", "seed-30kg", 30.0, False),
    ("seed-30kg, gc on", "seed-30kg", 30.0, True),
    ("gc-30kg (ours), gc on", "gc-30kg", 30.0, True),
]


def fmt(v, scale=1.0, unit=""):
    return "   n/a" if v is None else f"{v * scale:6.3f}{unit}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--amplitude", type=float, default=0.2)
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--json", help="also write the table as JSON here")
    args = ap.parse_args(argv)
    rows = []
    print(f"{'case':40} joint  rise_s  overshoot_%  settle_s  sse_mrad")
    for label, preset, payload, gc in CASES:
        stack = Stack(lockstep=True, gains=preset, payload=payload)
        bus = open_bus(stack.interface, stack.channel)
        t0 = time.monotonic()
        try:
            stack.start(bus)
            assert set_param(bus, stack.node, 0, "gravity_comp", 1 if gc else 0)["result"] == "ok"
            for j in range(3):
                send_command(bus, stack.node, "disable")
                send_command(bus, stack.node, "enable")
                m = run_step(bus, stack.node, j, args.amplitude, args.duration).metrics
                rows.append({"case": label, "preset": preset, "payload_kg": payload,
                             "gravity_comp": gc, "joint": j, **m.as_dict()})
                print(f"{label:40} {j:5}  {fmt(m.rise_time_s)}  {m.overshoot_pct:10.2f}  "
                      f"{fmt(m.settling_time_s)}  {m.steady_state_error * 1e3:8.3f}", flush=True)
        finally:
            stack.stop()
            bus.shutdown()
        print(f"  ({time.monotonic() - t0:.1f} s wall)", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
