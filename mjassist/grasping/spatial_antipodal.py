"""The spatial baseline: a 3D antipodal grasp sampler, as GPD and Dex-Net sample grasps.

A sensed feature (point p1, outward normal n1) is picked and a closing direction drawn uniformly
inside its friction cone about the inward normal -n1; the nearest sensed point along it in the
point cloud is the facing surface p2 (normal n2 from the features near it). Flat pads seat flush
on both faces, so the hand closes along the faces' mean normal x = (n2 - n1) / |n2 - n1|, not
along the drawn ray: the pads are re-seated by casting from the midpoint of p1 and p2 along -x
and +x, which places both contacts on the line through the TCP and makes the aperture the
object's width there (a box's across two faces, whatever ray found them). The pair is antipodal
when both faces' normals lie within the cone of x. The approach axis is perpendicular to x:
the most downward one and rolls about x drawn within the approach prior. Then the shared
selection: best first, near-duplicates suppressed, the open hand's approach collision-checked.

No learning, no demonstration: the score is the pair's quality, the cosine of the larger of the
two cone angles. Candidates come from the sensed cloud and features alone; object ids are
ground truth for evaluation only.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from mjassist.arrays import FloatArray, IntArray
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry import se3
from mjassist.grasping.generate import as_generator, check_common
from mjassist.grasping.grasps import DEFAULT_MAX_TILT_RAD, OPENING_MARGIN_M, Method
from mjassist.grasping.select import DEFAULT_MAX_CANDIDATES, MAX_CHECKS_PER_CANDIDATE
from mjassist.grasping.spatial_filters import (
    DEFAULT_FRICTION,
    FEATURE_RAY_RADIUS_M,
    PREGRASP_M,
    RAY_RADIUS_M,
    SpatialCollisionChecker,
    approach_axes,
    approach_tilt,
    as_tree,
    cone_angles,
    grasp_poses,
    is_duplicate,
    max_roll_rad,
    nearest_normals,
    ray_hits,
)
from mjassist.grasping.spatial_grasps import SpatialGraspCandidate
from mjassist.perception.depth import PointCloud
from mjassist.perception.surface3d import SpatialFeatures
from mjassist.scene.spatial_scene import SpatialScene

DEFAULT_SAMPLES = 2000
DEFAULT_APPROACHES = 3  # per antipodal pair: the most downward approach and two rolls within the prior
SELF_SKIP_M = 0.003  # the drawn ray ignores points this near p1: its own face's neighbours (< 1 mm)


@dataclass(frozen=True)
class SpatialProposals:
    """m raw grasps: ``poses`` (m, 7) TCP, ``apertures_m`` (m,), ``contacts`` (m, 2, 3) left and
    right, ``scores`` (m,) higher is better, ``object_ids`` (m,) of the left contact
    (evaluation only, -1 for none)."""

    poses: FloatArray
    apertures_m: FloatArray
    contacts: FloatArray
    scores: FloatArray
    object_ids: IntArray

    def __len__(self) -> int:
        return len(self.poses)


@dataclass(frozen=True)
class SpatialGraspSet:
    """Ranked spatial candidates (best first) of one method on one scene, with how many
    proposals each stage removed (``counts``) and the wall time of generation, s."""

    candidates: tuple[SpatialGraspCandidate, ...]
    method: Method
    counts: dict[str, int] = field(default_factory=dict)
    generation_time_s: float = 0.0
    verification_time_s: float = 0.0

    def __len__(self) -> int:
        return len(self.candidates)

    def to_dict(self) -> dict[str, object]:
        """Plain data for JSON, the planar ``GraspSet.to_dict`` schema with the world named."""
        verified = [c.verification.ok for c in self.candidates if c.verification is not None]
        return {
            "world": "spatial",
            "method": self.method.value,
            "n_candidates": len(self.candidates),
            "n_verified": int(sum(verified)),
            "counts": dict(self.counts),
            "generation_time_s": self.generation_time_s,
            "verification_time_s": self.verification_time_s,
            "candidates": [{"rank": i, **c.to_dict()} for i, c in enumerate(self.candidates)],
        }

    def __iter__(self) -> Iterator[SpatialGraspCandidate]:
        return iter(self.candidates)

    def __getitem__(self, i: int) -> SpatialGraspCandidate:
        return self.candidates[i]

    @property
    def poses(self) -> FloatArray:
        """(n, 7) TCP poses, best first."""
        return np.array([c.pose for c in self.candidates]).reshape(-1, 7)


def _cone_directions(axes: FloatArray, half_angle_rad: float, rng: np.random.Generator) -> FloatArray:
    """(m, 3) unit directions uniform on the spherical caps of ``half_angle_rad`` about ``axes``."""
    m = len(axes)
    cos_t = 1.0 - rng.uniform(0.0, 1.0, m) * (1.0 - np.cos(half_angle_rad))
    phi = rng.uniform(0.0, 2.0 * np.pi, m)
    helper = np.where(np.abs(axes[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(axes, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(axes, u)
    sin_t = np.sqrt(1.0 - cos_t**2)[:, None]
    return cos_t[:, None] * axes + sin_t * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)


def antipodal_proposals(
    features: SpatialFeatures,
    cloud: PointCloud | FloatArray | None,
    rng: np.random.Generator,
    *,
    n_samples: int,
    n_approaches: int,
    max_tilt_rad: float,
    friction: float,
    min_aperture_m: float,
    max_aperture_m: float,
    counts: dict[str, int],
) -> SpatialProposals:
    """Sample ``n_samples`` feature-and-direction pairs; keep the antipodal ones whose aperture
    lies in [``min_aperture_m``, ``max_aperture_m``] and whose closing axis admits an approach
    within the prior; give each ``n_approaches`` approaches."""
    empty = SpatialProposals(
        np.zeros((0, 7)), np.zeros(0), np.zeros((0, 2, 3)), np.zeros(0), np.zeros(0, np.int64)
    )
    if len(features) == 0:
        return empty
    points = features.points if cloud is None else (cloud.points if isinstance(cloud, PointCloud) else cloud)
    radius = FEATURE_RAY_RADIUS_M if cloud is None else RAY_RADIUS_M
    tree, ftree = as_tree(points), cKDTree(features.points)
    cone = float(np.arctan(friction))

    def normals_at(p: FloatArray) -> tuple[FloatArray, IntArray]:
        return nearest_normals(ftree, features.normals, p)

    i = rng.integers(len(features), size=n_samples)
    p1, n1 = features.points[i], features.normals[i]
    d = _cone_directions(-n1, cone, rng)
    hit = ray_hits(
        tree, p1, d, radius_m=radius, min_distance_m=SELF_SKIP_M, max_distance_m=max_aperture_m / np.cos(cone)
    )
    n2, j2 = normals_at(np.where(hit.found[:, None], hit.points, 0.0))
    ok = hit.found & (j2 >= 0)
    counts["no_facing_surface"] = int((~ok).sum())
    x = n2 - n1
    norm = np.linalg.norm(x, axis=1)
    ok &= norm > 1e-6
    x = x / np.maximum(norm, 1e-12)[:, None]
    in_cone = np.all(cone_angles(x, n1, n2) <= cone, axis=1)
    counts["friction_cone"] = int((ok & ~in_cone).sum())
    ok &= in_cone
    roll_max = max_roll_rad(x, max_tilt_rad)
    counts["tilt"] = int((ok & np.isnan(roll_max)).sum())
    ok &= np.isfinite(roll_max)
    k = np.flatnonzero(ok)
    # Re-seat the pads on the line through the midpoint along x (see the module docstring).
    mid, x, roll_max = 0.5 * (p1[k] + hit.points[k]), x[k], roll_max[k]
    reach = 0.5 * max_aperture_m / np.cos(cone) + SELF_SKIP_M
    left = ray_hits(tree, mid, -x, radius_m=radius, max_distance_m=reach)
    right = ray_hits(tree, mid, x, radius_m=radius, max_distance_m=reach)
    c_left = mid - np.nan_to_num(left.distances_m)[:, None] * x
    c_right = mid + np.nan_to_num(right.distances_m)[:, None] * x
    nl, jl = normals_at(c_left)
    nr, jr = normals_at(c_right)
    seated = left.found & right.found & (jl >= 0) & (jr >= 0)
    counts["no_facing_surface"] += int((~seated).sum())
    angles = cone_angles(x, nl, nr)
    in_cone = np.all(angles <= cone, axis=1)
    counts["friction_cone"] += int((seated & ~in_cone).sum())
    aperture = np.nan_to_num(left.distances_m + right.distances_m)
    fits = (aperture >= min_aperture_m) & (aperture <= max_aperture_m)
    counts["aperture"] = int((seated & in_cone & ~fits).sum())
    keep = np.flatnonzero(seated & in_cone & fits)
    counts["antipodal"] = len(keep)
    if len(keep) == 0:
        return empty
    if isinstance(cloud, PointCloud):
        left_object = cloud.object_id[left.indices[keep]]
    else:
        left_object = features.object_id[jl[keep]]
    # Per pair: roll 0 (the most downward approach) first, then rolls drawn within the prior.
    rolls = rng.uniform(-1.0, 1.0, (len(keep), n_approaches)) * roll_max[keep, None]
    rolls[:, 0] = 0.0
    rep = np.repeat(np.arange(len(keep)), n_approaches)
    xs = x[keep][rep]
    tcp = 0.5 * (c_left[keep] + c_right[keep])[rep]
    poses = grasp_poses(xs, approach_axes(xs, rolls.ravel()), tcp)
    contacts = np.stack([c_left[keep], c_right[keep]], 1)[rep]
    scores = np.cos(np.max(angles[keep], axis=1))[rep]
    return SpatialProposals(poses, aperture[keep][rep], contacts, scores, left_object[rep].astype(np.int64))


def select_spatial(
    scene: SpatialScene,
    proposals: SpatialProposals,
    method: Method,
    *,
    max_candidates: int = DEFAULT_MAX_CANDIDATES,
    collision: bool = True,
    pregrasp_distance_m: float = PREGRASP_M,
    max_checks: int | None = None,
) -> tuple[list[SpatialGraspCandidate], dict[str, int]]:
    """Best-first greedy selection (ties: the less tilted approach first): skip near-duplicates
    of what was kept, then (``collision``) poses whose open hand penetrates the scene anywhere
    on its approach from ``pregrasp_distance_m`` back. At most ``max_checks`` proposals (default
    ``MAX_CHECKS_PER_CANDIDATE * max_candidates``) are collision-checked."""
    counts = {"proposed": len(proposals), "duplicate": 0, "collision": 0, "checked": 0}
    if len(proposals) == 0:
        counts["kept"] = 0
        return [], counts
    rotations = se3.rotation_matrix(proposals.poses)
    tilt = approach_tilt(-rotations[:, :, 2])
    order = np.lexsort((tilt, -proposals.scores))
    checker = SpatialCollisionChecker(scene) if collision else None
    hand = scene.hand
    budget = MAX_CHECKS_PER_CANDIDATE * max_candidates if max_checks is None else max_checks
    opened = np.minimum(proposals.apertures_m + 2.0 * OPENING_MARGIN_M, hand.max_aperture_m)
    kept: list[int] = []
    kept_poses = np.zeros((max_candidates, 7))
    kept_rotations = np.zeros((max_candidates, 3, 3))

    def duplicate(i: int) -> bool:
        n = len(kept)
        return n > 0 and bool(
            is_duplicate(
                kept_poses[:n], proposals.poses[i], rotations=kept_rotations[:n], rotation=rotations[i]
            ).any()
        )

    at = 0
    # Collision checks run in blocks down the ranking (one batched sweep per block: the hand is
    # set ~25 us a pose, a Python round trip per candidate would cost more than the checks).
    while at < len(order) and len(kept) < max_candidates and counts["checked"] < budget:
        want = max_candidates - len(kept)
        block: list[int] = []
        while at < len(order) and len(block) < min(max(2 * want, 16), budget - counts["checked"]):
            i = int(order[at])
            at += 1
            if duplicate(i):
                counts["duplicate"] += 1
            else:
                block.append(i)
        if not block:
            break
        hit = np.zeros(len(block), bool)
        if checker is not None:
            counts["checked"] += len(block)
            hit = checker.sweep_collides(
                proposals.poses[block], opened[block], distance_m=pregrasp_distance_m
            )
        for i, collides in zip(block, hit, strict=True):
            if len(kept) >= max_candidates:
                break
            if collides:
                counts["collision"] += 1
            elif duplicate(i):
                counts["duplicate"] += 1
            else:
                kept_poses[len(kept)], kept_rotations[len(kept)] = proposals.poses[i], rotations[i]
                kept.append(i)
    out = [
        SpatialGraspCandidate(
            proposals.poses[i].copy(),
            float(proposals.apertures_m[i]),
            proposals.contacts[i].copy(),
            float(proposals.scores[i]),
            method,
            object_id=int(proposals.object_ids[i]),
            hand=hand,
        )
        for i in kept
    ]
    counts["kept"] = len(out)
    return out, counts


def spatial_antipodal_grasps(
    scene: SpatialScene,
    features: SpatialFeatures,
    cloud: PointCloud | FloatArray | None = None,
    *,
    seed: int | np.random.Generator = 0,
    n_samples: int = DEFAULT_SAMPLES,
    n_approaches: int = DEFAULT_APPROACHES,
    max_candidates: int = DEFAULT_MAX_CANDIDATES,
    max_tilt_rad: float = DEFAULT_MAX_TILT_RAD,
    friction: float = DEFAULT_FRICTION,
    collision: bool = True,
    max_checks: int | None = None,
) -> SpatialGraspSet:
    """Ranked antipodal candidate grasps on ``scene`` from its sensed ``features`` (n,) and the
    sensed ``cloud`` they came from (a ``PointCloud`` or its (k, 3) points; None searches the
    features' own points, 4 mm apart, with a wider ray). ``friction`` is the mu of the cone test
    (default 0.5, half the pads'); ``collision=False`` skips the MuJoCo check (for studies of
    the sampler alone)."""
    check_common(n_samples, max_candidates, max_tilt_rad, friction)
    if not isinstance(scene, SpatialScene):
        raise InvalidTypeError(f"scene must be a SpatialScene; got {type(scene).__name__}")
    if not isinstance(features, SpatialFeatures):
        raise InvalidTypeError(f"features must be SpatialFeatures; got {type(features).__name__}")
    if not 1 <= n_approaches <= 32:
        raise InvalidArgumentError(f"n_approaches must be in [1, 32]; got {n_approaches}")
    rng = as_generator(seed)
    t0 = time.perf_counter()
    hand = scene.hand
    counts: dict[str, int] = {"sampled": n_samples}
    proposals = antipodal_proposals(
        features,
        cloud,
        rng,
        n_samples=n_samples,
        n_approaches=n_approaches,
        max_tilt_rad=max_tilt_rad,
        friction=friction,
        min_aperture_m=hand.min_aperture_m,
        max_aperture_m=hand.max_aperture_m - 2.0 * OPENING_MARGIN_M,
        counts=counts,
    )
    candidates, selected = select_spatial(
        scene,
        proposals,
        Method.ANTIPODAL,
        max_candidates=max_candidates,
        collision=collision,
        max_checks=max_checks,
    )
    return SpatialGraspSet(tuple(candidates), Method.ANTIPODAL, counts | selected, time.perf_counter() - t0)
