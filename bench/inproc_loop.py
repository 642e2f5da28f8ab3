"""The lockstep loop without a socket, for `make bench`'s
lockstep_inproc_ticks_per_s: the plant's own loop (sim_bridge.loop.PlantLoop,
the one `python -m sim_bridge --lockstep` runs) on the firmware in this
process (armrig.inproc: build/libarmfw_inproc.so, the same core and command
line as build/armfw, the same frames by function call). No rig around it
(no recording, no truth rows): what a sweep's trial could run at, beside
the ceiling (bench/plant_only.py) measured the same way.

    python bench/inproc_loop.py [--seconds S]

After 500 ticks of warm-up a CART_GOAL (the bench's goal) is handed in and
the loop runs for S seconds. Prints one JSON line:
{"ticks_per_s", "us_per_tick", "ticks", "wall_s"}.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
import time
from pathlib import Path

GOAL = (1.2, 0.5, 1.4)


def measure(seconds: float) -> dict:
    from armhil.client import goal_frame
    from armhil.launch import Firmware
    from armproto import ROOT, config
    from armproto.bus import link_spec
    from armrig.inproc import InprocFirmware, InprocPort, unavailable
    from sim_bridge.loop import PlantLoop
    from sim_bridge.plant import Plant

    why = unavailable(ROOT / "build" / "armfw")
    if why is not None:
        raise SystemExit(f"inproc_loop: {why}")
    argv = Firmware.at(ROOT / "build" / "armfw").command(
        link_spec("udp_multicast", "239.0.0.1", 1), node=1, lockstep=True,
        gains=config.gains("default"))
    with tempfile.TemporaryDirectory() as d:
        fw = InprocFirmware(argv, Path(d) / "firmware.log")
        plant = Plant(config.robot())
        try:
            port = InprocPort(fw)
            loop = PlantLoop(port, plant, node=1, ee_divider=int(config.rates()["plant_ee_divider"]),
                             duration_s=0.5)
            loop.lockstep(0.1, 0.1, None, 0.02)               # warm-up: 500 ticks
            goal = goal_frame(1, 1, GOAL)
            port.send(goal.arbitration_id, bytes(goal.data))
            loop.max_ticks = None
            n0 = loop.stats.ticks
            timer = threading.Timer(seconds, loop.stop.set)
            t0 = time.perf_counter()
            timer.start()
            loop.lockstep(0.1, 0.1, None, 0.02)
            t1 = time.perf_counter()
            n = loop.stats.ticks - n0
        finally:
            plant.close()
            fw.close()
    return {"ticks_per_s": round(n / (t1 - t0)), "us_per_tick": round((t1 - t0) / n * 1e6, 2),
            "ticks": n, "wall_s": round(t1 - t0, 3)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    args = ap.parse_args(argv)
    print(json.dumps(measure(args.seconds)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
