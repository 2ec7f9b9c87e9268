"""Spatial props: their shapes, how they are sampled, and how they are added to an ``MjSpec``.

Every prop is one geom on a body with a free joint, its body origin at its centre of mass, so the
body's world pose is the joint's qpos (x, y, z, qw, qx, qy, qz). Kinds: boxes, cylinders,
spheres, capsules and convex hulls of random point sets (trimesh). Sizes are drawn so that every
prop has a width the spatial gripper can span (at most ``MAX_GRASP_WIDTH_M`` across in at least
one horizontal direction).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import mujoco
import numpy as np
import trimesh

from mjassist.arrays import FloatArray, IntArray
from mjassist.scene.objects import OBJECT_GROUP, PALETTE

OBJECT_DENSITY_KG_M3 = 400.0  # light wood: a 5 cm cube weighs 50 g
# condim 4 adds torsional friction, so a prop pinched by flat pads resists spinning about the
# closing axis; noslip (scene.xml) removes the creep of soft friction for condim 3, 4 and 6 on
# mujoco 4.1 (tests/test_spatial_gripper.py measures it on the installed version). The rolling
# coefficient (condim 6) stops a sphere or a lying cylinder from rolling forever on the table.
OBJECT_FRICTION = (0.9, 0.005, 0.0005)
OBJECT_CONDIM = 6
# The planar props' stiffer contacts (dm_control default solimp creeps): see scene/objects.py.
OBJECT_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
# A little linear and angular damping on every free joint stands in for air and the table's
# damping; small enough (1e-4 N s/m on a 50 g prop: tau = 500 s) not to slow a topple.
OBJECT_FREE_DAMPING = 1e-4
MAX_GRASP_WIDTH_M = 0.07  # the gripper opens wider; 2 cm to spare for the approach
HULL_POINTS = (10, 20)  # random convex hulls are spanned by this many points (low, high)


class SpatialShape(StrEnum):
    """The kinds of spatial prop; ``CUSTOM`` marks a user's object that is none of the others."""

    BOX = "box"
    CYLINDER = "cylinder"
    SPHERE = "sphere"
    CAPSULE = "capsule"
    HULL = "hull"
    CUSTOM = "custom"


SHAPE_P = {
    SpatialShape.BOX: 0.35,
    SpatialShape.CYLINDER: 0.2,
    SpatialShape.SPHERE: 0.1,
    SpatialShape.CAPSULE: 0.1,
    SpatialShape.HULL: 0.25,
}


@dataclass(frozen=True)
class SpatialPropSpec:
    """What to build for one procedural prop before it is placed.

    ``size``: MuJoCo's geom size (box half sizes (3,); cylinder and capsule (radius, half
    length); sphere (radius,)); hulls carry their ``mesh`` instead (vertices centred on the
    centre of mass, m). ``rest_quats`` (k, 4): orientations (w, x, y, z) in which the prop rests
    stably on a flat support, with ``rest_p`` (k,) their probabilities, from trimesh's
    ``compute_stable_poses``.
    """

    shape: SpatialShape
    size: FloatArray
    mesh: trimesh.Trimesh
    rest_quats: FloatArray
    rest_p: FloatArray
    rgba: FloatArray = field(default_factory=lambda: PALETTE[0].copy())

    @property
    def bounding_radius(self) -> float:
        """Largest distance of the prop's surface from its centre, m."""
        return float(np.max(np.linalg.norm(self.mesh.vertices, axis=1)))


@dataclass(frozen=True)
class SpatialObjectInfo:
    """One prop of a spatial scene, after settling.

    ``size`` as in ``SpatialPropSpec`` (custom objects: half extents of their bounding box).
    ``mesh_vertices`` (v, 3) and ``mesh_faces`` (f, 3): a triangle mesh of the prop in its body
    frame (for drawing and ground-truth surface checks), m. ``pose`` (7,): settled world pose.
    """

    id: int
    name: str
    shape: SpatialShape
    size: FloatArray
    mesh_vertices: FloatArray
    mesh_faces: IntArray
    pose: FloatArray
    body_id: int
    geom_ids: tuple[int, ...]


def primitive_mesh(shape: SpatialShape, size: FloatArray) -> trimesh.Trimesh:
    """A triangle mesh of a MuJoCo primitive of ``size`` in its own frame (axis along z)."""
    if shape is SpatialShape.BOX:
        return trimesh.creation.box(extents=2.0 * np.asarray(size[:3]))
    if shape is SpatialShape.SPHERE:
        return trimesh.creation.icosphere(subdivisions=3, radius=float(size[0]))
    if shape is SpatialShape.CYLINDER:
        return trimesh.creation.cylinder(radius=float(size[0]), height=2.0 * float(size[1]), sections=48)
    if shape is SpatialShape.CAPSULE:
        return trimesh.creation.capsule(height=2.0 * float(size[1]), radius=float(size[0]), count=[24, 24])
    raise ValueError(f"no primitive mesh for shape {shape.value!r}")


def random_hull(rng: np.random.Generator) -> trimesh.Trimesh:
    """The convex hull of 10-20 points drawn in an ellipsoid of random semi-axes (2-3.5 cm,
    the smallest horizontal one at most half ``MAX_GRASP_WIDTH_M``), centred on its centre of
    mass."""
    n = int(rng.integers(HULL_POINTS[0], HULL_POINTS[1] + 1))
    axes = rng.uniform(0.02, 0.035, 3)
    axes[0] = min(axes[0], MAX_GRASP_WIDTH_M / 2.0)
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    radius = rng.uniform(0.75, 1.0, (n, 1))  # near the surface: fewer points hidden inside
    hull = trimesh.convex.convex_hull(direction * radius * axes)
    hull.apply_translation(-hull.center_mass)
    return hull


def _quat_down(normal: FloatArray) -> FloatArray:
    """(4,) the shortest rotation that turns the unit vector ``normal`` to -z."""
    quat = np.zeros(4)
    mujoco.mju_quatZ2Vec(quat, -np.asarray(normal, dtype=np.float64))  # z -> -normal ...
    mujoco.mju_negQuat(quat, quat)  # ... inverted: -normal -> z, i.e. normal -> -z
    return quat


def _rest_orientations(mesh: trimesh.Trimesh) -> tuple[FloatArray, FloatArray]:
    """(k, 4) quaternions (w, x, y, z) that rest the convex ``mesh`` on a plane, (k,) weights.

    A face is a stable base if the centre of mass (the origin) projects inside it. Each stable
    face turns its outward normal down; faces are weighted by area, so big flat sides come up
    most often. (trimesh's ``compute_stable_poses`` does this with drop probabilities, but needs
    networkx; settling in physics corrects any orientation that is only nearly stable.)"""
    tri = np.asarray(mesh.triangles)  # (f, 3, 3)
    normal = np.asarray(mesh.face_normals)
    q = np.einsum("fi,fi->f", normal, tri[:, 0])[:, None] * normal  # the origin projected
    inside = np.ones(len(tri), bool)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        edge = tri[:, b] - tri[:, a]
        inside &= np.einsum("fi,fi->f", np.cross(edge, q - tri[:, a]), normal) >= 0.0
    faces = np.flatnonzero(inside)
    weight = np.asarray(mesh.area_faces)[faces]
    quats = np.array([_quat_down(normal[f]) for f in faces])
    return quats, weight / weight.sum()


def _yaw(rng: np.random.Generator) -> FloatArray:
    half = rng.uniform(-np.pi, np.pi) / 2.0
    return np.array([np.cos(half), 0.0, 0.0, np.sin(half)])


def rest_quaternion(rng: np.random.Generator, prop: SpatialPropSpec) -> FloatArray:
    """(4,) a stable resting orientation of ``prop`` (drawn by its probability), turned by a
    random yaw about world z."""
    k = int(rng.choice(len(prop.rest_p), p=prop.rest_p))
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, _yaw(rng), prop.rest_quats[k])
    return out


_S = float(np.sqrt(0.5))
_UPRIGHT = [1.0, 0.0, 0.0, 0.0]
_ON_X, _ON_Y = [_S, 0.0, _S, 0.0], [_S, _S, 0.0, 0.0]  # the local z axis laid along x or along y
# Stable resting orientations of the primitives and how often each is drawn: boxes on any pair
# of faces, cylinders standing or lying, capsules lying (on a hemisphere they would roll over).
_PRIMITIVE_RESTS = {
    SpatialShape.BOX: (np.array([_UPRIGHT, _ON_X, _ON_Y]), np.array([0.5, 0.25, 0.25])),
    SpatialShape.CYLINDER: (np.array([_UPRIGHT, _ON_X]), np.array([0.6, 0.4])),
    SpatialShape.SPHERE: (np.array([_UPRIGHT]), np.array([1.0])),
    SpatialShape.CAPSULE: (np.array([_ON_X]), np.array([1.0])),
}


def sample_spatial_prop(rng: np.random.Generator, index: int) -> SpatialPropSpec:
    """One prop of a random kind and size; sizes are in a graspable range (see module doc)."""
    kinds = list(SHAPE_P)
    kind = kinds[int(rng.choice(len(kinds), p=np.array(list(SHAPE_P.values()))))]
    rgba = PALETTE[index % len(PALETTE)].copy()
    if kind is SpatialShape.BOX:
        size = np.array([rng.uniform(0.012, 0.032), rng.uniform(0.012, 0.032), rng.uniform(0.012, 0.045)])
    elif kind is SpatialShape.CYLINDER:
        size = np.array([rng.uniform(0.015, 0.032), rng.uniform(0.015, 0.045)])
    elif kind is SpatialShape.SPHERE:
        size = np.array([rng.uniform(0.018, 0.033)])
    elif kind is SpatialShape.CAPSULE:
        size = np.array([rng.uniform(0.012, 0.022), rng.uniform(0.015, 0.035)])
    else:
        mesh = random_hull(rng)
        quats, p = _rest_orientations(mesh)
        return SpatialPropSpec(kind, np.asarray(mesh.extents) / 2.0, mesh, quats, p, rgba)
    quats, p = _PRIMITIVE_RESTS[kind]
    return SpatialPropSpec(kind, size, primitive_mesh(kind, size), quats, p, rgba)


def add_spatial_prop(spec: mujoco.MjSpec, prop: SpatialPropSpec, name: str) -> None:
    """Add one prop body named ``name`` (free joint ``{name}_free``, geom ``name``) to ``spec``."""
    body = spec.worldbody.add_body(name=name)
    joint = body.add_freejoint(name=f"{name}_free")
    joint.damping[0] = OBJECT_FREE_DAMPING
    common = dict(
        name=name,
        rgba=list(prop.rgba),
        group=OBJECT_GROUP,
        friction=list(OBJECT_FRICTION),
        density=OBJECT_DENSITY_KG_M3,
        condim=OBJECT_CONDIM,
        solimp=list(OBJECT_SOLIMP),
    )
    g = mujoco.mjtGeom
    if prop.shape is SpatialShape.HULL:
        mesh = spec.add_mesh(name=f"{name}_mesh")
        mesh.uservert = np.asarray(prop.mesh.vertices, dtype=np.float64).ravel()
        mesh.userface = np.asarray(prop.mesh.faces, dtype=np.int32).ravel()
        body.add_geom(type=g.mjGEOM_MESH, meshname=f"{name}_mesh", **common)
        return
    kind = {
        SpatialShape.BOX: g.mjGEOM_BOX,
        SpatialShape.CYLINDER: g.mjGEOM_CYLINDER,
        SpatialShape.SPHERE: g.mjGEOM_SPHERE,
        SpatialShape.CAPSULE: g.mjGEOM_CAPSULE,
    }[prop.shape]
    size = np.zeros(3)
    size[: len(prop.size)] = prop.size
    body.add_geom(type=kind, size=size.tolist(), **common)
