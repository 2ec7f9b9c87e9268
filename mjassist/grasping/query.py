"""The query density M^Li(l) of one finger link on a novel scene (the paper's section II-B).

Each kernel is drawn by picking a scene feature v_i (uniformly), then a contact j of the link's
model with probability proportional to w_j N(r_i | r_j, sigma_r) (how well the feature's
curvature matches the contact's), and composing the link pose l = v_i o z_j. The kernel's weight
is that feature's total match, sum_j w_j N(r_i | r_j, sigma_r), so features whose curvature no
contact resembles (corners, for a pinch learnt on flat faces) contribute almost nothing.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from mjassist.arrays import FloatArray
from mjassist.checks import brief as _brief
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry import se2
from mjassist.grasping.contact_model import LinkContacts
from mjassist.grasping.kde import (
    DEFAULT_SIGMA_P_M,
    DEFAULT_SIGMA_THETA_RAD,
    MAX_SIGMA_R,
    MIN_SIGMA_M,
    PoseKDE,
    curvature_bandwidth,
)
from mjassist.perception.features import SurfaceFeatures

DEFAULT_KERNELS = 3000
MAX_KERNELS = 100_000
# The curvature descriptor tells flat faces (|r| < ~2/m), discs (30-70/m) and corners (> 100/m)
# apart; a bandwidth below ~20/m would make a pinch learnt on flat faces blind to every disc.
SIGMA_R_FLOOR = 20.0


@dataclass(frozen=True)
class QueryDensity:
    """M^Li(l) on one scene: a PoseKDE over the link's world pose (x, z, theta). ``mean_match``
    is the kernels' mean curvature match sum_j w_j exp(-(r_i - r_j)^2 / (2 sigma_r^2)) in [0, 1]:
    how much the scene's surfaces resemble the demonstrated contacts."""

    kde: PoseKDE
    sigma_r: float
    mean_match: float

    def __post_init__(self) -> None:
        if not isinstance(self.kde, PoseKDE):
            raise InvalidTypeError(f"kde must be a PoseKDE; got {type(self.kde).__name__}")
        object.__setattr__(self, "sigma_r", _sigma_r(self.sigma_r))
        m = self.mean_match
        if isinstance(m, bool | np.bool_) or not isinstance(m, numbers.Real) or not m >= 0.0 or m == np.inf:
            raise InvalidArgumentError(f"mean_match must be a finite number >= 0; got {_brief(m)}")

    @classmethod
    def build(
        cls,
        link: LinkContacts,
        features: SurfaceFeatures,
        rng: np.random.Generator,
        *,
        n_kernels: int = DEFAULT_KERNELS,
        sigma_p_m: float = DEFAULT_SIGMA_P_M,
        sigma_theta_rad: float = DEFAULT_SIGMA_THETA_RAD,
        sigma_r: float | None = None,
    ) -> QueryDensity:
        """``n_kernels`` in [1, ``MAX_KERNELS``]; ``sigma_r`` (1/m) defaults to the contacts' own
        curvature spread, at least ``SIGMA_R_FLOOR``."""
        if not isinstance(link, LinkContacts):
            raise InvalidTypeError(f"link must be LinkContacts; got {type(link).__name__}")
        if not isinstance(features, SurfaceFeatures):
            raise InvalidTypeError(f"features must be SurfaceFeatures; got {type(features).__name__}")
        if not isinstance(rng, np.random.Generator):
            raise InvalidTypeError(f"rng must be a numpy Generator; got {type(rng).__name__}")
        if isinstance(n_kernels, bool | np.bool_) or not isinstance(n_kernels, int | np.integer):
            raise InvalidTypeError(f"n_kernels must be an int in [1, {MAX_KERNELS}]; got {_brief(n_kernels)}")
        if not 1 <= n_kernels <= MAX_KERNELS:
            raise InvalidArgumentError(f"n_kernels must be in [1, {MAX_KERNELS}]; got {_brief(n_kernels)}")
        if len(features) == 0:
            raise InvalidArgumentError("the scene has no surface features to build a query density on")
        if not (np.all(np.isfinite(features.poses)) and np.all(np.isfinite(features.curvature))):
            raise InvalidArgumentError("the surface features hold NaN or inf (points, normals or curvature)")
        if sigma_r is None:
            sigma_r = curvature_bandwidth(link.curvature, link.weights, floor=SIGMA_R_FLOOR)
        else:
            sigma_r = _sigma_r(sigma_r)
        # match[i, j] = w_j N(r_i | r_j, sigma_r), up to a constant that cancels.
        dr = features.curvature[:, None] - link.curvature[None, :]
        match = link.weights[None, :] * np.exp(-0.5 * (dr / sigma_r) ** 2)
        total = match.sum(1)
        i = rng.integers(len(features), size=n_kernels)
        cdf = np.cumsum(match[i], axis=1)
        u = rng.random(n_kernels) * cdf[:, -1]
        j = np.minimum((cdf < u[:, None]).sum(1), len(link) - 1)
        centres = se2.compose(features.poses[i], link.link_in_feature[j])
        weights = total[i]
        if not weights.sum() > 0.0:
            raise InvalidArgumentError(
                "no scene feature's curvature resembles any of the link's contacts (all weights 0)"
            )
        kde = PoseKDE(centres, weights, sigma_p_m=sigma_p_m, sigma_theta_rad=sigma_theta_rad)
        return cls(kde, float(sigma_r), float(weights.mean()))

    def log_density(self, link_poses: FloatArray) -> FloatArray:
        """(m,) log M^Li at link poses (m, 3); -inf beyond every kernel's cut-off."""
        return self.kde.log_density(link_poses)

    def sample(self, rng: np.random.Generator, n: int) -> FloatArray:
        """(n, 3) link poses drawn from M^Li."""
        return self.kde.sample(rng, n).poses


def _sigma_r(value: object) -> float:
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise InvalidTypeError(f"sigma_r must be a real number (1/m); got {_brief(value)}")
    try:
        v = float(value)
    except OverflowError:  # an int beyond float range
        v = np.inf
    if not (np.isfinite(v) and MIN_SIGMA_M <= v <= MAX_SIGMA_R):
        raise InvalidArgumentError(
            f"sigma_r must be in [{MIN_SIGMA_M}, {MAX_SIGMA_R:g}] 1/m; got {_brief(value)}"
        )
    return v
