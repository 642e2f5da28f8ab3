"""The 3D arm of a trace: the plant's URDF (armproto.urdf, from configs/robot.toml)
logged once, posed by the measured joints, and the workspace shell.

Rerun's URDF support logs the links' geometry and the fixed joints' frames
(static); each revolute joint's frame is a Transform3D between the URDF's
parent and child link frames, computed by Rerun from the joint angle and sent
as columns (`compute_transform_columns`), one entity per joint.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from armproto.urdf import JOINT_NAMES, ArmParams, urdf_text

#: Where the model lives in the recording.
WORLD = "world"
JOINT_ENTITY = WORLD + "/joints/{name}"


class ArmModel:
    """The URDF as Rerun sees it, and the revolute joints to pose."""

    def __init__(self, robot_cfg: dict, payload_kg: float | None = None):
        import rerun as rr

        self.text = urdf_text(ArmParams.from_config(robot_cfg, payload_kg))
        # Rerun loads a URDF from a path; the file is only needed while loading.
        with tempfile.TemporaryDirectory(prefix="armhil-urdf-") as d:
            path = Path(d) / "arm.urdf"
            path.write_text(self.text)
            self.tree = rr.urdf.UrdfTree.from_file_path(path, entity_path_prefix=WORLD)
        self.joints = [self.tree.get_joint_by_name(n) for n in JOINT_NAMES]
        if any(j is None for j in self.joints):
            raise ValueError(f"URDF lacks one of the joints {JOINT_NAMES}")
        self.root = f"{WORLD}/{self.tree.name}"
        self.base_frame = self.tree.root_link().name
        g = robot_cfg["geometry"]
        l0, l1, l2 = (float(x) for x in g["links_m"])
        self.shell_centre = (0.0, 0.0, l0)
        self.shell_radii = (l1 + l2, abs(l1 - l2))

    def log_static(self, rec, attached: tuple[str, ...] = ()):
        """The model, and the `attached` entities (goal, trail, ...) put in the
        URDF's root frame: the 3D view looks from that frame, and an entity's
        own path-derived frame (tf#/world/...) is not connected to it."""
        import rerun as rr

        self.tree.log_urdf_to_recording(rec)
        for path in attached:
            rec.log(path, rr.CoordinateFrame(self.base_frame), static=True)

    def collision_paths(self) -> list[str]:
        return [f"{self.root}/collision_geometries"]

    def pose_columns(self, rec, t: np.ndarray, q: list[np.ndarray]):
        """Send the joints' transforms at sim times t (timedelta64) for angles q[j] (rad)."""
        import rerun as rr

        if len(t) == 0:
            return
        index = [rr.TimeColumn("sim_time", duration=t)]
        for joint, qj in zip(self.joints, q):
            cols = joint.compute_transform_columns(np.asarray(qj, dtype=np.float64), clamp=False)
            rec.send_columns(JOINT_ENTITY.format(name=joint.name), indexes=index, columns=cols)

    def log_workspace(self, rec, path: str):
        """The reachable shell about the shoulder: outer radius l1+l2, inner |l1-l2| (static)."""
        import rerun as rr

        outer, inner = self.shell_radii
        radii = [[r, r, r] for r in (outer, inner) if r > 0]
        rec.log(path, rr.Ellipsoids3D(
            centers=[self.shell_centre] * len(radii), half_sizes=radii,
            colors=[[120, 120, 200, 40], [200, 120, 120, 40]][:len(radii)],
            fill_mode="MajorWireframe", line_radii=0.002), static=True)
