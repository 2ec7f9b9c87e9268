"""Per-object metadata read off a compiled model: shape kind, size and x-z outline.

One code path serves procedural props and users' objects alike: each geom is sampled on its
surface in its own frame, mapped to the body frame, projected onto x-z, and convex-hulled.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull

from mjassist.geometry import plane
from mjassist.scene.objects import ObjectInfo, ShapeKind

_N_RIM = 64
_G = mujoco.mjtGeom


def _unit_circle(n: int = _N_RIM) -> NDArray[np.float64]:
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.stack([np.cos(a), np.sin(a)], -1)


def _sphere_points(n: int = 24) -> NDArray[np.float64]:
    lat = np.linspace(-np.pi / 2, np.pi / 2, n // 2)
    lon = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    return np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], -1).reshape(-1, 3)


def geom_points_local(model: mujoco.MjModel, g: int) -> NDArray[np.float64]:
    """(k, 3) points on (or spanning) geom g's surface in the geom frame."""
    size = model.geom_size[g]
    kind = model.geom_type[g]
    if kind == _G.mjGEOM_BOX:
        return size * np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    if kind == _G.mjGEOM_CYLINDER:
        rim = np.c_[size[0] * _unit_circle(), np.zeros(_N_RIM)]
        lift = np.array([0.0, 0.0, size[1]])
        return np.concatenate([rim - lift, rim + lift])
    if kind == _G.mjGEOM_SPHERE:
        return size[0] * _sphere_points()
    if kind == _G.mjGEOM_ELLIPSOID:
        return size * _sphere_points()
    if kind == _G.mjGEOM_CAPSULE:
        ball = size[0] * _sphere_points()
        lift = np.array([0.0, 0.0, size[1]])
        return np.concatenate([ball - lift, ball + lift])
    if kind == _G.mjGEOM_MESH:
        m = model.geom_dataid[g]
        adr, num = model.mesh_vertadr[m], model.mesh_vertnum[m]
        return np.asarray(model.mesh_vert[adr : adr + num], dtype=np.float64)
    # Anything else: its axis-aligned bounding box in the geom frame.
    c, h = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
    return c + h * np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)


def _points_in_body(model: mujoco.MjModel, data: mujoco.MjData, g: int, body: int) -> NDArray[np.float64]:
    """Geom g's points in body ``body``'s frame, via the current world poses (g may be nested)."""
    pts = geom_points_local(model, g)
    world = pts @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
    R_wb = data.xmat[body].reshape(3, 3)
    return (world - data.xpos[body]) @ R_wb


def body_pose(data: mujoco.MjData, body_id: int) -> NDArray[np.float64]:
    """(3,) world pose (x, z, theta) of a body rotated only about y."""
    return plane.planar_pose(data.xpos[body_id], data.xmat[body_id])


def _classify(model: mujoco.MjModel, geoms: NDArray[np.int64]) -> ShapeKind:
    if len(geoms) != 1:
        return ShapeKind.CUSTOM
    g = int(geoms[0])
    kind = model.geom_type[g]
    if kind == _G.mjGEOM_BOX:
        return ShapeKind.BOX
    if kind == _G.mjGEOM_MESH:
        return ShapeKind.POLYGON
    if kind == _G.mjGEOM_CYLINDER:
        axis = model.geom_quat[g]
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, axis)
        if abs(abs(R.reshape(3, 3)[1, 2]) - 1.0) < 1e-6:  # its local z is along y
            return ShapeKind.DISC
    return ShapeKind.CUSTOM


def object_infos(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    names: list[str],
    body_ids: list[int],
    geom_object: NDArray[np.int64],
) -> tuple[ObjectInfo, ...]:
    """Metadata of every object at the data's current (settled) state."""
    infos = []
    for i, (name, body) in enumerate(zip(names, body_ids, strict=True)):
        geoms = np.flatnonzero(geom_object == i)
        pts = np.concatenate([plane.from_world(_points_in_body(model, data, int(g), body)) for g in geoms])
        outline = pts[ConvexHull(pts).vertices]  # scipy returns 2-D hull vertices counter-clockwise
        shape = _classify(model, geoms)
        if shape is ShapeKind.BOX:
            size = plane.from_world(model.geom_size[geoms[0]])
        elif shape is ShapeKind.DISC:
            size = model.geom_size[geoms[0]][:1].copy()
        elif shape is ShapeKind.POLYGON:
            size = np.array([np.max(np.linalg.norm(outline, axis=1))])
        else:
            size = (outline.max(0) - outline.min(0)) / 2.0
        pose = body_pose(data, body)
        infos.append(
            ObjectInfo(
                id=i,
                name=name,
                shape=shape,
                size=size,
                outline_body=outline,
                pose=pose,
                body_id=int(body),
                geom_ids=tuple(int(g) for g in geoms),
            )
        )
    return tuple(infos)
