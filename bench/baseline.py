"""The loop armhil replaces, for `make bench`'s baseline_ticks_per_s: the
coursework's approach moved onto armhil's bus, all in Python.

    python bench/baseline.py controller --port P [--group G]
    python bench/baseline.py plant --port P [--group G] [--stats-json F]

controller  the seed's numpy inverse kinematics (Task F, bench/bench_kin.py's
            transcription: elbow solution A, q2 = -acos(c)) for each goal of
            configs/demo_path.csv in turn, and a float PID per joint with
            ros_control's semantics (control_toolbox::Pid: error = set point -
            position, i_clamp bounds the integral term, 0 disables it, D on the
            error's rate) at the seed's unloaded gains (Table 3,
            configs/gains/seed-unloaded.toml), clamped to the effort limits;
            one TORQUE_SETPOINT per ENCODER_FEEDBACK, echoing its tick.
plant       the same PyBullet arm as armhil's (sim_bridge.plant.Plant) in
            lockstep: send ENCODER_FEEDBACK(k), wait for the torque answering
            k (resend after 0.5 s), step, k+1.

Both talk as a coursework would: python-can's udp_multicast bus
(can.Bus(...), its own send/recv and user-space filter) and cantools from
dbc/arm.dbc per frame; none of armhil's fast paths (armproto.codec,
armproto.pycan_wire, kernel filters). Written as fast as that stack allows
(this is the figure armhil's ratios are taken against, so it must not
flatter them): cantools encodes with strict=False (the values are clamped
to the DBC's ranges first, as the range check would demand), the plant reads
its joints as plain floats (Plant.joint_angles, one getJointStates call) and
the controller's PID works on locals, no numpy per tick; the seed's numpy IK
runs once per goal, before the loop. Isolation: both refuse to run unless
loopback is the only interface up (armproto.netguard), like everything else.
The plant prints "baseline: running" when the loop is closed, writes
progress samples ([time.monotonic(), ticks], every ~0.25 s) to --stats-json
on SIGTERM, and exits.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time
from pathlib import Path

import can

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from armproto import ROOT, config  # noqa: E402
from armproto.dbc import db  # noqa: E402
from armproto.netguard import check_isolated  # noqa: E402

DT_S = 1.0 / float(config.rates()["control_hz"])


def open_bus(args, filters):
    check_isolated(False)
    return can.Bus(interface="udp_multicast", channel=args.group, port=args.port, hop_limit=1,
                   fd=False, can_filters=filters)


def goals_joint_space():
    """Set points from the seed's IK, solution A, for each reachable goal."""
    import numpy as np
    from bench_kin import SeedArm

    g = config.robot()["geometry"]
    arm = SeedArm(tuple(g["links_m"]))
    out = []
    for line in (ROOT / "configs" / "demo_path.csv").read_text().splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        with np.errstate(invalid="ignore"):
            q_a, _ = arm.getIK([float(v) for v in line.split(",")])
        if all(math.isfinite(v) for v in q_a):
            out.append([float(v) for v in q_a])
    return out


def controller(args) -> int:
    d = db()
    enc = d.get_message_by_name("ENCODER_FEEDBACK")
    tq = d.get_message_by_name("TORQUE_SETPOINT")
    node = args.node
    bus = open_bus(args, [{"can_id": enc.frame_id | node, "can_mask": 0x7FF, "extended": False}])
    gains = config.gains("seed-unloaded")
    effort = config.robot()["limits"]["effort_nm"]
    kp, ki, kd, iclamp = gains["p"], gains["i"], gains["d"], gains["i_clamp"]
    tq_id = tq.frame_id | node
    targets = goals_joint_space()
    hold_ticks = int(round(args.hold_s / DT_S))
    integral = [0.0, 0.0, 0.0]
    e_prev = None
    steps = 0
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    try:
        while not stop["now"]:
            msg = bus.recv(timeout=0.1)
            if msg is None:
                continue
            s = enc.decode(msg.data, decode_choices=False)
            q = (s["ENC_Q0"], s["ENC_Q1"], s["ENC_Q2"])
            sp = targets[(steps // hold_ticks) % len(targets)]
            tau = []
            for j in range(3):
                e = sp[j] - q[j]
                de = 0.0 if e_prev is None else (e - e_prev[j]) / DT_S
                if iclamp[j] > 0:
                    integral[j] = max(-iclamp[j], min(iclamp[j], integral[j] + ki[j] * e * DT_S))
                else:
                    integral[j] = 0.0
                t = kp[j] * e + integral[j] + kd[j] * de
                tau.append(max(-effort[j], min(effort[j], t)))
            e_prev = [sp[j] - q[j] for j in range(3)]
            steps += 1
            data = tq.encode({"TQ_TICK": s["ENC_TICK"], "TQ_BRAKE": 0, "TQ_TAU0": tau[0],
                              "TQ_TAU1": tau[1], "TQ_TAU2": tau[2]}, strict=False)
            bus.send(can.Message(arbitration_id=tq_id, data=data, is_extended_id=False))
    finally:
        bus.shutdown()
    return 0


def plant(args) -> int:
    from sim_bridge.plant import Plant

    d = db()
    enc = d.get_message_by_name("ENCODER_FEEDBACK")
    tq = d.get_message_by_name("TORQUE_SETPOINT")
    node = args.node
    bus = open_bus(args, [{"can_id": tq.frame_id | node, "can_mask": 0x7FF, "extended": False}])
    arm = Plant(config.robot())
    lo, hi = enc.get_signal_by_name("ENC_Q0").minimum, enc.get_signal_by_name("ENC_Q0").maximum
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    ticks, tick, progress, last_p = 0, 0, [], 0.0
    announced = False

    enc_id = enc.frame_id | node

    def send_encoder():
        q = [min(hi, max(lo, v)) for v in arm.joint_angles()]
        data = enc.encode({"ENC_TICK": tick, "ENC_Q0": q[0], "ENC_Q1": q[1], "ENC_Q2": q[2]},
                          strict=False)
        bus.send(can.Message(arbitration_id=enc_id, data=data, is_extended_id=False))

    try:
        send_encoder()
        sent = time.monotonic()
        while not stop["now"]:
            msg = bus.recv(timeout=0.1)
            if msg is None:
                if time.monotonic() - sent > 0.5:
                    send_encoder()
                    sent = time.monotonic()
                continue
            s = tq.decode(msg.data, decode_choices=False)
            if s["TQ_TICK"] != tick:
                continue
            arm.step([s["TQ_TAU0"], s["TQ_TAU1"], s["TQ_TAU2"]], bool(s["TQ_BRAKE"]))
            ticks += 1
            tick = (tick + 1) % 128
            send_encoder()
            sent = now = time.monotonic()
            if not announced:
                print("baseline: running", flush=True)
                announced = True
            if now - last_p >= 0.25:
                progress.append([round(now, 6), ticks])
                last_p = now
    finally:
        bus.shutdown()
        arm.close()
        if args.stats_json:
            Path(args.stats_json).write_text(json.dumps({"ticks": ticks, "progress": progress}))
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("role", choices=("controller", "plant"))
    ap.add_argument("--group", default=config.bus()["udp_group"])
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--node", type=int, default=1)
    ap.add_argument("--hold-s", type=float, default=2.0, help="simulated seconds per goal")
    ap.add_argument("--stats-json")
    args = ap.parse_args(argv)
    return controller(args) if args.role == "controller" else plant(args)


if __name__ == "__main__":
    sys.exit(main())
