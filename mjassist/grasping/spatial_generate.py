"""Spatial grasp candidates from the contact model of one demonstration (Kopicki et al. in 3D).

Per scene: a query density per pad (``spatial_query``) built on the sensed features; left-pad
poses drawn from the left pad's density; along each drawn pose's closing axis the facing surface
is found in the sensed point cloud (never the true geoms) and the pads are seated on the two
surfaces through the midpoint (as the antipodal baseline does), which gives the aperture and the
TCP; the drawn orientation is kept, so the density chooses the approach. Then the friction-cone
test at both contacts (sensed normals), the aperture range, the approach prior (within 60 degrees
of top-down by default), and a score: the product of the pads' densities (the sum of their log
densities). The shared best-first selection (near-duplicates, collision of the open hand along
its approach with MuJoCo's collision) is ``spatial_antipodal.select_spatial``.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from scipy.spatial import cKDTree

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry import se3
from mjassist.grasping.grasps import DEFAULT_MAX_TILT_RAD, OPENING_MARGIN_M, Method
from mjassist.grasping.spatial_antipodal import (
    SELF_SKIP_M,
    SpatialGraspSet,
    SpatialProposals,
    select_spatial,
)
from mjassist.grasping.spatial_contact_model import SpatialContactModel
from mjassist.grasping.spatial_filters import (
    DEFAULT_FRICTION,
    RAY_RADIUS_M,
    as_tree,
    cone_angles,
    nearest_normals,
    ray_hits,
    tilt_ok,
)
from mjassist.grasping.spatial_query import DEFAULT_KERNELS, SpatialQueryDensity
from mjassist.perception.depth import PointCloud
from mjassist.perception.surface3d import SpatialFeatures
from mjassist.scene.spatial_scene import SpatialScene

DEFAULT_SAMPLES = 3000  # left-pad poses drawn per scene
DEFAULT_UNIFORM_FRACTION = 1.0  # of the draws from the query density's kernels chosen uniformly
DEFAULT_MAX_CANDIDATES = 40


def kde_proposals(
    scene: SpatialScene,
    features: SpatialFeatures,
    cloud: PointCloud,
    model: SpatialContactModel,
    rng: np.random.Generator,
    *,
    n_samples: int = DEFAULT_SAMPLES,
    n_kernels: int = DEFAULT_KERNELS,
    max_tilt_rad: float = DEFAULT_MAX_TILT_RAD,
    friction: float = DEFAULT_FRICTION,
    uniform_fraction: float = DEFAULT_UNIFORM_FRACTION,
    counts: dict[str, int] | None = None,
) -> SpatialProposals:
    """Raw KDE grasps (see the module docstring), unsorted; ``counts`` gets each filter's
    rejections."""
    counts = {} if counts is None else counts
    left_q = SpatialQueryDensity.build(model.pads[0], features, rng, n_kernels=n_kernels)
    right_q = SpatialQueryDensity.build(model.pads[1], features, rng, n_kernels=n_kernels)
    drawn = left_q.sample(rng, n_samples, uniform_fraction=uniform_fraction)
    counts["sampled"] = n_samples
    R = se3.rotation_matrix(drawn)
    x = R[:, :, 0]
    prior = tilt_ok(-R[:, :, 2], max_tilt_rad)
    counts["tilt"] = int((~prior).sum())
    tree, ftree = as_tree(cloud), cKDTree(features.points)
    hand = scene.hand
    max_open = hand.max_aperture_m - 2.0 * OPENING_MARGIN_M
    # The drawn left pad sits near a surface (within the density's 5 mm): cast from a little
    # behind it along the closing axis to the far surface, then seat both pads from the midpoint.
    start = drawn[:, :3] - 0.01 * x
    far = ray_hits(
        tree,
        start,
        x,
        radius_m=RAY_RADIUS_M,
        min_distance_m=0.01 + SELF_SKIP_M,
        max_distance_m=max_open + 0.02,
    )
    near = ray_hits(tree, start, x, radius_m=RAY_RADIUS_M, max_distance_m=0.02)
    found = prior & far.found & near.found
    counts["no_facing_surface"] = int((prior & ~found).sum())
    mid = start + 0.5 * (np.nan_to_num(near.distances_m) + np.nan_to_num(far.distances_m))[:, None] * x
    reach = 0.5 * max_open + SELF_SKIP_M
    left = ray_hits(tree, mid, -x, radius_m=RAY_RADIUS_M, max_distance_m=reach)
    right = ray_hits(tree, mid, x, radius_m=RAY_RADIUS_M, max_distance_m=reach)
    c_left = mid - np.nan_to_num(left.distances_m)[:, None] * x
    c_right = mid + np.nan_to_num(right.distances_m)[:, None] * x
    nl, jl = nearest_normals(ftree, features.normals, c_left)
    nr, jr = nearest_normals(ftree, features.normals, c_right)
    seated = found & left.found & right.found & (jl >= 0) & (jr >= 0)
    counts["no_facing_surface"] += int((found & ~seated).sum())
    cone = float(np.arctan(friction))
    in_cone = np.all(cone_angles(x, nl, nr) <= cone, axis=1)
    counts["friction_cone"] = int((seated & ~in_cone).sum())
    aperture = np.nan_to_num(left.distances_m + right.distances_m)
    fits = (aperture >= hand.min_aperture_m) & (aperture <= max_open)
    counts["aperture"] = int((seated & in_cone & ~fits).sum())
    keep = np.flatnonzero(seated & in_cone & fits)
    counts["kde"] = len(keep)
    tcp = 0.5 * (c_left[keep] + c_right[keep])
    poses = np.concatenate([tcp, drawn[keep, 3:]], axis=1)
    half = 0.5 * aperture[keep, None] * x[keep]
    left_pads = np.concatenate([tcp - half, drawn[keep, 3:]], axis=1)
    right_pads = np.concatenate([tcp + half, drawn[keep, 3:]], axis=1)
    scores = left_q.log_density(left_pads) + right_q.log_density(right_pads)
    finite = np.isfinite(scores)
    counts["outside_density"] = int((~finite).sum())
    k = keep[finite]
    return SpatialProposals(
        poses[finite],
        aperture[k],
        np.stack([c_left[k], c_right[k]], 1),
        scores[finite],
        cloud.object_id[left.indices[k]].astype(np.int64),
    )


def generate_spatial_grasps(
    scene: SpatialScene,
    features: SpatialFeatures,
    model: SpatialContactModel,
    cloud: PointCloud,
    *,
    seed: int | np.random.Generator = 0,
    n_samples: int = DEFAULT_SAMPLES,
    n_kernels: int = DEFAULT_KERNELS,
    max_candidates: int = DEFAULT_MAX_CANDIDATES,
    max_tilt_rad: float = DEFAULT_MAX_TILT_RAD,
    friction: float = DEFAULT_FRICTION,
    uniform_fraction: float = DEFAULT_UNIFORM_FRACTION,
    collision: bool = True,
) -> SpatialGraspSet:
    """Ranked KDE candidates (best first) on ``scene`` from its sensed ``features`` and
    ``cloud``: ``kde_proposals`` then ``select_spatial``. The same seed gives the same set."""
    for name, value, kind in (
        ("scene", scene, SpatialScene),
        ("features", features, SpatialFeatures),
        ("model", model, SpatialContactModel),
        ("cloud", cloud, PointCloud),
    ):
        if not isinstance(value, kind):
            raise InvalidTypeError(f"{name} must be a {kind.__name__}; got {type(value).__name__}")
    if isinstance(n_samples, bool) or not isinstance(n_samples, int) or not 1 <= n_samples <= 100_000:
        raise InvalidArgumentError(f"n_samples must be an int in [1, 100000]; got {n_samples!r}")
    t0 = time.perf_counter()
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    counts: dict[str, int] = {}
    proposals = kde_proposals(
        scene,
        features,
        cloud,
        model,
        rng,
        n_samples=n_samples,
        n_kernels=n_kernels,
        max_tilt_rad=max_tilt_rad,
        friction=friction,
        uniform_fraction=uniform_fraction,
        counts=counts,
    )
    candidates, selection = select_spatial(
        scene, proposals, Method.KDE, max_candidates=max_candidates, collision=collision
    )
    counts |= selection
    return SpatialGraspSet(tuple(candidates), Method.KDE, counts, time.perf_counter() - t0)


def verify_set(scene: SpatialScene, grasps: SpatialGraspSet) -> SpatialGraspSet:
    """``grasps`` with every candidate executed in physics (``spatial_verify``), timed."""
    from mjassist.grasping.spatial_verify import verify_spatial_grasps

    t0 = time.perf_counter()
    checked = verify_spatial_grasps(scene, list(grasps.candidates))
    return dataclasses.replace(
        grasps, candidates=tuple(checked), verification_time_s=time.perf_counter() - t0
    )
