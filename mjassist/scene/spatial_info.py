"""Per-object metadata of a spatial scene read off a compiled model: shape kind, size, a mesh.

One code path serves procedural props and users' objects alike: each geom of an object is
turned into a triangle mesh in its own frame (MuJoCo's mesh data, or trimesh's primitives),
mapped to the object's body frame and merged.
"""

from __future__ import annotations

import mujoco
import numpy as np
import trimesh

from mjassist.arrays import FloatArray
from mjassist.scene.spatial_objects import SpatialObjectInfo, SpatialShape, primitive_mesh

_G = mujoco.mjtGeom
_PRIMITIVES = {
    _G.mjGEOM_BOX: SpatialShape.BOX,
    _G.mjGEOM_CYLINDER: SpatialShape.CYLINDER,
    _G.mjGEOM_SPHERE: SpatialShape.SPHERE,
    _G.mjGEOM_CAPSULE: SpatialShape.CAPSULE,
}
_SIZE_LEN = {SpatialShape.BOX: 3, SpatialShape.CYLINDER: 2, SpatialShape.SPHERE: 1, SpatialShape.CAPSULE: 2}

TABLE_GEOM = "table"  # the base scene's support (spatial_gripper/scene.xml)


def geom_mesh(model: mujoco.MjModel, g: int) -> trimesh.Trimesh:
    """Geom g as a triangle mesh in its own frame (an ellipsoid as a scaled sphere; a plane or
    height field as its bounding box)."""
    kind = int(model.geom_type[g])
    size = model.geom_size[g]
    if kind in _PRIMITIVES:
        return primitive_mesh(_PRIMITIVES[kind], size)
    if kind == _G.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
        mesh.apply_scale(size)
        return mesh
    if kind == _G.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        va, vn = model.mesh_vertadr[m], model.mesh_vertnum[m]
        fa, fn = model.mesh_faceadr[m], model.mesh_facenum[m]
        return trimesh.Trimesh(
            np.array(model.mesh_vert[va : va + vn], dtype=np.float64),
            np.array(model.mesh_face[fa : fa + fn], dtype=np.int64),
            process=False,
        )
    c, h = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
    box = trimesh.creation.box(extents=2.0 * h)
    box.apply_translation(c)
    return box


def _body_mesh(model: mujoco.MjModel, data: mujoco.MjData, geoms: list[int], body: int) -> trimesh.Trimesh:
    """The union of ``geoms``' meshes in body ``body``'s frame (geoms may sit on child bodies)."""
    R_wb, p_wb = data.xmat[body].reshape(3, 3), data.xpos[body]
    parts = []
    for g in geoms:
        mesh = geom_mesh(model, g)
        world = mesh.vertices @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
        parts.append(trimesh.Trimesh((world - p_wb) @ R_wb, mesh.faces, process=False))
    merged = trimesh.util.concatenate(parts)
    assert isinstance(merged, trimesh.Trimesh)  # a list of meshes concatenates to one mesh
    return merged


def _classify(model: mujoco.MjModel, geoms: list[int]) -> tuple[SpatialShape, FloatArray | None]:
    if len(geoms) != 1:
        return SpatialShape.CUSTOM, None
    g = geoms[0]
    kind = int(model.geom_type[g])
    if kind in _PRIMITIVES:
        shape = _PRIMITIVES[kind]
        return shape, np.array(model.geom_size[g][: _SIZE_LEN[shape]], dtype=np.float64)
    if kind == _G.mjGEOM_MESH:
        return SpatialShape.HULL, None
    return SpatialShape.CUSTOM, None


def spatial_object_infos(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    names: list[str],
    body_ids: list[int],
    geom_object: np.ndarray,
) -> tuple[SpatialObjectInfo, ...]:
    """One ``SpatialObjectInfo`` per object body at ``data``'s (settled) state."""
    out = []
    for i, (name, body) in enumerate(zip(names, body_ids, strict=True)):
        geoms = [int(g) for g in np.flatnonzero(geom_object == i)]
        mesh = _body_mesh(model, data, geoms, body)
        shape, size = _classify(model, geoms)
        if size is None:
            size = np.asarray(mesh.bounds[1] - mesh.bounds[0], dtype=np.float64) / 2.0
        out.append(
            SpatialObjectInfo(
                id=i,
                name=name,
                shape=shape,
                size=size,
                mesh_vertices=np.asarray(mesh.vertices, dtype=np.float64),
                mesh_faces=np.asarray(mesh.faces, dtype=np.int64),
                pose=np.concatenate([data.xpos[body], data.xquat[body]]),
                body_id=int(body),
                geom_ids=tuple(geoms),
            )
        )
    return tuple(out)
