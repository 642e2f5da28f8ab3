"""Closed-form model of the coursework arm: the test oracle for the plant.

Plain numpy from ../shared/MODEL.md. Its numbers are read independently of
the code under test: the arm's masses, lengths and inertias straight from
configs/robot.toml (tomllib, no armhil code in between), and the three small
constants that are the URDF's own modelling choices (the end-effector cube's
size, the tip frame's token mass and inertia) from the URDF document itself,
as XML: what PyBullet loads. Layout as MODEL.md and the URDF state it: each
link's COM at mid-length, the casings on the joint axes, the end-effector
cubes at the tip +- ee_offset along the joint axes. Never used by the product.
"""

from __future__ import annotations

import math
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import ROOT

G = 9.81


@dataclass(frozen=True)
class Arm:
    links_m: tuple
    link_mass_kg: tuple
    link_inertia_kgm2: tuple
    casing_mass_kg: float
    casing_inertia_kgm2: float
    ee_mass_kg: float
    ee_offset_m: float
    box_size_m: float
    tip_mass_kg: float
    tip_inertia_kgm2: float


def _urdf_constants(urdf: str) -> tuple[float, float, float]:
    root = ET.fromstring(urdf)
    links = {link.get("name"): link for link in root.iter("link")}
    box = links["ee_box_pos"].find("visual/geometry/box").get("size").split()
    tip = links[next(j.find("child").get("link") for j in root.iter("joint")
                     if j.get("name") == "ee_joint")].find("inertial")
    return float(box[0]), float(tip.find("mass").get("value")), float(tip.find("inertia").get("ixx"))


def arm(payload_kg: float | None = None, robot_toml: Path = ROOT / "configs" / "robot.toml") -> Arm:
    """The oracle's arm: configs/robot.toml (and the URDF for its own constants)."""
    with open(robot_toml, "rb") as f:
        cfg = tomllib.load(f)
    from armproto.urdf import ArmParams, urdf_text        # only to have the document PyBullet loads

    box, tip_m, tip_i = _urdf_constants(urdf_text(ArmParams.from_config(cfg)))
    m = cfg["mass"]
    return Arm(tuple(cfg["geometry"]["links_m"]), tuple(m["link_mass_kg"]), tuple(m["link_inertia_kgm2"]),
               float(m["casing_mass_kg"]), float(m["casing_inertia_kgm2"]),
               float(m["ee_mass_kg"] if payload_kg is None else payload_kg), float(m["ee_offset_m"]),
               box, tip_m, tip_i)


def fk(q, links=(1.0, 1.0, 1.0)) -> np.ndarray:
    q0, q1, q2 = (float(x) for x in q)
    l0, l1, l2 = links
    r = l1 * math.cos(q1) + l2 * math.cos(q1 + q2)
    return np.array([r * math.cos(q0), r * math.sin(q0), l0 + l1 * math.sin(q1) + l2 * math.sin(q1 + q2)])


def tip_mass(a: Arm) -> float:
    """Everything at the tip: the two cubes and the tip frame's token mass."""
    return a.ee_mass_kg + a.tip_mass_kg


def gravity_torque(a: Arm, q) -> np.ndarray:
    """Joint torques that hold the arm still at q against gravity (N*m)."""
    _, q1, q2 = q
    _, l1, l2 = a.links_m
    _, m1, m2 = a.link_mass_kg
    c1, c12 = math.cos(q1), math.cos(q1 + q2)
    mt = tip_mass(a)
    t2 = G * (m2 * l2 / 2 * c12 + mt * l2 * c12)
    t1 = G * (m1 * l1 / 2 * c1 + a.casing_mass_kg * l1 * c1 + m2 * (l1 * c1 + l2 / 2 * c12)
              + mt * (l1 * c1 + l2 * c12))
    return np.array([0.0, t1, t2])


def izz_joint0(a: Arm, q) -> float:
    """Moment of inertia of everything joint 0 turns, about the base z axis."""
    _, q1, q2 = q
    _, l1, l2 = a.links_m
    i0, i1, i2 = a.link_inertia_kgm2   # isotropic: the same about any axis
    _, m1, m2 = a.link_mass_kg
    c1, c12 = math.cos(q1), math.cos(q1 + q2)
    r1 = l1 / 2 * c1                   # horizontal distance of link 1's COM from the z axis
    r2 = l1 * c1 + l2 / 2 * c12
    rt = l1 * c1 + l2 * c12            # the tip
    ic, mc = a.casing_inertia_kgm2, a.casing_mass_kg
    half = a.ee_mass_kg / 2
    ibox = half * a.box_size_m ** 2 / 6
    total = i0 + (i1 + m1 * r1 ** 2) + (i2 + m2 * r2 ** 2)
    total += 3 * ic + mc * (l1 * c1) ** 2                         # casings 0, 1 on the axis; 2 at joint 2
    total += 2 * (ibox + half * (rt ** 2 + a.ee_offset_m ** 2))   # cubes, +-offset normal to the arm plane
    total += a.tip_inertia_kgm2 + a.tip_mass_kg * rt ** 2
    return total
