"""Candidate grasps on a novel scene from the contact model (the paper's section III-B).

A link pose is sampled from one link's query density; the hand's orientation is that link's;
the closing line through the link then meets the sensed surface at the link's own face and at
the facing surface, which places both fingertips, the TCP midway and the aperture. A grasp is
scored by both links' query densities, log M^L(l_left) + log M^R(l_right). Before the collision
check an approach prior keeps hands that come from above; beyond the paper, a friction-cone test
drops grasps whose contact normals tilt off the closing axis (near corners), which is where the
query density alone verified worst.
"""

from __future__ import annotations

import numbers
import time
from collections.abc import Sequence

import numpy as np

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry.space import SE2
from mjassist.grasping.closing import closing_contacts, cone_angles
from mjassist.grasping.contact_model import ContactModel
from mjassist.grasping.grasps import (
    DEFAULT_MAX_TILT_RAD,
    GraspCandidate,
    Method,
    closing_axis,
    fingertip_centres,
    tilt_ok,
)
from mjassist.grasping.query import DEFAULT_KERNELS, QueryDensity
from mjassist.grasping.select import DEFAULT_MAX_CANDIDATES, GraspSet, Proposals, proposals_from_lines, select
from mjassist.hands.hand import Hand
from mjassist.perception.features import SurfaceFeatures
from mjassist.scene.scene import Scene

DEFAULT_SAMPLES = 2000
OVERSAMPLE = 4
DEFAULT_FRICTION = 0.8  # assumed for the cone test; below the fingertips' 1.5, to keep a margin


def as_generator(seed: int | np.random.Generator) -> np.random.Generator:
    """A Generator from a non-negative int seed or a Generator (used as is)."""
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or int(seed) < 0:
        raise InvalidTypeError(f"seed must be a non-negative int or a numpy Generator; got {seed!r}")
    return np.random.default_rng(int(seed))


def check_common(n_samples: int, max_candidates: int, max_tilt_rad: float, friction: float | None) -> None:
    if not 1 <= n_samples <= 100_000:
        raise InvalidArgumentError(f"n_samples must be in [1, 100000]; got {n_samples}")
    if not 1 <= max_candidates <= 1000:
        raise InvalidArgumentError(f"max_candidates must be in [1, 1000]; got {max_candidates}")
    if not (np.isfinite(max_tilt_rad) and 0.0 < max_tilt_rad <= np.pi):
        raise InvalidArgumentError(f"max_tilt_rad must be in (0, pi]; got {max_tilt_rad}")
    if friction is not None and not (np.isfinite(friction) and friction > 0.0):
        raise InvalidArgumentError(f"friction must be > 0 (or None to skip the cone test); got {friction}")


def kde_proposals(
    features: SurfaceFeatures,
    densities: tuple[QueryDensity, QueryDensity],
    rng: np.random.Generator,
    *,
    n_samples: int,
    max_tilt_rad: float,
    friction: float | None,
    counts: dict[str, int],
    hand: Hand,
) -> Proposals:
    """Sample half the link poses from each link's density and complete each to a grasp of
    ``hand`` (its fingertip radius and aperture range)."""
    # The densities put most of their mass on hands that come from the side or below (a pinch
    # on a top face); sampling is cheap, so draw OVERSAMPLE times more and keep the upright.
    half = OVERSAMPLE * (n_samples // 2 + 1)
    links = np.concatenate([densities[0].sample(rng, half), densities[1].sample(rng, half)])
    is_left = np.arange(2 * half) < half
    upright = np.flatnonzero(tilt_ok(SE2.angle(links), max_tilt_rad))
    counts["tilt"] = 2 * half - len(upright)
    take = np.sort(rng.permutation(upright)[:n_samples])
    links, is_left = links[take], is_left[take]
    # From the left fingertip the other lies along +closing axis; from the right, along -.
    d = closing_axis(SE2.angle(links)) * np.where(is_left, 1.0, -1.0)[:, None]
    hits = closing_contacts(features, SE2.translation(links), d, hand=hand)
    counts["no_facing_surface"] = int((~hits.found).sum())
    keep = hits.found
    if friction is not None:
        angles = cone_angles(features, hits, d)
        in_cone = np.all(angles <= np.arctan(friction), axis=1)
        counts["friction_cone"] = int((keep & ~in_cone).sum())
        keep &= in_cone
    o, d, is_left = links[keep, :2], d[keep], is_left[keep]
    p = proposals_from_lines(
        o, d, hits.near_s[keep], hits.far_s[keep], is_left, np.zeros(int(keep.sum())), hand=hand
    )
    tips = fingertip_centres(p.poses, p.apertures_m)  # (m, 2, 2)
    links_lr = [np.concatenate([tips[:, k], p.poses[:, 2:]], -1) for k in range(2)]
    scores = densities[0].log_density(links_lr[0]) + densities[1].log_density(links_lr[1])
    return Proposals(p.poses, p.apertures_m, p.contacts, scores)


def generate_grasps(
    scene: Scene,
    features: SurfaceFeatures,
    contact_model: ContactModel,
    *,
    seed: int | np.random.Generator = 0,
    n_samples: int = DEFAULT_SAMPLES,
    n_kernels: int = DEFAULT_KERNELS,
    max_candidates: int = DEFAULT_MAX_CANDIDATES,
    max_tilt_rad: float = DEFAULT_MAX_TILT_RAD,
    friction: float | None = DEFAULT_FRICTION,
    verify: bool = False,
) -> GraspSet:
    """Ranked candidate grasps on ``scene`` from its sensed ``features`` and a contact model.

    ``friction`` sets the cone test (None: the paper's method without it). With ``verify`` each
    kept candidate is also executed in physics (see ``verify``); that costs ~20 ms each."""
    check_common(n_samples, max_candidates, max_tilt_rad, friction)
    if not isinstance(contact_model, ContactModel):
        raise InvalidTypeError(f"contact_model must be a ContactModel; got {type(contact_model).__name__}")
    rng = as_generator(seed)
    t0 = time.perf_counter()
    densities = (
        QueryDensity.build(contact_model.links[0], features, rng, n_kernels=n_kernels),
        QueryDensity.build(contact_model.links[1], features, rng, n_kernels=n_kernels),
    )
    counts: dict[str, int] = {}
    proposals = kde_proposals(
        features,
        densities,
        rng,
        n_samples=n_samples,
        max_tilt_rad=max_tilt_rad,
        friction=friction,
        counts=counts,
        hand=scene.hand,
    )
    candidates, selected = select(scene, features, proposals, Method.KDE, max_candidates=max_candidates)
    return finish(scene, candidates, Method.KDE, counts | selected, time.perf_counter() - t0, verify)


def finish(
    scene: Scene,
    candidates: Sequence[GraspCandidate],
    method: Method,
    counts: dict[str, int],
    generation_time_s: float,
    verify: bool,
) -> GraspSet:
    """Wrap up a generator's output, executing every candidate in physics if asked."""
    t_verify = 0.0
    if verify:
        from mjassist.grasping.verify import verify_grasps

        t1 = time.perf_counter()
        candidates = list(verify_grasps(scene, candidates))
        t_verify = time.perf_counter() - t1
    return GraspSet(tuple(candidates), method, dict(counts), generation_time_s, t_verify)
