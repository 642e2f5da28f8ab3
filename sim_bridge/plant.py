"""The PyBullet model of the coursework arm. No CAN here (see sim_bridge.loop).

API (stable; other modules and tests rely on it)::

    plant = Plant(robot_cfg, payload_kg=None, home=None, gui=False)
    plant.step(torques_nm, brake=False)   # one physics tick of dt_s (1 ms)
    plant.joint_positions() -> np.ndarray (3,)   rad
    plant.joint_angles() -> tuple of 3 floats    the same, without an array (the per-tick call)
    plant.joint_velocities() -> np.ndarray (3,)  rad/s
    plant.joint_state() -> (q, qdot)             both in one PyBullet call
    plant.ee_position() -> np.ndarray (3,)       m, base frame (the tip)
    plant.sim_time_s, plant.ticks                simulated time and steps since reset
    plant.applied_torques -> np.ndarray (3,)     the drive torques of the last step, after
                                                 clamping (N*m; 0 when braked)
    plant.braked -> bool                         whether the last step was braked
    plant.params                                 ArmParams (masses, lengths, limits)
    plant.reset(q)                               joints to q, velocities 0, time 0,
                                                 brake off, no stall
    plant.set_stalled({1})                       block joints (fault injection)
    plant.set_payload(30.0)                      the end-effector mass from the next step on
    plant.dynamics_info("link_1") -> (mass, inertia diag) as PyBullet holds them
    plant.client_id, plant.body                  PyBullet handles (tests, tools)
    plant.close()                                (also a context manager)

`robot_cfg` is the dict of configs/robot.toml (armproto.config.robot()).
`payload_kg` replaces [mass] ee_mass_kg; `home` replaces [home] q_rad.

Physics choices:

- 1 kHz (`setTimeStep(1e-3)`, one solver step per tick), gravity -9.81 m/s^2
  along z, DIRECT unless gui=True (which needs $DISPLAY).
- The URDF is loaded with URDF_USE_INERTIA_FROM_FILE (the coursework's
  diag(1,1,1) inertias, not PyBullet's shape-derived ones), fixed base, no
  self-collision (URDF_USE_SELF_COLLISION is not set) and no ground: the
  coursework model has no contacts.
- PyBullet's default velocity motors are disabled (VELOCITY_CONTROL, force 0)
  and the joints are driven by TORQUE_CONTROL every step.
- Damping is zero everywhere: linear and angular damping of every link
  (PyBullet's default is 0.04, which would act as an unmodelled brake) and
  joint damping; no joint friction. The arm is the ideal rigid model the
  coursework's equations describe, so a test can compare it against them.
- Torques are clamped to [limits] effort_nm (a drive's saturation); a
  non-finite torque is applied as 0.
- Joint limits +-3.1415 rad come from the URDF; PyBullet enforces them.
- Stall (`set_stalled`, fault injection): the joint is blocked by a position
  motor of STALL_FORCE_NM; its drive torque goes into the block.
- Brake (`brake=True`): torques are ignored and each joint is held at the
  angle it had when the brake engaged, by PyBullet's position motor (gains 1,
  1: full correction each step) with a maximum force equal to the joint's
  effort limit, i.e. the brake holds anything the drive itself could (30 kg
  at full reach creeps < 1e-4 rad). Releasing the brake switches it off.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from armproto.ticks import DT_S


def _import_pybullet_quietly():
    """pybullet prints its build time on stderr when it is imported (from C,
    past Python's sys.stderr): in every plant log, test and worker it would
    be the first line and say nothing."""
    fd = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            import pybullet
    finally:
        os.dup2(fd, 2)
        os.close(fd)
    return pybullet


p = _import_pybullet_quietly()

from . import PlantError
from .urdf import EE_BOX_SIZE_M, JOINT_NAMES, TIP_LINK, VELOCITY_LIMIT_RAD_S, ArmParams, urdf_text

GRAVITY_M_S2 = 9.81
#: Force of the motor that blocks a stalled joint (N*m): a mechanical stop.
STALL_FORCE_NM = 1e6


class Plant:
    """The arm in PyBullet, torque-controlled, stepped by the caller."""

    def __init__(self, robot_cfg: dict[str, Any], payload_kg: float | None = None,
                 home: Sequence[float] | None = None, gui: bool = False,
                 dt_s: float = DT_S) -> None:
        self.params = ArmParams.from_config(robot_cfg, payload_kg)
        self.dt_s = float(dt_s)
        if home is None:
            home = robot_cfg.get("home", {}).get("q_rad", [0.0, 0.0, 0.0])
        self.home = self._check_q(home, "home")
        self._effort = np.asarray(self.params.effort_nm, dtype=float)
        self._effort_list = [float(e) for e in self._effort]

        if gui:
            if not os.environ.get("DISPLAY"):
                raise PlantError("--gui needs a display ($DISPLAY is not set); run without --gui (DIRECT mode)")
            self._cid = p.connect(p.GUI)
        else:
            self._cid = p.connect(p.DIRECT)
        if self._cid < 0:
            raise PlantError("cannot connect to PyBullet")
        c = self._cid
        try:
            p.resetSimulation(physicsClientId=c)
            p.setGravity(0.0, 0.0, -GRAVITY_M_S2, physicsClientId=c)
            p.setTimeStep(self.dt_s, physicsClientId=c)
            p.setPhysicsEngineParameter(numSubSteps=0, physicsClientId=c)
            with tempfile.TemporaryDirectory(prefix="armhil-urdf-") as d:
                path = Path(d) / "arm.urdf"
                path.write_text(urdf_text(self.params))
                self.body = p.loadURDF(str(path), basePosition=(0, 0, 0), useFixedBase=True,
                                       flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
            names = {}
            for j in range(p.getNumJoints(self.body, physicsClientId=c)):
                info = p.getJointInfo(self.body, j, physicsClientId=c)
                names[info[1].decode()] = j
                names["link:" + info[12].decode()] = j  # link index == joint index
            self.joint_ids = [names[n] for n in JOINT_NAMES]
            self.tip_link = names["link:" + TIP_LINK]
            self.link_ids = dict((k[5:], v) for k, v in names.items() if k.startswith("link:"))
            for link in [-1, *range(p.getNumJoints(self.body, physicsClientId=c))]:
                p.changeDynamics(self.body, link, linearDamping=0.0, angularDamping=0.0,
                                 jointDamping=0.0, physicsClientId=c)
            for j in self.joint_ids:
                p.changeDynamics(self.body, j, maxJointVelocity=VELOCITY_LIMIT_RAD_S, physicsClientId=c)
            self._motors_off()
        except Exception:
            p.disconnect(physicsClientId=c)
            raise
        self.reset(self.home)

    # -- helpers -------------------------------------------------------------------------
    @staticmethod
    def _check_q(q: Sequence[float], what: str) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (3,) or not np.all(np.isfinite(q)):
            raise ValueError(f"{what} must be three finite joint angles in rad, got {q!r}")
        return q

    def _motors_off(self) -> None:
        p.setJointMotorControlArray(self.body, self.joint_ids, p.VELOCITY_CONTROL,
                                    targetVelocities=[0.0] * 3, forces=[0.0] * 3,
                                    physicsClientId=self._cid)

    # -- API -----------------------------------------------------------------------------
    @property
    def client_id(self) -> int:
        """The PyBullet physics client of this plant (for tests and tools)."""
        return self._cid

    def reset(self, q: Sequence[float] | None = None) -> None:
        """Joints to `q` (default: home), velocities 0, brake and stalls off, time and ticks 0."""
        q = self.home if q is None else self._check_q(q, "q")
        for j, qj in zip(self.joint_ids, q):
            p.resetJointState(self.body, j, float(qj), 0.0, physicsClientId=self._cid)
        self._motors_off()
        self._hold = [0.0, 0.0, 0.0]   # hold-motor force per joint (0: free)
        self._stalled = self._stalled_applied = frozenset()
        self.braked = False
        self._applied = (0.0, 0.0, 0.0)
        self.ticks = 0

    @property
    def sim_time_s(self) -> float:
        return self.ticks * self.dt_s

    def set_stalled(self, joints) -> None:
        """Block `joints` (indices 0..2) mechanically from the next step on; () frees them.

        A stalled joint is held where it is by a position motor of STALL_FORCE_NM
        (far beyond any drive); the drive's torque on it goes into the block.
        Fault injection (sim_bridge.faults) uses this; so can tests.
        """
        js = frozenset(int(j) for j in joints)
        if not js <= {0, 1, 2}:
            raise ValueError(f"joints must be in 0..2, got {sorted(js)}")
        self._stalled = js

    def set_payload(self, kg: float) -> None:
        """The end-effector mass (both tip cubes, ee_mass/2 each, with their
        inertias as the URDF writes them) from the next step on: a payload
        picked up or dropped mid-run."""
        kg = float(kg)
        if not (math.isfinite(kg) and kg >= 0.0):
            raise ValueError(f"payload must be a finite mass >= 0 kg, got {kg}")
        half = kg / 2.0
        inertia = max(half * EE_BOX_SIZE_M * EE_BOX_SIZE_M / 6.0, 1e-12)
        for name in ("ee_box_pos", "ee_box_neg"):
            p.changeDynamics(self.body, self.link_ids[name], mass=max(half, 1e-9),
                             localInertiaDiagonal=(inertia, inertia, inertia),
                             physicsClientId=self._cid)
        self.params = dataclasses.replace(self.params, ee_mass_kg=kg)

    @property
    def stalled(self) -> frozenset:
        return self._stalled

    def _set_holds(self, brake: bool) -> None:
        """Switch each joint's hold motor on/off: brake (effort limit) or stall (a block)."""
        for k, j in enumerate(self.joint_ids):
            want = STALL_FORCE_NM if k in self._stalled else float(self._effort[k]) if brake else 0.0
            if want == self._hold[k]:
                continue
            if want > 0.0:
                # Hold the angle it has now (a position motor: a pure velocity
                # motor lets a loaded arm creep by ~1e-2 rad/s).
                q = p.getJointState(self.body, j, physicsClientId=self._cid)[0]
                p.setJointMotorControl2(self.body, j, p.POSITION_CONTROL, targetPosition=q,
                                        targetVelocity=0.0, force=want, positionGain=1.0,
                                        velocityGain=1.0, physicsClientId=self._cid)
            else:
                p.setJointMotorControl2(self.body, j, p.VELOCITY_CONTROL, targetVelocity=0.0,
                                        force=0.0, physicsClientId=self._cid)
            self._hold[k] = want

    @property
    def applied_torques(self) -> np.ndarray:
        """The drive torques of the last step after the clamp (N*m; zeros when
        braked), as a new array (the step keeps plain floats: an array a tick
        was a tenth of step()'s own time)."""
        return np.array(self._applied)

    def applied(self) -> tuple[float, float, float]:
        """applied_torques as a tuple of floats, without an array (a per-tick reader's form)."""
        return self._applied

    def step(self, torques: Sequence[float], brake: bool = False) -> None:
        """Apply `torques` (N*m, clamped to the effort limits) for one tick, or hold (brake)."""
        c = self._cid
        brake = bool(brake)
        if brake != self.braked or self._stalled != self._stalled_applied:
            self._set_holds(brake)
            self._stalled_applied = self._stalled
        self.braked = brake
        if brake:
            self._applied = (0.0, 0.0, 0.0)
        else:
            forces = self._clamped(torques)
            self._applied = tuple(forces)
            if self._stalled:
                for j in self._stalled:
                    forces[j] = 0.0         # taken by the block, not by the link
            p.setJointMotorControlArray(self.body, self.joint_ids, p.TORQUE_CONTROL,
                                        forces=forces, physicsClientId=c)
        p.stepSimulation(physicsClientId=c)
        self.ticks += 1

    def _clamped(self, torques) -> list[float]:
        """Finite (else 0) and within the effort limits, as plain floats: the
        same numbers np.clip gives, without four numpy calls a tick (a third
        of step()'s time)."""
        if type(torques) not in (list, tuple) or len(torques) != 3:
            torques = np.asarray(torques, dtype=float).reshape(3).tolist()
        e0, e1, e2 = self._effort_list
        t0, t1, t2 = torques
        # the common case in one comparison each: a finite float within its limit
        # (NaN fails every comparison and goes to the careful path)
        if (type(t0) is float and type(t1) is float and type(t2) is float
                and -e0 <= t0 <= e0 and -e1 <= t1 <= e1 and -e2 <= t2 <= e2):
            return [t0, t1, t2]
        out = []
        for t, e in zip(torques, self._effort_list):
            t = float(t)
            if not math.isfinite(t):
                t = 0.0
            out.append(-e if t < -e else e if t > e else t)
        return out

    def joint_angles(self) -> tuple[float, float, float]:
        """The joint angles as a tuple of floats (one PyBullet call, no array):
        what the encoder frame carries. A subclass that models the encoder
        (noise, quantisation) overrides this one method."""
        st = p.getJointStates(self.body, self.joint_ids, physicsClientId=self._cid)
        return st[0][0], st[1][0], st[2][0]

    def joint_positions(self) -> np.ndarray:
        """joint_angles() as an array."""
        return np.array(self.joint_angles())

    def joint_velocities(self) -> np.ndarray:
        st = p.getJointStates(self.body, self.joint_ids, physicsClientId=self._cid)
        return np.array([s[1] for s in st])

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(positions, velocities) in one PyBullet call."""
        st = p.getJointStates(self.body, self.joint_ids, physicsClientId=self._cid)
        return np.array([s[0] for s in st]), np.array([s[1] for s in st])

    def ee_position(self) -> np.ndarray:
        """World (= base frame) position of the tip, from the current joint state."""
        ls = p.getLinkState(self.body, self.tip_link, computeForwardKinematics=True,
                            physicsClientId=self._cid)
        return np.array(ls[4])  # worldLinkFramePosition (the tip frame, not a COM)

    def dynamics_info(self, link_name: str) -> tuple[float, np.ndarray]:
        """(mass, local inertia diagonal) as PyBullet holds them, for a link by URDF name."""
        d = p.getDynamicsInfo(self.body, self.link_ids[link_name], physicsClientId=self._cid)
        return d[0], np.array(d[2])

    def close(self) -> None:
        if self._cid is not None and self._cid >= 0:
            try:
                p.disconnect(physicsClientId=self._cid)
            except p.error:
                pass
            self._cid = -1

    def __enter__(self) -> "Plant":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):  # best effort; close() is the contract
        try:
            self.close()
        except Exception:
            pass

