"""make bench-kin: ns per call of FK and IK.

Three implementations, one run:
  fixed   the firmware core (build/libfwcore.a), timed in C by bench/bench_kin.c
  double  the same algorithm in double precision with libm (bench/kin_double.c),
          timed in the same C driver
  numpy   the seed's own code (Tasks B, C, F: DH_matrix + getFK, the two elbow
          solutions), one scalar call at a time as the seed wrote it
The fixed and double IK compute all four solutions and check the joint limits;
the seed's IK computes two and checks nothing (so the numpy column flatters
numpy, if anything). A benchmark, never a timed test.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


# ---- the seed's code, transcribed (links renamed l1, l2, l3 as the seed does) --


def DH_matrix(DH_params):
    d = DH_params[0]
    theta = DH_params[1]
    a = DH_params[2]
    alpha = DH_params[3]
    return np.array([
        [np.cos(theta), -np.sin(theta), 0, a],
        [np.sin(theta) * np.cos(alpha), np.cos(theta) * np.cos(alpha), -np.sin(alpha), -d * np.sin(alpha)],
        [np.sin(theta) * np.sin(alpha), np.cos(theta) * np.sin(alpha), np.cos(alpha), d * np.cos(alpha)],
        [0, 0, 0, 1],
    ])


class SeedArm:
    def __init__(self, links):
        self.links = links
        self.nj = 3
        self.joint_types = "rrr"
        self.DH_tab = np.array([[links[0], 0, 0, 0], [0, 0, 0, np.pi / 2],
                                [0, 0, links[1], 0], [0, 0, links[2], 0]])

    def getFK(self, q):
        T_0_i_1 = np.identity(4)
        for i in range(self.nj):
            DH_params = np.copy(self.DH_tab[i, :])
            if self.joint_types[i] == "r":
                DH_params[1] = DH_params[1] + q[i]
            elif self.joint_types[i] == "p":
                DH_params[0] = DH_params[0] + q[i]
            T_i_1_i = DH_matrix(DH_params)
            T_0_i = np.matmul(T_0_i_1, T_i_1_i)
            T_0_i_1 = T_0_i
        T_0_n_1 = T_0_i_1
        DH_params = np.copy(self.DH_tab[self.nj, :])
        T_n_1_n = DH_matrix(DH_params)
        T_0_n = np.matmul(T_0_n_1, T_n_1_n)
        return T_0_n[0:3, 3]

    def getIK(self, P):
        xP, yP, zP = P
        l1, l2, l3 = self.links
        q_a = np.zeros(3)
        q_b = np.zeros(3)
        q_a[0] = np.arctan2(yP, xP)
        q_b[0] = np.arctan2(yP, xP)
        r = np.sqrt(np.power(xP, 2) + np.power(yP, 2))
        z = zP - l1
        q_a[2] = -np.arccos((np.power(r, 2) + np.power(z, 2) - np.power(l2, 2) - np.power(l3, 2)) / (2 * l2 * l3))
        q_b[2] = np.arccos((np.power(r, 2) + np.power(z, 2) - np.power(l2, 2) - np.power(l3, 2)) / (2 * l2 * l3))
        q_a[1] = np.arctan2(z, r) + np.arccos((np.power(r, 2) + np.power(z, 2) + np.power(l2, 2) - np.power(l3, 2)) / (2 * l2 * np.sqrt(np.power(r, 2) + np.power(z, 2))))
        q_b[1] = np.arctan2(z, r) - np.arccos((np.power(r, 2) + np.power(z, 2) + np.power(l2, 2) - np.power(l3, 2)) / (2 * l2 * np.sqrt(np.power(r, 2) + np.power(z, 2))))
        return [q_a, q_b]


def time_numpy(fn, args, repeats=5):
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        for a in args:
            fn(a)
        best = min(best, (time.perf_counter_ns() - t0) / len(args))
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--driver", default=str(ROOT / "build" / "bench_kin"), help="the C timing driver")
    ap.add_argument("--calls", type=int, default=2_000_000, help="C calls per measurement")
    ap.add_argument("--numpy-calls", type=int, default=3000)
    ap.add_argument("--json", metavar="PATH", help="also write the numbers here")
    args = ap.parse_args(argv)

    c = json.loads(subprocess.run([args.driver, str(args.calls)], check=True,
                                  capture_output=True, text=True).stdout)
    rng = np.random.default_rng(1)
    arm = SeedArm((1.0, 1.0, 1.0))
    qs = [rng.uniform(-3, 3, 3) for _ in range(args.numpy_calls)]
    ps = [arm.getFK(q) for q in qs]
    with np.errstate(invalid="ignore"):
        npy = {"fk": time_numpy(arm.getFK, qs), "ik": time_numpy(arm.getIK, ps)}

    rows = [("FK (D-H chain)", c["fixed_fk"], c["double_fk"], npy["fk"]),
            ("IK (4 solutions + limits)", c["fixed_ik"], c["double_ik"], npy["ik"])]
    print(f"kinematics, ns per call ({platform.processor() or platform.machine()}, "
          f"C: {args.calls} calls x 7, best; numpy: {args.numpy_calls} scalar calls x 5, best)")
    hdr = f"{'':<27}{'fixed C':>10}{'double C':>10}{'numpy seed':>12}{'fixed/double':>14}{'numpy/fixed':>13}"
    print(hdr)
    print("-" * len(hdr))
    for name, f, d, n in rows:
        print(f"{name:<27}{f:>10.1f}{d:>10.1f}{n:>12.0f}{f / d:>13.2f}x{n / f:>12.0f}x")
    print(f"{'IK + select (NEAREST)':<27}{c['fixed_ik_select']:>10.1f}")
    print(f"{'Jacobian':<27}{c['fixed_jacobian']:>10.1f}")
    print()
    print(f"{'primitives':<27}{'fixed C':>10}{'libm':>10}")
    print(f"{'sin+cos':<27}{c['fixed_sincos']:>10.1f}{c['double_sincos']:>10.1f}")
    print(f"{'atan2':<27}{c['fixed_atan2']:>10.1f}{c['double_atan2']:>10.1f}")
    print(f"{'sqrt (u64, exact rounding)':<27}{c['fixed_sqrt']:>10.1f}")
    ik_ok = c["fixed_ik"] <= 1000 and c["fixed_ik"] <= 3 * c["double_ik"] and npy["ik"] >= 100 * c["fixed_ik"]
    print(f"\ntargets (fixed IK <= 1 us, <= 3x double C, >= 100x faster than numpy): "
          f"{'met' if ik_ok else 'NOT met'}")
    if args.json:
        Path(args.json).write_text(json.dumps({"c": c, "numpy": npy}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
