"""The ceiling of a lockstep tick, for `make bench`'s plant_only_ticks_per_s:
the plant's own work alone, with no bus and no firmware. The same model as
every run (sim_bridge.plant.Plant on configs/robot.toml), stepped with a
torque and its state read back each tick (what the plant loop must do at
the very least: the step, and the joint angles its encoder frame carries;
the tip every ee_divider ticks as the loop reads it for PLANT_EE).

    python bench/plant_only.py [--seconds S] [--json OUT]

The torque is the gravity hold at home from PyBullet's inverse dynamics,
so the arm stays near home as in a run (the step's cost does not depend on
the pose: no contacts, three revolute joints). Prints one JSON line:
{"ticks_per_s", "us_per_tick", "ticks", "wall_s"}.
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def measure(seconds: float) -> dict:
    import pybullet as p

    from armproto import config
    from sim_bridge.plant import Plant

    robot = config.robot()
    ee_divider = int(config.rates()["plant_ee_divider"])
    plant = Plant(robot)
    try:
        q = [float(x) for x in plant.home]
        tau = list(p.calculateInverseDynamics(plant.body, q, [0.0] * 3, [0.0] * 3,
                                              physicsClientId=plant.client_id))
        step, angles, tip = plant.step, plant.joint_angles, plant.ee_position
        for _ in range(500):                       # warm-up
            step(tau, False)
            angles()
        n, t0 = 0, time.perf_counter()
        end = t0 + seconds
        while True:
            for k in range(1000):
                step(tau, False)
                angles()
                if k % ee_divider == 0:
                    tip()
            n += 1000
            t1 = time.perf_counter()
            if t1 >= end:
                break
    finally:
        plant.close()
    return {"ticks_per_s": round(n / (t1 - t0)), "us_per_tick": round((t1 - t0) / n * 1e6, 2),
            "ticks": n, "wall_s": round(t1 - t0, 3)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    out = measure(args.seconds)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f)
    print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
