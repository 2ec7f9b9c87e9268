"""The baseline: a classic 2D antipodal grasp sampler, as GPD and Dex-Net sample grasps.

A surface feature is picked, a closing direction is drawn inside its friction cone (about its
inward normal), and the line from the feature along it meets the facing surface; the pair is
antipodal when that surface's normal also lies within the cone. No learning, no demonstration:
the score is the pair's quality, the cosine of the larger of the two cone angles. The same
approach prior, collision check and duplicate suppression as the KDE method then apply.
"""

from __future__ import annotations

import time

import numpy as np

from mjassist.grasping.closing import closing_contacts, cone_angles
from mjassist.grasping.generate import DEFAULT_FRICTION, DEFAULT_SAMPLES, as_generator, check_common, finish
from mjassist.grasping.grasps import DEFAULT_MAX_TILT_RAD, Method, tilt_ok
from mjassist.grasping.select import DEFAULT_MAX_CANDIDATES, GraspSet, Proposals, proposals_from_lines, select
from mjassist.hands.hand import Hand
from mjassist.perception.features import SurfaceFeatures
from mjassist.scene.scene import Scene

# The near contact is the picked feature itself: sought within this of one fingertip radius.
NEAR_SLACK_M = 0.001


def antipodal_proposals(
    features: SurfaceFeatures,
    rng: np.random.Generator,
    *,
    n_samples: int,
    max_tilt_rad: float,
    friction: float,
    counts: dict[str, int],
    hand: Hand,
) -> Proposals:
    """Sample ``n_samples`` feature-and-direction pairs and keep the antipodal, upright ones, as
    grasps of ``hand`` (its fingertip radius and aperture range)."""
    if len(features) == 0:
        return Proposals.empty()
    cone = np.arctan(friction)
    i = rng.integers(len(features), size=n_samples)
    angle = features.theta[i] + np.pi + rng.uniform(-cone, cone, n_samples)
    d = np.stack([np.cos(angle), np.sin(angle)], -1)
    # The hand's closing axis is d with the picked feature under the left fingertip, or -d with
    # it under the right one; at most one of the two comes from above when the prior is < 90 deg.
    theta_left = angle
    left_ok = tilt_ok(theta_left, max_tilt_rad)
    right_ok = tilt_ok(theta_left + np.pi, max_tilt_rad)
    upright = left_ok | right_ok
    counts["tilt"] = int((~upright).sum())
    i, d, near_is_left = i[upright], d[upright], left_ok[upright]
    radius = hand.fingertip_radius_m
    origins = features.points[i] - radius * d
    near_window = (radius - NEAR_SLACK_M, radius + NEAR_SLACK_M)
    hits = closing_contacts(features, origins, d, hand=hand, near_window_m=near_window)
    counts["no_facing_surface"] = int((~hits.found).sum())
    angles = cone_angles(features, hits, d)
    antipodal = hits.found & np.all(angles <= cone, axis=1)
    counts["friction_cone"] = int((hits.found & ~antipodal).sum())
    quality = np.cos(np.max(angles[antipodal], axis=1))
    k = antipodal
    return proposals_from_lines(
        origins[k], d[k], hits.near_s[k], hits.far_s[k], near_is_left[k], quality, hand=hand
    )


def antipodal_grasps(
    scene: Scene,
    features: SurfaceFeatures,
    *,
    seed: int | np.random.Generator = 0,
    n_samples: int = DEFAULT_SAMPLES,
    max_candidates: int = DEFAULT_MAX_CANDIDATES,
    max_tilt_rad: float = DEFAULT_MAX_TILT_RAD,
    friction: float = DEFAULT_FRICTION,
    verify: bool = False,
    max_checks: int | None = None,
) -> GraspSet:
    """Ranked antipodal candidate grasps on ``scene`` from its sensed ``features``.

    ``max_checks`` bounds the collision checks (see ``select``); an exhaustive oracle on
    ground-truth outlines raises it."""
    check_common(n_samples, max_candidates, max_tilt_rad, friction)
    rng = as_generator(seed)
    t0 = time.perf_counter()
    counts: dict[str, int] = {}
    proposals = antipodal_proposals(
        features,
        rng,
        n_samples=n_samples,
        max_tilt_rad=max_tilt_rad,
        friction=friction,
        counts=counts,
        hand=scene.hand,
    )
    candidates, selected = select(
        scene, features, proposals, Method.ANTIPODAL, max_candidates=max_candidates, max_checks=max_checks
    )
    return finish(scene, candidates, Method.ANTIPODAL, counts | selected, time.perf_counter() - t0, verify)
