"""Kernel density on SE(3) x R^2: Kopicki et al.'s one-shot grasp KDE in the spatial world.

Each kernel j is ``N3(p | mu_p_j, sigma_p^2 I) * K(q | mu_q_j) * N2(k | mu_k_j, sigma_r^2 I)``
over position p (m), orientation q (a unit quaternion) and, optionally, the principal curvatures
k = (k1, k2) (1/m). The rotation kernel is ``K(q | mu) = exp(kappa (|q . mu| - 1)) / Z(kappa)``:
the absolute value makes q and -q one rotation, and for a small angle theta between q and mu
``|q . mu| = cos(theta / 2) ~ 1 - theta^2 / 8``, so ``kappa = 4 / sigma_rot^2`` gives a Gaussian
of std ``sigma_rot`` (rad) in the rotation angle. The density is with respect to Lebesgue measure
on R^3 (x R^2) times the uniform probability measure on SO(3): it integrates to 1, and a density
of 1 in rotation means "uniform". With |c| = |q . mu| distributed as (4/pi) sqrt(1 - c^2) on
[0, 1] for uniform q, the normaliser is ``Z = (2 / kappa) e^-kappa (I1(kappa) + L1(kappa))``
(modified Bessel and Struve functions).

This is the planar ``kde.PoseKDE`` with SE(2)'s von Mises kernel (one angle) replaced by its SO(3)
analogue; positions go through the pose-space layer (``space.SE3``), validation is shared.
Bandwidths default to Kopicki's: 5 mm and 0.14 rad.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree
from scipy.special import i1e, modstruve
from scipy.stats import vonmises_fisher

from mjassist.arrays import FloatArray
from mjassist.checks import brief
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry import se3
from mjassist.geometry.space import SE3
from mjassist.grasping.kde import (
    AUTO_CUTOFF_PAIRS,
    DEFAULT_CUTOFF_SIGMAS,
    MAX_ABS_CURVATURE_PER_M,
    MAX_ABS_POSITION_M,
    MAX_PAIRS,
    MAX_SAMPLES,
    MAX_SIGMA_R,
    IndexArray,
    Method,
    _bandwidth,
    _finite,
    _positive,
    _weights,
)

DEFAULT_SIGMA_P_M = 0.005  # Kopicki et al.'s position bandwidth
DEFAULT_SIGMA_ROT_RAD = 0.14  # Kopicki et al.'s rotation bandwidth (about 8 degrees)
AUTO_CUTOFF_VOLUMES = 32.0  # "auto" cuts off when kernels spread over this many cut-off balls
_STRUVE_MAX_KAPPA = 500.0  # beyond, e^-kappa (L1 - I1) is below 1e-200 of the rest: dropped


class SpatialSamples(NamedTuple):
    """Samples of a SpatialPoseKDE: ``poses`` (n, 7) (x, y, z, qw, qx, qy, qz) with w >= 0;
    ``curvature`` (n, 2) 1/m, or None when the KDE is on SE(3) only."""

    poses: FloatArray
    curvature: FloatArray | None


def log_rotation_normaliser(kappa: float) -> float:
    """log Z(kappa): the mean of exp(kappa (|q . mu| - 1)) over uniformly random rotations q."""
    scaled = float(i1e(kappa))  # e^-kappa I1(kappa)
    struve = float(np.exp(-kappa) * modstruve(1, kappa)) if kappa <= _STRUVE_MAX_KAPPA else scaled
    return float(np.log(2.0 / kappa) + np.log(scaled + struve))


def _poses7(arr: ArrayLike, name: str) -> FloatArray:
    """(n, 7) finite poses with unit quaternions (canonical w >= 0) and positions in range."""
    out = _finite(arr, name, (None, 7), "(n, 7) = (x, y, z, qw, qx, qy, qz)")
    norms = np.linalg.norm(out[:, 3:], axis=1)
    if out.size and np.abs(norms - 1.0).max() > 1e-6:
        worst = float(norms[np.argmax(np.abs(norms - 1.0))])
        raise InvalidArgumentError(
            f"{name} quaternions must be unit (norm 1 within 1e-6); got norm {worst:.6g}"
        )
    farthest = float(np.abs(SE3.translation(out)).max()) if out.size else 0.0
    if farthest > MAX_ABS_POSITION_M:
        raise InvalidArgumentError(
            f"{name} positions must be within +-{MAX_ABS_POSITION_M:g} m; got {farthest:.3g}"
        )
    canon = SE3.normalize(out)
    canon.setflags(write=False)
    return canon


def _curvatures(arr: ArrayLike, name: str, n: int | None) -> FloatArray:
    out = _finite(arr, name, (n, 2), f"({n if n is not None else 'n'}, 2) = (k1, k2)")
    if out.size and np.abs(out).max() > MAX_ABS_CURVATURE_PER_M:
        raise InvalidArgumentError(
            f"{name} must be within +-{MAX_ABS_CURVATURE_PER_M:g} 1/m; got {np.abs(out).max():.3g}"
        )
    return out


@dataclass(frozen=True, eq=False)
class SpatialPoseKDE:
    """n kernels: ``centres`` (n, 7) poses; ``weights`` (n,) >= 0, stored normalised to sum 1;
    ``curvature`` (n, 2) principal curvatures 1/m or None. Bandwidths: ``sigma_p_m`` position
    std (m), ``sigma_rot_rad`` rotation-angle std (rad; kappa = 4 / sigma^2), ``sigma_r`` curvature
    std (1/m, both curvatures; required iff curvature is given). ``cutoff_sigmas``: the cut-off
    path's radius in units of ``sigma_p_m``. Compared by identity."""

    centres: FloatArray
    weights: FloatArray
    curvature: FloatArray | None = None
    _: KW_ONLY
    sigma_p_m: float = DEFAULT_SIGMA_P_M
    sigma_rot_rad: float = DEFAULT_SIGMA_ROT_RAD
    sigma_r: float | None = None
    cutoff_sigmas: float = DEFAULT_CUTOFF_SIGMAS

    def __post_init__(self) -> None:
        centres = _poses7(self.centres, "centres")
        n = len(centres)
        object.__setattr__(self, "centres", centres)
        object.__setattr__(self, "weights", _weights(self.weights, n))
        object.__setattr__(self, "sigma_p_m", _bandwidth("sigma_p_m", self.sigma_p_m, 1.0, "m"))
        rot = _positive("sigma_rot_rad", self.sigma_rot_rad, 1e-4, np.pi, "rad")
        object.__setattr__(self, "sigma_rot_rad", rot)
        cut = _positive("cutoff_sigmas", self.cutoff_sigmas, 0.0, 50.0, "sigma_p")
        object.__setattr__(self, "cutoff_sigmas", cut)
        if self.curvature is None:
            if self.sigma_r is not None:
                raise InvalidArgumentError(f"sigma_r={self.sigma_r} given but curvature is None")
            return
        k = _curvatures(self.curvature, "curvature", n)
        k.setflags(write=False)
        object.__setattr__(self, "curvature", k)
        if self.sigma_r is None:
            raise InvalidArgumentError("sigma_r (1/m) is required with curvature")
        object.__setattr__(self, "sigma_r", _bandwidth("sigma_r", self.sigma_r, MAX_SIGMA_R, "1/m"))

    def __len__(self) -> int:
        return len(self.centres)

    @property
    def kappa(self) -> float:
        """The rotation kernel's concentration ``4 / sigma_rot_rad^2``."""
        return 4.0 / self.sigma_rot_rad**2

    @cached_property
    def _active(self) -> IndexArray:
        return np.flatnonzero(self.weights > 0.0)

    @cached_property
    def _log_norm(self) -> float:
        """Log normaliser of one kernel (the rotation part's exp(-kappa) is in its exponent)."""
        out = -1.5 * np.log(2.0 * np.pi * self.sigma_p_m**2) - log_rotation_normaliser(self.kappa)
        if self.sigma_r is not None:
            out -= np.log(2.0 * np.pi * self.sigma_r**2)
        return float(out)

    @cached_property
    def _kernels(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Active kernels' (position relative to the first centre (n, 3), quaternion (n, 4),
        curvature (n, 2) (zeros without), log weight (n,))."""
        k = self._active
        c = self.centres[k]
        r = np.zeros((len(k), 2)) if self.curvature is None else self.curvature[k]
        return SE3.translation(c) - self.centres[0, :3], c[:, 3:], r, np.log(self.weights[k])

    @cached_property
    def _tree(self) -> cKDTree:
        return cKDTree(self._kernels[0])

    def _log_terms(
        self, p: FloatArray, q: FloatArray, r: FloatArray, kp: FloatArray, kq: FloatArray, kr: FloatArray
    ) -> FloatArray:
        """Per (query, kernel) pair log kernel terms without normaliser and weight: rows broadcast."""
        out = -0.5 / self.sigma_p_m**2 * ((p - kp) ** 2).sum(-1)
        out += self.kappa * (np.abs((q * kq).sum(-1)) - 1.0)
        if self.sigma_r is not None:
            out -= 0.5 / self.sigma_r**2 * ((r - kr) ** 2).sum(-1)
        return out

    def _dense_chunk(self, p: FloatArray, q: FloatArray, r: FloatArray) -> FloatArray:
        kp, kq, kr, logw = self._kernels
        a = -0.5 / self.sigma_p_m**2 * ((p * p).sum(1)[:, None] - 2.0 * p @ kp.T + (kp * kp).sum(1)[None, :])
        a += self.kappa * (np.abs(q @ kq.T) - 1.0)
        if self.sigma_r is not None:
            a -= (
                0.5 / self.sigma_r**2 * ((r * r).sum(1)[:, None] - 2.0 * r @ kr.T + (kr * kr).sum(1)[None, :])
            )
        a += logw[None, :]
        peak = a.max(1)
        a -= peak[:, None]
        np.maximum(a, -700.0, out=a)  # terms below e^-700 of the peak are nil
        np.exp(a, out=a)
        return np.log(a.sum(1)) + peak

    def _cutoff_chunk(self, p: FloatArray, q: FloatArray, r: FloatArray) -> FloatArray:
        kp, kq, kr, logw = self._kernels
        pairs = cKDTree(p).sparse_distance_matrix(
            self._tree, self.cutoff_sigmas * self.sigma_p_m, output_type="ndarray"
        )
        i, j = pairs["i"].astype(np.intp), pairs["j"].astype(np.intp)
        logk = logw[j] + self._log_terms(p[i], q[i], r[i], kp[j], kq[j], kr[j])
        peak = np.full(len(p), -np.inf)
        np.maximum.at(peak, i, logk)
        total = np.bincount(i, weights=np.exp(logk - peak[i]), minlength=len(p))
        with np.errstate(divide="ignore"):
            return np.log(total) + peak

    def log_density(
        self, poses: ArrayLike, curvature: ArrayLike | None = None, *, method: Method = "auto"
    ) -> FloatArray:
        """Log density (m,) at ``poses`` (m, 7) and, iff the KDE has curvature, ``curvature``
        (m, 2) 1/m. ``method`` as in ``PoseKDE.log_density``: "dense" sums every kernel, "cutoff"
        only those within ``cutoff_sigmas * sigma_p_m`` in position (-inf where there are none),
        "auto" picks "cutoff" for many pairs over kernels spread wider than the cut-off."""
        x = _poses7(poses, "poses")
        m = len(x)
        if (curvature is None) != (self.curvature is None):
            has = "has" if self.curvature is not None else "has no"
            raise InvalidArgumentError(f"this KDE {has} curvature: pass curvature (m, 2) iff it does")
        r = np.zeros((m, 2)) if curvature is None else _curvatures(curvature, "curvature", m)
        if not isinstance(method, str) or method not in ("auto", "dense", "cutoff"):
            raise InvalidArgumentError(f"method must be 'auto', 'dense' or 'cutoff'; got {brief(method)}")
        n = len(self._active)
        if method == "auto":
            radius = self.cutoff_sigmas * self.sigma_p_m
            extent = np.ptp(self._kernels[0], axis=0) + 2.0 * radius
            sparse = extent.prod() > AUTO_CUTOFF_VOLUMES * (4.0 / 3.0) * np.pi * radius**3
            method = "cutoff" if n * m >= AUTO_CUTOFF_PAIRS and sparse else "dense"
        chunk = self._dense_chunk if method == "dense" else self._cutoff_chunk
        p = SE3.translation(x) - self.centres[0, :3]
        q = x[:, 3:]
        out, step = np.empty(m), max(1, MAX_PAIRS // max(1, n))
        for s in range(0, m, step):
            out[s : s + step] = chunk(p[s : s + step], q[s : s + step], r[s : s + step])
        return out + self._log_norm

    def density(
        self, poses: ArrayLike, curvature: ArrayLike | None = None, *, method: Method = "auto"
    ) -> FloatArray:
        """``exp(log_density(...))`` (m,), per m^3 and per unit of the uniform measure on SO(3)
        (and per (1/m)^2 with curvature)."""
        return np.exp(self.log_density(poses, curvature, method=method))

    def sample(
        self, rng: np.random.Generator, n: int, *, kernel_probabilities: FloatArray | None = None
    ) -> SpatialSamples:
        """n samples (0 <= n <= ``MAX_SAMPLES``): kernels by weight (or by
        ``kernel_probabilities``, (len,) >= 0, normalised here: a proposal for importance
        sampling, not this density), positions and curvatures from
        ``rng.normal``, rotations from scipy's von Mises-Fisher on S^3 about the identity,
        turned onto each centre (q = mu o x, exact: left multiplication is an isometry of S^3)
        and kept with probability 1 / (1 + exp(-2 kappa |x_w|)), which turns the vMF's
        exp(kappa x_w) + exp(-kappa x_w) on SO(3) into the kernel's exp(kappa |x_w|) exactly.
        Same seed, same samples."""
        if not isinstance(rng, np.random.Generator):
            raise InvalidTypeError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
        if isinstance(n, bool) or not isinstance(n, int | np.integer):
            raise InvalidTypeError(f"n must be an int; got {type(n).__name__}")
        if not 0 <= n <= MAX_SAMPLES:
            raise InvalidArgumentError(f"n must be in [0, MAX_SAMPLES = {MAX_SAMPLES}]; got {brief(n)}")
        p = self.weights
        if kernel_probabilities is not None:
            try:
                p = _weights(kernel_probabilities, len(self))
            except (InvalidArgumentError, InvalidTypeError) as err:
                raise type(err)(f"kernel_probabilities: {err}") from None
        k = rng.choice(len(self), size=n, p=p)
        xyz = rng.normal(self.centres[k, :3], self.sigma_p_m).reshape(n, 3)
        rot = self._rotations_about_identity(rng, n)
        quats = se3.quat_multiply(self.centres[k, 3:], rot).reshape(n, 4)
        poses = SE3.normalize(np.concatenate([xyz, quats], axis=1))
        if self.curvature is None or self.sigma_r is None:
            return SpatialSamples(poses, None)
        return SpatialSamples(poses, rng.normal(self.curvature[k], self.sigma_r).reshape(n, 2))

    def _rotations_about_identity(self, rng: np.random.Generator, n: int) -> FloatArray:
        """(n, 4) draws of the rotation kernel about the identity (see ``sample``)."""
        vmf = vonmises_fisher(np.array([1.0, 0.0, 0.0, 0.0]), self.kappa)
        out = np.empty((0, 4))
        while len(out) < n:
            draw = np.asarray(vmf.rvs(max(16, 2 * (n - len(out))), random_state=rng)).reshape(-1, 4)
            keep = rng.random(len(draw)) < 1.0 / (1.0 + np.exp(-2.0 * self.kappa * np.abs(draw[:, 0])))
            out = np.concatenate([out, draw[keep]])
        return out[:n]
