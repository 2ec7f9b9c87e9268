"""Planar props: their shapes, how they are sampled, and how they are added to an ``MjSpec``.

Every prop is a prism of depth ``OBJECT_DEPTH_M`` along y, centred on the plane y = 0, on three
joints (slide-x, slide-z, hinge about -y) like the props of dm_control's planar manipulator, so
its body origin's world pose is exactly its joints' values ``(x, z, theta)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import mujoco
import numpy as np
import trimesh

from mjassist.arrays import FloatArray
from mjassist.geometry import se2

OBJECT_DEPTH_M = 0.04
OBJECT_DENSITY_KG_M3 = 400.0  # light wood: a 5 cm block weighs about 50 g
# condim 3 (sliding friction only): MuJoCo's noslip pass, which scene.xml turns on to stop
# stacked and leaning props creeping, leaves condim 4 and 6 contacts soft (measured).
OBJECT_FRICTION = (0.9, 0.005, 0.0001)
# Stiffer contacts than MuJoCo's default (0.9, 0.95): soft friction lets stacked and leaning
# props creep at ~2 mm/s; with (0.99, 0.999) creep falls below 0.3 mm/s (measured, seed 0).
OBJECT_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
# A little damping on the slides stands in for the planar rig's out-of-plane support. Hardly
# any on the hinge: a 50 g prop has ~1e-5 kg m^2 of inertia, so even 1e-3 N m s would overdamp
# its rotation and turn a topple that takes 0.2 s into a creep that takes minutes.
OBJECT_SLIDE_DAMPING = 0.002
OBJECT_HINGE_DAMPING = 3e-5  # N m s; a nudged disc (~3e-5 kg m^2 rolling) stops within ~1 s
OBJECT_GROUP = 0  # the range scanner sees group 0 (objects); 1 is the floor, 2-3 the gripper
DISC_OUTLINE_VERTICES = 64

PALETTE = np.array(
    [
        [0.86, 0.37, 0.34, 1.0],
        [0.35, 0.60, 0.85, 1.0],
        [0.95, 0.75, 0.30, 1.0],
        [0.45, 0.75, 0.45, 1.0],
        [0.65, 0.50, 0.80, 1.0],
        [0.90, 0.55, 0.20, 1.0],
        [0.40, 0.75, 0.75, 1.0],
        [0.80, 0.45, 0.60, 1.0],
    ]
)


class ShapeKind(StrEnum):
    """The kinds of prop; ``CUSTOM`` marks a user's object that is none of the others."""

    BOX = "box"
    DISC = "disc"
    POLYGON = "polygon"
    CUSTOM = "custom"


@dataclass(frozen=True)
class ObjectInfo:
    """One prop of a scene, after settling.

    ``size``: box (half_width, half_height) m; disc (radius,) m; polygon (circumradius,) m;
    custom: half extents (x, z) of the outline's bounding box in the body frame, m.
    ``outline_body``: (k, 2) counter-clockwise convex outline in the body frame (x, z), m
    (a disc's is a 64-gon). ``pose``: (3,) settled world pose (x, z, theta).
    """

    id: int
    name: str
    shape: ShapeKind
    size: FloatArray
    outline_body: FloatArray
    pose: FloatArray
    body_id: int
    geom_ids: tuple[int, ...]

    def outline_world(self, pose: FloatArray | None = None) -> FloatArray:
        """(k, 2) outline in the world for ``pose`` (default: the settled pose)."""
        x, z, theta = self.pose if pose is None else pose
        c, s = np.cos(theta), np.sin(theta)
        R = np.array([[c, -s], [s, c]])
        return self.outline_body @ R.T + np.array([x, z])


@dataclass(frozen=True)
class PropSpec:
    """What to build for one procedural prop (before it is placed)."""

    shape: ShapeKind
    size: FloatArray
    outline_body: FloatArray  # (k, 2) CCW
    rgba: FloatArray = field(default_factory=lambda: PALETTE[0].copy())

    @property
    def bounding_radius(self) -> float:
        return float(np.max(np.linalg.norm(self.outline_body, axis=1)))

    @property
    def half_width(self) -> float:
        return float(np.max(np.abs(self.outline_body[:, 0])))


def box_outline(half_width: float, half_height: float) -> FloatArray:
    """(4, 2) CCW corners of an axis-aligned rectangle centred at the origin."""
    w, h = half_width, half_height
    return np.array([[-w, -h], [w, -h], [w, h], [-w, h]])


def disc_outline(radius: float, n: int = DISC_OUTLINE_VERTICES) -> FloatArray:
    angles = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return radius * np.stack([np.cos(angles), np.sin(angles)], -1)


def random_convex_polygon(rng: np.random.Generator, radius: float) -> FloatArray:
    """(k, 2) CCW convex polygon, 5-7 vertices on a circle of ``radius`` with jittered angles,
    re-centred on its area centroid so the body origin is the centre of mass."""
    k = int(rng.integers(5, 8))
    base = np.linspace(0.0, 2.0 * np.pi, k, endpoint=False)
    angles = np.sort(base + rng.uniform(-0.35, 0.35, k) * (2.0 * np.pi / k) + rng.uniform(0, 2 * np.pi))
    pts = radius * np.stack([np.cos(angles), np.sin(angles)], -1)
    return pts - polygon_centroid(pts)


def polygon_centroid(pts: FloatArray) -> FloatArray:
    """Area centroid of a simple polygon (k, 2)."""
    x, y = pts[:, 0], pts[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2.0
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * area)


def sample_prop(rng: np.random.Generator, index: int) -> PropSpec:
    """One prop: rectangles (the paper's objects) most often, then discs and polygons.

    Sizes are drawn so every prop fits between the fingers (width <= 7 cm, max aperture 12 cm).
    """
    kinds = (ShapeKind.BOX, ShapeKind.DISC, ShapeKind.POLYGON)
    kind = kinds[int(rng.choice(len(kinds), p=[0.6, 0.2, 0.2]))]
    rgba = PALETTE[index % len(PALETTE)].copy()
    if kind is ShapeKind.BOX:
        half_width = rng.uniform(0.012, 0.035)
        half_height = rng.uniform(0.012, 0.045)
        return PropSpec(kind, np.array([half_width, half_height]), box_outline(half_width, half_height), rgba)
    if kind is ShapeKind.DISC:
        radius = rng.uniform(0.015, 0.032)
        return PropSpec(kind, np.array([radius]), disc_outline(radius), rgba)
    radius = rng.uniform(0.02, 0.034)
    return PropSpec(kind, np.array([radius]), random_convex_polygon(rng, radius), rgba)


def stable_face_angles(outline: FloatArray) -> FloatArray:
    """Body angles (rad) that rest the polygon on one of its faces stably: the face's outward
    normal points down and the centre of mass (the origin) lies above the face."""
    a, b = outline, np.roll(outline, -1, axis=0)
    edge = b - a
    normal = np.stack([edge[:, 1], -edge[:, 0]], -1)  # outward for a CCW outline
    foot = np.einsum("ki,ki->k", -a, edge) / np.einsum("ki,ki->k", edge, edge)
    stable = (foot > 0.05) & (foot < 0.95)
    angles = -np.pi / 2.0 - np.arctan2(normal[:, 1], normal[:, 0])
    return se2.angle_difference(angles[stable], 0.0)


def prism_mesh(outline: FloatArray, depth: float = OBJECT_DEPTH_M) -> trimesh.Trimesh:
    """A prism whose cross-section in the x-z plane is ``outline``, extruded along y."""
    k = len(outline)
    faces = np.array([[0, i, i + 1] for i in range(1, k - 1)])  # fan: the outline is convex
    # extrude_triangulation extrudes along +z; rotating +90 deg about x maps
    # (a, b, h) -> (a, -h, b): the outline lands in x-z and the extrusion along -y.
    T = trimesh.transformations.rotation_matrix(np.pi / 2.0, [1.0, 0.0, 0.0])
    T[1, 3] = depth / 2.0
    return trimesh.creation.extrude_triangulation(outline, faces, depth, transform=T)


def add_planar_joints(body: mujoco.MjsBody, prefix: str, slide_damping: float) -> None:
    """Slide-x, slide-z and hinge about -y, named ``{prefix}_x``, ``_z``, ``_theta``."""
    for suffix, jtype, axis in (
        ("x", mujoco.mjtJoint.mjJNT_SLIDE, (1.0, 0.0, 0.0)),
        ("z", mujoco.mjtJoint.mjJNT_SLIDE, (0.0, 0.0, 1.0)),
        ("theta", mujoco.mjtJoint.mjJNT_HINGE, (0.0, -1.0, 0.0)),
    ):
        joint = body.add_joint(name=f"{prefix}_{suffix}", type=jtype, axis=list(axis))
        joint.damping[0] = slide_damping if jtype == mujoco.mjtJoint.mjJNT_SLIDE else OBJECT_HINGE_DAMPING


def add_prop(spec: mujoco.MjSpec, prop: PropSpec, name: str) -> None:
    """Add one planar prop body (origin at world origin, pose = joint values) to ``spec``."""
    body = spec.worldbody.add_body(name=name)
    add_planar_joints(body, name, OBJECT_SLIDE_DAMPING)
    common = dict(
        name=name,
        rgba=list(prop.rgba),
        group=OBJECT_GROUP,
        friction=list(OBJECT_FRICTION),
        density=OBJECT_DENSITY_KG_M3,
        condim=3,
        solimp=list(OBJECT_SOLIMP),
    )
    half_depth = OBJECT_DEPTH_M / 2.0
    if prop.shape is ShapeKind.BOX:
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[prop.size[0], half_depth, prop.size[1]], **common)
    elif prop.shape is ShapeKind.DISC:
        # A cylinder's axis is its local z; R_x(-90 deg) points it along world y.
        s = np.sqrt(0.5)
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[prop.size[0], half_depth, 0.0],
            quat=[s, -s, 0.0, 0.0],
            **common,
        )
    else:
        mesh = prism_mesh(prop.outline_body)
        spec_mesh = spec.add_mesh(name=f"{name}_mesh")
        spec_mesh.uservert = np.asarray(mesh.vertices, dtype=np.float64).ravel()
        spec_mesh.userface = np.asarray(mesh.faces, dtype=np.int32).ravel()
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_mesh", **common)
