"""The firmware's gravity feed-forward (fw_grav_torque) against an
independent oracle: the derivative of the arm's potential energy, taken
numerically from the height of every point mass, with the masses read from
configs/robot.toml itself (tomllib: no armhil code between the file and the
oracle). Over random poses within the joint limits and payloads 0..30 kg.

Tolerance 5e-4 N*m: the core holds masses in Q16 kg (1.5e-5 kg a step), so a
mass off by half a step moves a torque by up to 7.6e-6 kg * 9.81 * 2 m =
1.5e-4 N*m per mass; the torque's own Q16 step and the fixed-point sine and
cosine (fw/fixed.h: a few 1e-9) add far less."""

from __future__ import annotations

import ctypes as C
import math
import tomllib

import numpy as np
import pytest

from helpers import ROOT

pytestmark = pytest.mark.unit

TOL_NM = 5e-4


class _Grav(C.Structure):
    _fields_ = [("g_m_s2_q16", C.c_int32), ("m_link_kg_q16", C.c_int32 * 3),
                ("m_casing_kg_q16", C.c_int32), ("m_ee_kg_q16", C.c_int32)]


def robot_toml() -> dict:
    with open(ROOT / "configs" / "robot.toml", "rb") as f:
        return tomllib.load(f)


def heights(q, links, masses, casing, payload):
    """(mass, z) of every point mass the firmware's model has (MODEL.md: each
    link's mass at mid-length, the joint-2 casing at the end of link 1, the
    payload at the tip; the column and joints 0/1's casings never move in z)."""
    _, q1, q2 = q
    l0, l1, l2 = links
    z1 = l0 + l1 * math.sin(q1)
    return [(masses[1], l0 + l1 / 2 * math.sin(q1)), (casing, z1),
            (masses[2], z1 + l2 / 2 * math.sin(q1 + q2)), (payload, z1 + l2 * math.sin(q1 + q2))]


def oracle(q, links, masses, casing, payload, g=9.81, h=1e-6):
    """tau_j = dV/dq_j, V = g * sum(m z): the holding torque, by central differences."""
    def V(qq):
        return g * sum(m * z for m, z in heights(qq, links, masses, casing, payload))
    out = []
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = h
        out.append((V(np.asarray(q) + dq) - V(np.asarray(q) - dq)) / (2 * h))
    return np.array(out)


def test_gravity_torque_against_the_potential_energy(fwcore_lib):
    from armhil import fwcore

    cfg = robot_toml()
    m = cfg["mass"]
    links, masses, casing = cfg["geometry"]["links_m"], m["link_mass_kg"], m["casing_mass_kg"]
    kin = fwcore.Robot.from_config(cfg["geometry"]).cfg()
    lib = fwcore.lib()
    lib.fw_grav_torque.argtypes = [C.c_void_p, C.c_void_p, C.c_void_p, C.c_void_p]
    lib.fw_grav_torque.restype = None
    rng = np.random.default_rng(7)
    qmin, qmax = np.array(cfg["geometry"]["joint_min_rad"]), np.array(cfg["geometry"]["joint_max_rad"])
    worst = 0.0
    for _ in range(2000):
        q = rng.uniform(qmin, qmax)
        payload = float(rng.choice([0.0, 0.01, rng.uniform(0, 30), 30.0]))
        g = _Grav(round(9.81 * 65536), (C.c_int32 * 3)(*[round(x * 65536) for x in masses]),
                  round(casing * 65536), round(payload * 65536))
        qq = (C.c_int32 * 3)(*[round(x * 2 ** 28) for x in q])
        tau = (C.c_int32 * 3)()
        lib.fw_grav_torque(C.byref(g), C.byref(kin), qq, tau)
        got = np.array(tau[:]) / 65536.0
        want = oracle(q, links, masses, casing, payload)
        err = float(np.max(np.abs(got - want)))
        worst = max(worst, err)
        assert err <= TOL_NM, f"q={q}, payload={payload}: firmware {got}, oracle {want}"
    print(f"worst gravity torque error {worst:.2e} N*m")
    assert got[0] == 0.0          # joint 0 turns about the vertical: no gravity torque


def test_the_oracle_sees_a_wrong_mass():
    """Negative control: 1 % more on link 2 moves the oracle beyond the tolerance."""
    cfg = robot_toml()
    m = cfg["mass"]
    q = (0.0, 0.3, -0.4)
    a = oracle(q, cfg["geometry"]["links_m"], m["link_mass_kg"], m["casing_mass_kg"], 30.0)
    heavier = list(m["link_mass_kg"])
    heavier[2] *= 1.01
    b = oracle(q, cfg["geometry"]["links_m"], heavier, m["casing_mass_kg"], 30.0)
    assert np.max(np.abs(a - b)) > TOL_NM
