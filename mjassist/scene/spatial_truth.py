"""Ground-truth surfaces of spatial scenes, for evaluation only: features sampled on the objects'
true meshes.

Nothing the system decides may read these; tests and benchmarks use them as an oracle (for
example, which objects any grasp could take at all, given perfect sensing of every face).
"""

from __future__ import annotations

import numpy as np
import trimesh

from mjassist.geometry import se3
from mjassist.perception.surface3d import SpatialFeatures
from mjassist.scene.spatial_objects import SpatialShape
from mjassist.scene.spatial_scene import SpatialScene

DEFAULT_SPACING_M = 0.003


def _canonical_tangent(normal: np.ndarray) -> np.ndarray:
    """(n, 3) a unit tangent per normal: world z projected onto the tangent plane, or world x
    where the normal is near vertical (the same convention the sensed features use on umbilics)."""
    ref = np.where(np.abs(normal[:, 2:3]) > 0.9, [[1.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]])
    t = ref - (ref * normal).sum(1, keepdims=True) * normal
    return t / np.linalg.norm(t, axis=1, keepdims=True)


def mesh_features(
    scene: SpatialScene, *, spacing_m: float = DEFAULT_SPACING_M, seed: int = 0
) -> SpatialFeatures:
    """Features about every ``spacing_m`` over every object's true surface at its settled pose,
    including faces no camera sees and faces resting on the table: outward face normals; the
    principal curvatures of the primitive (spheres 1/r twice, cylinders' and capsules' sides
    (1/r, 0), capsule ends 1/r twice, flat faces 0; hulls' faces 0) and its k1 direction where it
    has one; ``camera_id`` -1, ``object_id`` the object."""
    rng = np.random.default_rng(seed)
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("p", "n", "k", "t", "id")}
    for obj in scene.objects:
        R = se3.matrix_from_quat(obj.pose[3:])
        mesh = trimesh.Trimesh(obj.mesh_vertices @ R.T + obj.pose[:3], obj.mesh_faces, process=False)
        count = max(8, int(mesh.area / spacing_m**2))
        points, faces = trimesh.sample.sample_surface(mesh, count, seed=rng)
        normals = np.asarray(mesh.face_normals)[faces]
        k, t = _curvature(obj.shape, obj.size, points, normals, obj.pose[:3], R)
        out["p"].append(np.asarray(points))
        out["n"].append(normals)
        out["k"].append(k)
        out["t"].append(t)
        out["id"].append(np.full(len(points), obj.id, np.int64))
    p, n, k, t = (np.concatenate(out[key]) for key in ("p", "n", "k", "t"))
    umbilic = np.abs(k[:, 0] - k[:, 1]) < 1e-9
    t = np.where(umbilic[:, None], _canonical_tangent(n), t)
    frames_R = np.stack([t, np.cross(n, t), n], axis=-1)
    frames = np.concatenate([p, se3.quat_from_matrix(frames_R)], axis=1)
    return SpatialFeatures(
        points=p,
        normals=n,
        curvatures=k,
        k1_directions=t,
        frames=frames,
        umbilic=umbilic,
        camera_id=np.full(len(p), -1, np.int64),
        object_id=np.concatenate(out["id"]),
    )


def _curvature(
    shape: SpatialShape,
    size: np.ndarray,
    points: np.ndarray,
    normals: np.ndarray,
    centre: np.ndarray,
    R: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) true principal curvatures and (n, 3) k1 directions (zeros where undefined)."""
    k = np.zeros((len(points), 2))
    t = np.zeros((len(points), 3))
    if shape is SpatialShape.SPHERE:
        k[:] = 1.0 / size[0]
    elif shape in (SpatialShape.CYLINDER, SpatialShape.CAPSULE):
        axis = R[:, 2]
        local_z = (points - centre) @ axis
        side = np.abs(normals @ axis) < 0.5 if shape is SpatialShape.CYLINDER else np.abs(local_z) <= size[1]
        k[side] = [1.0 / size[0], 0.0]
        tangent = np.cross(axis, normals[side])
        t[side] = tangent / np.linalg.norm(tangent, axis=1, keepdims=True)
        if shape is SpatialShape.CAPSULE:
            k[~side] = 1.0 / size[0]
    return k, t


ORACLE_SAMPLES = 6000
ORACLE_CANDIDATES = 300
ORACLE_TRIES_PER_OBJECT = 3


def graspable_objects(scene: SpatialScene, *, seed: int = 0) -> frozenset[int]:
    """Objects that some grasp can take, as far as an exhaustive oracle finds: the antipodal
    sampler on ``mesh_features`` (perfect sensing of every face), many samples and candidates,
    and up to ``ORACLE_TRIES_PER_OBJECT`` of each object's best candidates executed in physics
    until one holds. The denominator of the spatial grasp coverage figures."""
    from mjassist.grasping.spatial_antipodal import spatial_antipodal_grasps
    from mjassist.grasping.spatial_verify import verify_spatial_grasp

    grasps = spatial_antipodal_grasps(
        scene,
        mesh_features(scene, seed=seed),
        None,
        seed=seed,
        n_samples=ORACLE_SAMPLES,
        max_candidates=ORACLE_CANDIDATES,
    )
    tries: dict[int, int] = {}
    found: set[int] = set()
    for c in grasps.candidates:
        if c.object_id < 0 or c.object_id in found or tries.get(c.object_id, 0) >= ORACLE_TRIES_PER_OBJECT:
            continue
        tries[c.object_id] = tries.get(c.object_id, 0) + 1
        if verify_spatial_grasp(scene, c).ok:
            found.add(c.object_id)
    return frozenset(found)
