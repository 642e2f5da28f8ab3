"""Closed-form model of the coursework arm: the test oracle for the plant.

Plain numpy from ../shared/MODEL.md and the URDF's documented layout (COM of
each link at mid-length, casings on the joint axes, the end-effector cubes at
the tip +- ee_offset along the joint axes). Never used by the product.
"""

from __future__ import annotations

import math

import numpy as np

from sim_bridge.urdf import EE_BOX_SIZE_M, TIP_INERTIA_KGM2, TIP_MASS_KG, ArmParams

G = 9.81


def fk(q, links=(1.0, 1.0, 1.0)) -> np.ndarray:
    q0, q1, q2 = (float(x) for x in q)
    l0, l1, l2 = links
    r = l1 * math.cos(q1) + l2 * math.cos(q1 + q2)
    return np.array([r * math.cos(q0), r * math.sin(q0), l0 + l1 * math.sin(q1) + l2 * math.sin(q1 + q2)])


def tip_mass(p: ArmParams) -> float:
    """Everything at the tip: the two cubes and the tip frame's token mass."""
    return p.ee_mass_kg + TIP_MASS_KG


def gravity_torque(p: ArmParams, q) -> np.ndarray:
    """Joint torques that hold the arm still at q against gravity (N*m)."""
    _, q1, q2 = q
    _, l1, l2 = p.links_m
    _, m1, m2 = p.link_mass_kg
    c1, c12 = math.cos(q1), math.cos(q1 + q2)
    mt = tip_mass(p)
    t2 = G * (m2 * l2 / 2 * c12 + mt * l2 * c12)
    t1 = G * (m1 * l1 / 2 * c1 + p.casing_mass_kg * l1 * c1 + m2 * (l1 * c1 + l2 / 2 * c12)
              + mt * (l1 * c1 + l2 * c12))
    return np.array([0.0, t1, t2])


def izz_joint0(p: ArmParams, q) -> float:
    """Moment of inertia of everything joint 0 turns, about the base z axis."""
    _, q1, q2 = q
    _, l1, l2 = p.links_m
    i0, i1, i2 = p.link_inertia_kgm2   # isotropic: the same about any axis
    _, m1, m2 = p.link_mass_kg
    c1, c12 = math.cos(q1), math.cos(q1 + q2)
    r1 = l1 / 2 * c1                   # horizontal distance of link 1's COM from the z axis
    r2 = l1 * c1 + l2 / 2 * c12
    rt = l1 * c1 + l2 * c12            # the tip
    ic, mc = p.casing_inertia_kgm2, p.casing_mass_kg
    half = p.ee_mass_kg / 2
    ibox = half * EE_BOX_SIZE_M ** 2 / 6
    total = i0 + (i1 + m1 * r1 ** 2) + (i2 + m2 * r2 ** 2)
    total += 3 * ic + mc * (l1 * c1) ** 2                         # casings 0, 1 on the axis; 2 at joint 2
    total += 2 * (ibox + half * (rt ** 2 + p.ee_offset_m ** 2))   # cubes, +-offset normal to the arm plane
    total += TIP_INERTIA_KGM2 + TIP_MASS_KG * rt ** 2
    return total
