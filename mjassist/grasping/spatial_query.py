"""The query density M^Li(l) of one pad on a novel spatial scene (Kopicki et al., in SE(3)).

As in the plane (``query``): each kernel picks a sensed scene feature v_i uniformly, then a
contact j of the pad's model with probability proportional to w_j N2(k_i | k_j, sigma_r) (how
well the feature's principal curvatures match the contact's), and composes the pad pose
l = v_i o z_j. The kernel's weight is the feature's total match sum_j w_j N2(k_i | k_j, sigma_r),
so surfaces unlike every demonstrated contact contribute almost nothing. The model's contacts
carry both frames of each demonstrated feature (the pi ambiguity about the normal) and spread
frames of umbilic features about the normal, so one frame per scene feature is enough.
Kopicki et al. use 5000 kernels per link.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mjassist.arrays import FloatArray
from mjassist.checks import brief
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry import se3
from mjassist.grasping.kde import curvature_bandwidth
from mjassist.grasping.query import MAX_KERNELS, SIGMA_R_FLOOR, _sigma_r
from mjassist.grasping.spatial_kde import DEFAULT_SIGMA_P_M, DEFAULT_SIGMA_ROT_RAD, SpatialPoseKDE
from mjassist.perception.surface3d import SpatialFeatures

DEFAULT_KERNELS = 5000  # Kopicki et al.'s query kernels per link


class PadContacts(Protocol):
    """What a query density needs of one pad's contact model: ``pad_in_feature`` (n, 7) poses
    z_j of the pad in its feature's frame, ``curvature`` (n, 2) the features' (k1, k2) 1/m,
    ``weights`` (n,) summing to 1."""

    @property
    def pad_in_feature(self) -> FloatArray: ...

    @property
    def curvature(self) -> FloatArray: ...

    @property
    def weights(self) -> FloatArray: ...


@dataclass(frozen=True)
class SpatialQueryDensity:
    """M^Li(l) on one scene: a SpatialPoseKDE over the pad's world pose (7,). ``mean_match`` is
    the kernels' mean curvature match in [0, 1]: how much the scene resembles the contacts."""

    kde: SpatialPoseKDE
    sigma_r: float
    mean_match: float

    def __post_init__(self) -> None:
        if not isinstance(self.kde, SpatialPoseKDE):
            raise InvalidTypeError(f"kde must be a SpatialPoseKDE; got {type(self.kde).__name__}")
        object.__setattr__(self, "sigma_r", _sigma_r(self.sigma_r))
        m = self.mean_match
        if isinstance(m, bool | np.bool_) or not isinstance(m, numbers.Real) or not 0.0 <= m < np.inf:
            raise InvalidArgumentError(f"mean_match must be a finite number >= 0; got {brief(m)}")

    @classmethod
    def build(
        cls,
        pad: PadContacts,
        features: SpatialFeatures,
        rng: np.random.Generator,
        *,
        n_kernels: int = DEFAULT_KERNELS,
        sigma_p_m: float = DEFAULT_SIGMA_P_M,
        sigma_rot_rad: float = DEFAULT_SIGMA_ROT_RAD,
        sigma_r: float | None = None,
    ) -> SpatialQueryDensity:
        """``n_kernels`` in [1, ``MAX_KERNELS``]; ``sigma_r`` (1/m) defaults to the contacts' own
        curvature spread (the wider of k1's and k2's), at least ``SIGMA_R_FLOOR``."""
        if not isinstance(features, SpatialFeatures):
            raise InvalidTypeError(f"features must be SpatialFeatures; got {type(features).__name__}")
        if not isinstance(rng, np.random.Generator):
            raise InvalidTypeError(f"rng must be a numpy Generator; got {type(rng).__name__}")
        if isinstance(n_kernels, bool | np.bool_) or not isinstance(n_kernels, int | np.integer):
            raise InvalidTypeError(f"n_kernels must be an int in [1, {MAX_KERNELS}]; got {brief(n_kernels)}")
        if not 1 <= n_kernels <= MAX_KERNELS:
            raise InvalidArgumentError(f"n_kernels must be in [1, {MAX_KERNELS}]; got {brief(n_kernels)}")
        z = np.asarray(pad.pad_in_feature, dtype=np.float64)
        k_model = np.asarray(pad.curvature, dtype=np.float64)
        w = np.asarray(pad.weights, dtype=np.float64)
        if (
            z.ndim != 2
            or z.shape[1] != 7
            or k_model.shape != (len(z), 2)
            or w.shape != (len(z),)
            or not len(z)
        ):
            raise InvalidArgumentError(
                f"pad contacts must be pad_in_feature (n, 7), curvature (n, 2), weights (n,), n >= 1; "
                f"got {z.shape}, {k_model.shape}, {w.shape}"
            )
        if len(features) == 0:
            raise InvalidArgumentError("the scene has no surface features to build a query density on")
        if sigma_r is None:
            spread = [curvature_bandwidth(k_model[:, c], w, floor=SIGMA_R_FLOOR) for c in (0, 1)]
            sigma_r = max(spread)
        else:
            sigma_r = _sigma_r(sigma_r)
        # match[i, j] = w_j N2(k_i | k_j, sigma_r), up to a constant that cancels. Contacts that
        # share a curvature (the frames of one demonstrated feature, turned about its normal)
        # share a column: the match is computed per distinct curvature u with the group's total
        # weight, then a contact is drawn within the chosen group by weight. Exact, and ~24x
        # less work for a model of flat faces.
        uniq, inv = np.unique(k_model, axis=0, return_inverse=True)
        inv = inv.ravel()
        w_u = np.bincount(inv, weights=w, minlength=len(uniq))
        dk2 = ((features.curvatures[:, None, :] - uniq[None, :, :]) ** 2).sum(-1)
        match = w_u[None, :] * np.exp(-0.5 * dk2 / sigma_r**2)
        total = match.sum(1)
        i = rng.integers(len(features), size=n_kernels)
        cdf = np.cumsum(match[i], axis=1)
        u = np.minimum((cdf < (rng.random(n_kernels) * cdf[:, -1])[:, None]).sum(1), len(uniq) - 1)
        order = np.argsort(inv, kind="stable")
        cw = np.cumsum(w[order])
        group_end = np.cumsum(np.bincount(inv, minlength=len(uniq)))
        before = np.concatenate([[0.0], cw])[group_end - np.bincount(inv, minlength=len(uniq))]
        target = before[u] + rng.random(n_kernels) * w_u[u]
        pick = np.minimum(np.searchsorted(cw, target, side="right"), group_end[u] - 1)
        j = order[pick]
        centres = se3.compose(features.frames[i], z[j])
        weights = total[i]
        if not weights.sum() > 0.0:
            raise InvalidArgumentError("no scene feature's curvature resembles any of the pad's contacts")
        kde = SpatialPoseKDE(centres, weights, sigma_p_m=sigma_p_m, sigma_rot_rad=sigma_rot_rad)
        return cls(kde, float(sigma_r), float(weights.mean()))

    def log_density(self, pad_poses: FloatArray) -> FloatArray:
        """(m,) log M^Li at pad poses (m, 7); -inf beyond every kernel's cut-off."""
        return self.kde.log_density(pad_poses)

    def sample(self, rng: np.random.Generator, n: int, *, uniform_fraction: float = 0.0) -> FloatArray:
        """(n, 7) pad poses drawn from M^Li, or with ``uniform_fraction`` in [0, 1] from the
        defensive mixture (1 - f) M^Li + f U: U is M^Li's kernels with equal weights, so the
        draws also reach surfaces that resemble the contacts less (the kernels' scene features
        are spread uniformly over the sensed surface). Scores stay M^Li's."""
        f = uniform_fraction
        if isinstance(f, bool | np.bool_) or not isinstance(f, numbers.Real) or not 0.0 <= f <= 1.0:
            raise InvalidArgumentError(f"uniform_fraction must be a number in [0, 1]; got {brief(f)}")
        if f == 0.0:
            return self.kde.sample(rng, n).poses
        p = (1.0 - f) * self.kde.weights + f / len(self.kde)
        return self.kde.sample(rng, n, kernel_probabilities=p).poses
