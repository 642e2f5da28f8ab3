"""URDF of the coursework arm, generated from configs/robot.toml (no PyBullet here).

Shared by the plant (sim_bridge loads it into PyBullet) and the host tracer
(which shows the same model in Rerun), so both draw the one arm the config
describes; it lives here because neither may import the other.

Frames (base frame = world, z up; ../shared/MODEL.md):

- ``base_link``: the fixed 0.6 x 0.6 x 0.1 m box, its top face at z = 0.
- ``joint_0`` (revolute, axis +z) at the origin; ``link_0`` is the column, a
  cylinder from z = 0 to z = l0.
- ``joint_1`` (revolute, axis -y) at (0, 0, l0); ``link_1`` points along its
  local +x, length l1. The axis is -y so that positive q1 *raises* the arm
  (a rotation about +y by q would send +x to (cos q, 0, -sin q)).
- ``joint_2`` (revolute, axis -y, parallel to joint 1) at x = l1 of link 1;
  ``link_2`` along +x, length l2.
- ``ee_joint`` (fixed) at x = l2 of link 2: ``ee_link`` is the tip, the point
  the FK closed form describes. Two cubes ``ee_box_pos``/``ee_box_neg`` hang
  off it at +-ee_offset along the joint axes (y), ee_mass/2 each, so the
  end-effector mass is centred on the tip.
- ``casing_i`` (fixed): the joint casings, a small mass on each joint axis.

With these, the tip is exactly
x = (l1 cos q1 + l2 cos(q1+q2)) cos q0, y = (...) sin q0,
z = l0 + l1 sin q1 + l2 sin(q1+q2).

Inertias are written about each link's centre of mass (mid-length of each
cylinder); the coursework's diag(1, 1, 1) is isotropic, so the orientation
of the inertial frame does not matter. Load with
``p.URDF_USE_INERTIA_FROM_FILE`` or PyBullet recomputes them from the shapes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

#: Side of each end-effector cube (m). Not in the coursework's numbers; small
#: enough not to matter, and the cubes' inertia m*a^2/6 is isotropic.
EE_BOX_SIZE_M = 0.02
#: Tip link: PyBullet wants a positive mass on every moving link, so the tip
#: frame carries a negligible one (also counted in tests' inertia models).
TIP_MASS_KG = 1e-6
TIP_INERTIA_KGM2 = 1e-9
#: Base box (fixed; its mass never enters the dynamics).
BASE_SIZE_M = (0.6, 0.6, 0.1)
#: Joint velocity limit written into the URDF (rad/s). PyBullet does not
#: enforce the URDF value; Plant sets maxJointVelocity from it.
VELOCITY_LIMIT_RAD_S = 100.0

JOINT_NAMES = ("joint_0", "joint_1", "joint_2")
TIP_LINK = "ee_link"


@dataclass(frozen=True)
class ArmParams:
    """The numbers of the URDF, from configs/robot.toml (SI units)."""

    links_m: tuple[float, float, float]
    joint_min_rad: tuple[float, float, float]
    joint_max_rad: tuple[float, float, float]
    link_mass_kg: tuple[float, float, float]
    link_radius_m: float
    link_inertia_kgm2: tuple[float, float, float]
    casing_mass_kg: float
    casing_inertia_kgm2: float
    ee_mass_kg: float
    ee_offset_m: float
    effort_nm: tuple[float, float, float]

    @classmethod
    def from_config(cls, robot_cfg: dict[str, Any], payload_kg: float | None = None) -> "ArmParams":
        """From the dict of configs/robot.toml; `payload_kg` replaces [mass] ee_mass_kg."""
        g, m, lim = robot_cfg["geometry"], robot_cfg["mass"], robot_cfg["limits"]

        def three(v, name):
            if not (isinstance(v, (list, tuple)) and len(v) == 3):
                raise ValueError(f"robot config: {name} must be a list of three numbers")
            return tuple(float(x) for x in v)

        ee = float(m["ee_mass_kg"] if payload_kg is None else payload_kg)
        if not ee >= 0.0:
            raise ValueError(f"payload must be >= 0 kg, got {ee}")
        p = cls(
            links_m=three(g["links_m"], "geometry.links_m"),
            joint_min_rad=three(g["joint_min_rad"], "geometry.joint_min_rad"),
            joint_max_rad=three(g["joint_max_rad"], "geometry.joint_max_rad"),
            link_mass_kg=three(m["link_mass_kg"], "mass.link_mass_kg"),
            link_radius_m=float(m["link_radius_m"]),
            link_inertia_kgm2=three(m["link_inertia_kgm2"], "mass.link_inertia_kgm2"),
            casing_mass_kg=float(m["casing_mass_kg"]),
            casing_inertia_kgm2=float(m["casing_inertia_kgm2"]),
            ee_mass_kg=ee,
            ee_offset_m=float(m["ee_offset_m"]),
            effort_nm=three(lim["effort_nm"], "limits.effort_nm"),
        )
        if min(p.links_m) <= 0 or min(p.link_mass_kg) <= 0 or min(p.link_inertia_kgm2) <= 0:
            raise ValueError("robot config: link lengths, masses and inertias must be > 0")
        if min(p.effort_nm) <= 0:
            raise ValueError("robot config: effort limits must be > 0")
        return p


def _f(x: float) -> str:
    return repr(float(x))


def _inertial(mass: float, ixx: float, iyy: float, izz: float, xyz=(0.0, 0.0, 0.0)) -> str:
    return (
        f'    <inertial>\n'
        f'      <origin xyz="{_f(xyz[0])} {_f(xyz[1])} {_f(xyz[2])}" rpy="0 0 0"/>\n'
        f'      <mass value="{_f(mass)}"/>\n'
        f'      <inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/>\n'
        f'    </inertial>\n'
    )


def _cylinder(radius: float, length: float, xyz, rpy, rgba: str) -> str:
    geo = f'<cylinder radius="{_f(radius)}" length="{_f(length)}"/>'
    org = f'<origin xyz="{_f(xyz[0])} {_f(xyz[1])} {_f(xyz[2])}" rpy="{_f(rpy[0])} {_f(rpy[1])} {_f(rpy[2])}"/>'
    return (
        f'    <visual>{org}<geometry>{geo}</geometry>'
        f'<material name="c{rgba.replace(" ", "_")}"><color rgba="{rgba}"/></material></visual>\n'
        f'    <collision>{org}<geometry>{geo}</geometry></collision>\n'
    )


def _box(size, xyz, rgba: str) -> str:
    geo = f'<box size="{_f(size[0])} {_f(size[1])} {_f(size[2])}"/>'
    org = f'<origin xyz="{_f(xyz[0])} {_f(xyz[1])} {_f(xyz[2])}" rpy="0 0 0"/>'
    return (
        f'    <visual>{org}<geometry>{geo}</geometry>'
        f'<material name="c{rgba.replace(" ", "_")}"><color rgba="{rgba}"/></material></visual>\n'
        f'    <collision>{org}<geometry>{geo}</geometry></collision>\n'
    )


def _fixed(name: str, parent: str, child: str, xyz) -> str:
    return (
        f'  <joint name="{name}" type="fixed">\n'
        f'    <parent link="{parent}"/><child link="{child}"/>\n'
        f'    <origin xyz="{_f(xyz[0])} {_f(xyz[1])} {_f(xyz[2])}" rpy="0 0 0"/>\n'
        f'  </joint>\n'
    )


def urdf_text(params: ArmParams) -> str:
    """The URDF document (a string) for `params`."""
    l0, l1, l2 = params.links_m
    r = params.link_radius_m
    m0, m1, m2 = params.link_mass_kg
    i0, i1, i2 = params.link_inertia_kgm2
    mc, ic = params.casing_mass_kg, params.casing_inertia_kgm2
    half_ee = params.ee_mass_kg / 2.0
    a = EE_BOX_SIZE_M
    ibox = half_ee * a * a / 6.0
    half_pi = 1.5707963267948966
    out = ['<?xml version="1.0"?>\n', '<robot name="dese3r">\n']

    # Base: fixed box under the origin (loaded with useFixedBase=True).
    out.append('  <link name="base_link">\n')
    out.append(_inertial(10.0, 1.0, 1.0, 1.0, (0.0, 0.0, -BASE_SIZE_M[2] / 2)))
    out.append(_box(BASE_SIZE_M, (0.0, 0.0, -BASE_SIZE_M[2] / 2), "0.3 0.3 0.3 1"))
    out.append('  </link>\n')

    def revolute(name, parent, child, xyz, axis, k):
        return (
            f'  <joint name="{name}" type="revolute">\n'
            f'    <parent link="{parent}"/><child link="{child}"/>\n'
            f'    <origin xyz="{_f(xyz[0])} {_f(xyz[1])} {_f(xyz[2])}" rpy="0 0 0"/>\n'
            f'    <axis xyz="{axis}"/>\n'
            f'    <limit lower="{_f(params.joint_min_rad[k])}" upper="{_f(params.joint_max_rad[k])}" '
            f'effort="{_f(params.effort_nm[k])}" velocity="{_f(VELOCITY_LIMIT_RAD_S)}"/>\n'
            f'    <dynamics damping="0" friction="0"/>\n'
            f'  </joint>\n'
        )

    # Joint 0 and the column (cylinder along z).
    out.append(revolute("joint_0", "base_link", "link_0", (0, 0, 0), "0 0 1", 0))
    out.append('  <link name="link_0">\n')
    out.append(_inertial(m0, i0, i0, i0, (0.0, 0.0, l0 / 2)))
    out.append(_cylinder(r, l0, (0, 0, l0 / 2), (0, 0, 0), "0.8 0.5 0.1 1"))
    out.append('  </link>\n')

    # Joint 1 at the top of the column; link 1 along +x (cylinder's z turned onto x).
    out.append(revolute("joint_1", "link_0", "link_1", (0, 0, l0), "0 -1 0", 1))
    out.append('  <link name="link_1">\n')
    out.append(_inertial(m1, i1, i1, i1, (l1 / 2, 0.0, 0.0)))
    out.append(_cylinder(r, l1, (l1 / 2, 0, 0), (0, half_pi, 0), "0.2 0.4 0.8 1"))
    out.append('  </link>\n')

    out.append(revolute("joint_2", "link_1", "link_2", (l1, 0, 0), "0 -1 0", 2))
    out.append('  <link name="link_2">\n')
    out.append(_inertial(m2, i2, i2, i2, (l2 / 2, 0.0, 0.0)))
    out.append(_cylinder(r, l2, (l2 / 2, 0, 0), (0, half_pi, 0), "0.2 0.7 0.3 1"))
    out.append('  </link>\n')

    # Joint casings: on each joint axis, riding with the link the joint drives.
    for k, parent in enumerate(("link_0", "link_1", "link_2")):
        out.append(_fixed(f"casing_{k}_joint", parent, f"casing_{k}", (0, 0, 0)))
        out.append(f'  <link name="casing_{k}">\n')
        out.append(_inertial(mc, ic, ic, ic))
        out.append('  </link>\n')

    # Tip and the two end-effector cubes.
    out.append(_fixed("ee_joint", "link_2", TIP_LINK, (l2, 0, 0)))
    out.append(f'  <link name="{TIP_LINK}">\n')
    out.append(_inertial(TIP_MASS_KG, TIP_INERTIA_KGM2, TIP_INERTIA_KGM2, TIP_INERTIA_KGM2))
    out.append('  </link>\n')
    for name, sign in (("ee_box_pos", 1.0), ("ee_box_neg", -1.0)):
        out.append(_fixed(f"{name}_joint", TIP_LINK, name, (0, sign * params.ee_offset_m, 0)))
        out.append(f'  <link name="{name}">\n')
        # A zero payload still needs a positive mass for PyBullet; 1e-9 kg is nothing.
        out.append(_inertial(max(half_ee, 1e-9), max(ibox, 1e-12), max(ibox, 1e-12), max(ibox, 1e-12)))
        out.append(_box((a, a, a), (0, 0, 0), "0.9 0.1 0.1 1"))
        out.append('  </link>\n')

    out.append('</robot>\n')
    return "".join(out)
