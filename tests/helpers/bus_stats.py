"""A listener on a running stack's bus: what the arm did for S seconds of
wall time, measured from the frames (python-can + the DBC), as JSON.

    python tests/helpers/bus_stats.py --ticks 10000 [--node 1]   (simulated ticks)
    python tests/helpers/bus_stats.py --seconds 10 [--node 1]   (wall seconds)

Run it on the stack's bus (scripts/armhil-ns exec --run NAME -- ...).
"""

from __future__ import annotations

import argparse
import json
import time

from armproto.bus import open_bus
from armproto.dbc import decode, name_of


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=None)
    ap.add_argument("--ticks", type=int, default=None)
    ap.add_argument("--wall-limit", type=float, default=600.0)
    ap.add_argument("--node", type=int, default=1)
    ap.add_argument("--effort", type=float, default=3000.0)
    a = ap.parse_args()
    q = [[], [], []]
    tau_max = [0.0, 0.0, 0.0]
    at_limit = 0
    torque_frames = 0
    states, faults = set(), set()
    plant = []
    bus = open_bus()
    try:
        end = time.monotonic() + (a.seconds if a.seconds is not None else a.wall_limit)
        while time.monotonic() < end and (a.ticks is None or len(q[0]) < a.ticks):
            rx = bus.recv(timeout=0.1)
            if rx is None or (d := decode(rx, a.node)) is None:
                continue
            name, s = d
            if name == "ENCODER_FEEDBACK":
                for j in range(3):
                    q[j].append(s[f"ENC_Q{j}"])
            elif name == "TORQUE_SETPOINT":
                torque_frames += 1
                taus = [abs(s[f"TQ_TAU{j}"]) for j in range(3)]
                tau_max = [max(m, t) for m, t in zip(tau_max, taus)]
                at_limit += any(t >= a.effort - 0.05 for t in taus)
            elif name == "FW_STATUS":
                states.add(name_of("FW_STATUS", "FS_STATE", s["FS_STATE"]))
                faults.add(name_of("FW_STATUS", "FS_FAULT", s["FS_FAULT"]))
            elif name == "PLANT_STATUS":
                plant.append({"mode": name_of("PLANT_STATUS", "PL_MODE", s["PL_MODE"]),
                              "rtf": s["PL_RTF"], "late": s["PL_LATE"], "slips": s["PL_SLIPS"],
                              "age": s["PL_TORQUE_AGE_MAX"]})
    finally:
        bus.shutdown()
    print(json.dumps({
        "encoder_frames": len(q[0]), "torque_frames": torque_frames,
        "q_range_rad": [max(v) - min(v) if v else None for v in q],
        "tau_max_nm": tau_max, "ticks_at_effort_limit": at_limit,
        "states": sorted(states), "faults": sorted(faults), "plant": plant}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
