"""From raw grasp proposals to a ranked, collision-free, diverse candidate set.

Every generator (the KDE method, the antipodal baseline) produces ``Proposals``; ``select``
ranks them by score, walks down the ranking suppressing near-duplicates of what it kept,
drops grasps whose sensed profile between the contacts has a notch (two objects side by side,
beyond the paper),
rejects poses where the open hand, swept along its approach from the pre-grasp pose, would
penetrate the scene in MuJoCo, and labels each kept grasp with the object its first fingertip meets.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mjassist.arrays import FloatArray
from mjassist.geometry.space import SE2
from mjassist.grasping.closing import enclosure_notch_m
from mjassist.grasping.grasps import CollisionChecker, GraspCandidate, Method, label_object
from mjassist.hands.hand import Hand
from mjassist.perception.features import SurfaceFeatures
from mjassist.scene.scene import Scene

DEFAULT_MAX_CANDIDATES = 40
CHECK_PREGRASP_M = 0.03  # the pre-grasp checked for collision when selecting (the reach plans 5 cm)
DUPLICATE_DISTANCE_M = 0.01
DUPLICATE_ANGLE_RAD = np.deg2rad(15.0)
MAX_NOTCH_M = 0.004  # a dip this deep between the contacts: probably two objects side by side
MAX_CHECKS_PER_CANDIDATE = 10  # collision checks budget: stop after this many per wanted candidate


@dataclass(frozen=True)
class Proposals:
    """m raw grasps: ``poses`` (m, 3) TCP, ``apertures_m`` (m,), ``contacts`` (m, 2, 2) left and
    right contact points, ``scores`` (m,) higher is better (-inf never kept)."""

    poses: FloatArray
    apertures_m: FloatArray
    contacts: FloatArray
    scores: FloatArray

    def __len__(self) -> int:
        return len(self.poses)

    def subset(self, mask: NDArray[np.bool_]) -> Proposals:
        return Proposals(self.poses[mask], self.apertures_m[mask], self.contacts[mask], self.scores[mask])

    @classmethod
    def empty(cls) -> Proposals:
        return cls(np.zeros((0, 3)), np.zeros(0), np.zeros((0, 2, 2)), np.zeros(0))


@dataclass(frozen=True)
class GraspSet:
    """Ranked candidates (best first) of one method on one scene, with how many proposals each
    stage removed (``counts``) and the wall time of generation without verification."""

    candidates: tuple[GraspCandidate, ...]
    method: Method
    counts: dict[str, int] = field(default_factory=dict)
    generation_time_s: float = 0.0
    verification_time_s: float = 0.0

    def __len__(self) -> int:
        return len(self.candidates)

    def __iter__(self) -> Iterator[GraspCandidate]:
        return iter(self.candidates)

    def __getitem__(self, i: int) -> GraspCandidate:
        return self.candidates[i]

    @property
    def poses(self) -> FloatArray:
        """(n, 3) TCP poses, best first."""
        return np.array([c.pose for c in self.candidates]).reshape(-1, 3)

    def to_dict(self) -> dict[str, object]:
        """Plain data for JSON: method, counts, times and every candidate (rank = list order)."""
        verified = [c.verification.ok for c in self.candidates if c.verification is not None]
        return {
            "method": self.method.value,
            "n_candidates": len(self.candidates),
            "n_verified": int(sum(verified)),
            "counts": dict(self.counts),
            "generation_time_s": self.generation_time_s,
            "verification_time_s": self.verification_time_s,
            "candidates": [{"rank": i, **c.to_dict()} for i, c in enumerate(self.candidates)],
        }


def select(
    scene: Scene,
    features: SurfaceFeatures,
    proposals: Proposals,
    method: Method,
    *,
    max_candidates: int = DEFAULT_MAX_CANDIDATES,
    pregrasp_distance_m: float = CHECK_PREGRASP_M,
    max_checks: int | None = None,
) -> tuple[list[GraspCandidate], dict[str, int]]:
    """Best-first greedy selection; returns the candidates and counts of what was dropped.

    At most ``max_checks`` proposals (default ``MAX_CHECKS_PER_CANDIDATE * max_candidates``) are
    collision-checked: in clutter most of the ranking can collide, and each check sweeps the
    approach. Candidates are made for ``scene.hand``: their apertures must lie in its range."""
    hand = scene.hand
    counts = {"proposed": len(proposals), "duplicate": 0, "notch": 0, "collision": 0, "checked": 0}
    finite = np.isfinite(proposals.scores)
    counts["no_density"] = int((~finite).sum())
    p = proposals.subset(finite)
    order = np.argsort(-p.scores, kind="stable")
    checker = CollisionChecker(scene)
    kept: list[int] = []
    kept_poses = np.zeros((0, 3))
    budget = MAX_CHECKS_PER_CANDIDATE * max_candidates if max_checks is None else max_checks
    for i in order:
        if len(kept) >= max_candidates or counts["checked"] >= budget:
            break
        pose = p.poses[i]
        if len(kept_poses):
            dp = np.linalg.norm(SE2.translation(kept_poses) - SE2.translation(pose), axis=1)
            da = SE2.rotation_distance(kept_poses, pose)
            if np.any((dp < DUPLICATE_DISTANCE_M) & (da < DUPLICATE_ANGLE_RAD)):
                counts["duplicate"] += 1
                continue
        if enclosure_notch_m(features, p.contacts[i], float(SE2.angle(pose)), hand=hand) > MAX_NOTCH_M:
            counts["notch"] += 1
            continue
        counts["checked"] += 1
        probe = GraspCandidate(
            p.poses[i], float(p.apertures_m[i]), p.contacts[i], float(p.scores[i]), method, hand=hand
        )
        opened = probe.open_aperture_m
        if checker.first_collision(pose, opened, pregrasp_distance_m) is not None:
            counts["collision"] += 1
            continue
        kept.append(int(i))
        kept_poses = np.vstack([kept_poses, pose])
    data = scene.new_data()
    out = [
        GraspCandidate(
            p.poses[i].copy(),
            float(p.apertures_m[i]),
            p.contacts[i].copy(),
            float(p.scores[i]),
            method,
            object_id=label_object(scene, data, p.poses[i], float(p.apertures_m[i])),
            hand=hand,
        )
        for i in kept
    ]
    counts["kept"] = len(out)
    return out, counts


def proposals_from_lines(
    origins: FloatArray,
    directions: FloatArray,
    near_s: FloatArray,
    far_s: FloatArray,
    near_is_left: NDArray[np.bool_],
    scores: FloatArray,
    *,
    hand: Hand,
) -> Proposals:
    """Grasps whose fingertips touch at ``origins + s directions`` for s = near_s and far_s
    (all (m,) / (m, 2)): the near fingertip's centre sits a radius (``hand``'s) before the near
    contact, the far one's a radius beyond the far contact; the TCP is midway between them."""
    radius = hand.fingertip_radius_m
    near_pt = origins + near_s[:, None] * directions
    far_pt = origins + far_s[:, None] * directions
    near_c = near_pt - radius * directions
    far_c = far_pt + radius * directions
    left_c = np.where(near_is_left[:, None], near_c, far_c)
    right_c = np.where(near_is_left[:, None], far_c, near_c)
    closing = right_c - left_c
    theta = np.arctan2(closing[:, 1], closing[:, 0])
    poses = np.concatenate([(left_c + right_c) / 2.0, theta[:, None]], -1)
    apertures = np.linalg.norm(closing, axis=1)
    contacts = np.stack(
        [np.where(near_is_left[:, None], near_pt, far_pt), np.where(near_is_left[:, None], far_pt, near_pt)],
        1,
    )
    return Proposals(poses, apertures, contacts, np.asarray(scores, float))
