"""A MuJoCo model's geoms as triangle meshes, one mesh per body, in the body's frame.

Rerun shows a body as one ``Mesh3D`` logged once (static) under the body's entity; the body's
pose then moves it frame by frame. Each geom's primitive (box, capsule, cylinder, sphere,
ellipsoid, plane) is tessellated with trimesh, a mesh geom is copied from the model, and the
geom's pose in its body (``geom_pos``, ``geom_quat``) is baked into the vertices. Positions are
in metres; colours are the geoms' ``rgba`` as 8-bit RGBA per vertex.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

PLANE_HALF_SIZE = 2.0
"""Half-size (m) drawn for a plane whose MuJoCo size is 0 (infinite)."""
_SECTIONS = 16  # segments around a round primitive: enough to look round, few triangles


@dataclass(frozen=True)
class BodyMesh:
    """The geoms of body ``body_id`` as one mesh in the body frame (m)."""

    body_id: int
    body_name: str
    vertices: np.ndarray  # (V, 3) float32, m, body frame
    triangles: np.ndarray  # (F, 3) uint32
    normals: np.ndarray  # (V, 3) float32, unit
    colors: np.ndarray  # (V, 4) uint8 RGBA


def _primitive(model: mujoco.MjModel, g: int):  # -> trimesh.Trimesh | None
    import trimesh  # only needed here; keeps `import handroid_data.viz` light

    kind = mujoco.mjtGeom(int(model.geom_type[g]))
    size = model.geom_size[g]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return trimesh.creation.box(extents=2.0 * size)
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(height=2.0 * size[1], radius=size[0], count=[_SECTIONS, _SECTIONS])
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=_SECTIONS)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        sphere = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        sphere.apply_scale(size)
        return sphere
    if kind == mujoco.mjtGeom.mjGEOM_PLANE:
        hx, hy = (s if s > 0 else PLANE_HALF_SIZE for s in size[:2])
        vertices = np.array([[-hx, -hy, 0.0], [hx, -hy, 0.0], [hx, hy, 0.0], [-hx, hy, 0.0]])
        return trimesh.Trimesh(vertices, np.array([[0, 1, 2], [0, 2, 3]]), process=False)
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        v0, nv = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
        f0, nf = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
        return trimesh.Trimesh(model.mesh_vert[v0 : v0 + nv], model.mesh_face[f0 : f0 + nf], process=False)
    return None  # heightfields and SDFs are not drawn


def _geom_in_body(model: mujoco.MjModel, g: int) -> np.ndarray:
    """4x4 pose of geom ``g`` in its body's frame."""
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.geom_quat[g])
    pose = np.eye(4)
    pose[:3, :3] = rot.reshape(3, 3)
    pose[:3, 3] = model.geom_pos[g]
    return pose


def body_meshes(model: mujoco.MjModel, max_group: int = 2) -> list[BodyMesh]:
    """One :class:`BodyMesh` per body that has visible geoms (``rgba`` alpha > 0 and
    ``geom_group <= max_group``, MuJoCo's default visible groups 0-2), in body-id order."""
    per_body: dict[int, list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]] = {}
    for g in range(model.ngeom):
        rgba = model.geom_rgba[g]
        if rgba[3] <= 0.0 or model.geom_group[g] > max_group:
            continue
        mesh = _primitive(model, g)
        if mesh is None:
            continue
        mesh.apply_transform(_geom_in_body(model, g))
        color = np.clip(np.round(rgba * 255.0), 0, 255).astype(np.uint8)
        per_body.setdefault(int(model.geom_bodyid[g]), []).append(
            (
                np.asarray(mesh.vertices, np.float32),
                np.asarray(mesh.faces, np.uint32),
                np.asarray(mesh.vertex_normals, np.float32),
                np.tile(color, (len(mesh.vertices), 1)),
            )
        )
    out = []
    for body, parts in sorted(per_body.items()):
        offsets = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
        out.append(
            BodyMesh(
                body_id=body,
                body_name=model.body(body).name or f"body{body}",
                vertices=np.concatenate([p[0] for p in parts]),
                triangles=np.concatenate([p[1] + np.uint32(o) for p, o in zip(parts, offsets, strict=True)]),
                normals=np.concatenate([p[2] for p in parts]),
                colors=np.concatenate([p[3] for p in parts]),
            )
        )
    return out
