"""Handroid drawn in a Viser scene: the MuJoCo model's geoms, posed by forward kinematics.

One scene node per body, placed at the body's world pose (m, quaternion wxyz) after
``mj_kinematics``; the body's geoms hang under it at their model-frame offsets, so a pose update
moves one node per body. Floors (planes) are drawn as a grid.
"""

from __future__ import annotations

import mujoco
import numpy as np

from handroid_data.joint_addresses import joint_addresses
from handroid_data.spec import SPEC

_PLANE, _BOX, _CAPSULE, _CYLINDER, _SPHERE = (
    mujoco.mjtGeom.mjGEOM_PLANE,
    mujoco.mjtGeom.mjGEOM_BOX,
    mujoco.mjtGeom.mjGEOM_CAPSULE,
    mujoco.mjtGeom.mjGEOM_CYLINDER,
    mujoco.mjtGeom.mjGEOM_SPHERE,
)


def geom_mesh(geom_type: int, size: np.ndarray):
    """A triangle mesh (trimesh) of a MuJoCo box / capsule / cylinder / sphere in its geom frame
    (m; capsules and cylinders along z), or ``None`` for types not drawn."""
    import trimesh

    if geom_type == _BOX:
        return trimesh.creation.box(extents=2.0 * size[:3])
    if geom_type == _CAPSULE:
        return trimesh.creation.capsule(height=2.0 * size[1], radius=size[0], count=[12, 12])
    if geom_type == _CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=16)
    if geom_type == _SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    return None


class RobotView:
    """Draws ``model`` under scene node ``root`` of a ``viser.ViserServer`` and poses it.

    ``show(qpos)`` sets a full MuJoCo configuration; ``show_joints(q)`` sets the 27 Handroid joints
    (spec order) on top of the model's ``home`` keyframe."""

    def __init__(self, server, model: mujoco.MjModel, root: str = "/robot") -> None:
        self.server = server
        self.model = model
        self.data = mujoco.MjData(model)
        self.root = root
        self._qadr = joint_addresses(model, SPEC.joint_names).qpos
        self._home = model.key("home").qpos.copy() if model.nkey else model.qpos0.copy()
        self._frames: dict[int, object] = {}
        for g in range(model.ngeom):
            self._add_geom(g)

    def _add_geom(self, g: int) -> None:
        m = self.model
        if m.geom_type[g] == _PLANE:
            self.server.scene.add_grid(
                f"{self.root}/floor_{g}",
                width=1.0,
                height=1.0,
                cell_size=0.05,
                section_size=0.25,
                position=tuple(m.geom_pos[g]),
            )
            return
        mesh = geom_mesh(int(m.geom_type[g]), m.geom_size[g])
        if mesh is None:
            return
        body = int(m.geom_bodyid[g])
        if body not in self._frames:
            self._frames[body] = self.server.scene.add_frame(f"{self.root}/body_{body}", show_axes=False)
        rgba = m.geom_rgba[g]
        self.server.scene.add_mesh_simple(
            f"{self.root}/body_{body}/geom_{g}",
            vertices=np.asarray(mesh.vertices, dtype=np.float32),
            faces=np.asarray(mesh.faces, dtype=np.uint32),
            color=tuple(int(255 * c) for c in rgba[:3]),
            opacity=None if rgba[3] >= 1.0 else float(rgba[3]),
            position=tuple(m.geom_pos[g]),
            wxyz=tuple(m.geom_quat[g]),
        )

    def show(self, qpos: np.ndarray) -> None:
        """Pose the drawing at MuJoCo configuration ``qpos`` (nq,)."""
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        with self.server.atomic():
            for body, frame in self._frames.items():
                frame.position = tuple(float(v) for v in self.data.xpos[body])
                frame.wxyz = tuple(float(v) for v in self.data.xquat[body])

    def qpos_for(self, q: np.ndarray) -> np.ndarray:
        """The configuration (nq,) with Handroid's joints at ``q`` (27,) on the ``home`` keyframe."""
        qpos = self._home.copy()
        qpos[self._qadr] = q
        return qpos

    def show_joints(self, q: np.ndarray, on_floor: bool = True) -> None:
        """Pose the 27 joints at ``q``; with a free root and ``on_floor``, the robot's lowest point
        rests on the floor (so a squat lowers the body)."""
        if on_floor and self.model.njnt and self.model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE:
            from recorders.keyframe_playback import floor_qpos

            self.show(floor_qpos(self.model, np.asarray(q)[None])[0])
        else:
            self.show(self.qpos_for(q))

    def remove(self) -> None:
        """Clear the server's scene (``scene.reset``), this robot's nodes included."""
        self.server.scene.reset()
