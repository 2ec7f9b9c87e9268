"""Kernel density on SE(2) x R: the one-shot grasp KDE of Kopicki et al. used by the contact model.

Each kernel j is a product ``N2(p | mu_p_j, sigma_p^2 I) * VonMises(theta | mu_theta_j, kappa) *
N1(r | mu_r_j, sigma_r^2)`` over position p = (x, z) (m), angle theta (rad) and, optionally, the
curvature descriptor r (1/m); ``kappa = 1 / sigma_theta^2``. The density ``sum_j w_j K_j`` is with
respect to Lebesgue measure on R^2 x (-pi, pi] (x R), so it integrates to 1, and theta and
theta + 2 pi are the same point. Without curvature the density lives on SE(2) only.

Evaluation is vectorised and chunked so at most ``MAX_PAIRS`` (query, kernel) pairs are in memory.
The cut-off path keeps only kernels within ``cutoff_sigmas * sigma_p_m`` of a query (scipy k-d
trees); it drops at most a fraction ``exp(-cutoff_sigmas^2 / 2)`` of each kernel's position mass
(3.4e-4 at 4 sigma) and gives -inf where no kernel is within the cut-off.

Inputs are validated where they enter: arrays of real numbers (no strings, bools or complex),
finite, positions within ``MAX_ABS_POSITION_M`` and curvatures within ``MAX_ABS_CURVATURE_PER_M``
(beyond them squared distances overflow), bandwidths in ranges that keep 1 / sigma^2 finite, and
at most ``MAX_SAMPLES`` samples per call.
"""

from __future__ import annotations

import numbers
from dataclasses import KW_ONLY, dataclass
from functools import cached_property
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree
from scipy.special import i0e

from mjassist.arrays import FloatArray
from mjassist.checks import brief as _brief
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry.se2 import wrap_angle
from mjassist.geometry.space import SE2

IndexArray = NDArray[np.intp]

DEFAULT_SIGMA_P_M = 0.005  # Kopicki et al.'s position bandwidth.
# ~8.6 deg (kappa ~ 44): the normal turns this much over one position bandwidth (5 mm) along a
# surface of 3 cm radius, so position and angle kernels are equally wide on typical objects.
DEFAULT_SIGMA_THETA_RAD = 0.15
DEFAULT_SIGMA_R_FLOOR = 1.0  # 1/m: radii of curvature beyond ~1 m are indistinguishable from flat.
DEFAULT_CUTOFF_SIGMAS = 4.0
MAX_PAIRS = 4_000_000  # (query, kernel) pairs per chunk: ~32 MB per float64 work array.
AUTO_CUTOFF_PAIRS = 250_000  # "auto" may use the cut-off path from this many n * m pairs on ...
AUTO_CUTOFF_AREAS = 32.0  # ... if the kernels spread over more than this many cut-off discs.
MIN_SIGMA_M = 1e-6  # narrowest sigma_p_m (m) and sigma_r (1/m): 1 / sigma^2 stays far from overflow
MAX_SIGMA_R = 1e9  # widest sigma_r, 1/m
MAX_ABS_POSITION_M = 1e3  # kernel centres and queries lie within +-1 km in x and z
MAX_ABS_CURVATURE_PER_M = 1e6  # curvature values lie within +-1e6 1/m (a 1 um radius)
MAX_SAMPLES = 1_000_000  # per ``sample`` call: 32 MB of poses and curvature

Method = Literal["auto", "dense", "cutoff"]
_BANDWIDTHS = frozenset({"sigma_p_m", "sigma_theta_rad", "sigma_r", "cutoff_sigmas"})


class PoseSamples(NamedTuple):
    """Samples of a PoseKDE: ``poses`` (n, 3) (x, z, theta), theta in (-pi, pi]; ``curvature`` (n,)
    1/m, or None when the KDE is on SE(2) only."""

    poses: FloatArray
    curvature: FloatArray | None


def _positive(name: str, value: object, lo: float, hi: float, unit: str) -> float:
    """``value`` as a float in (lo, hi]; bools and non-numbers are InvalidTypeError."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise InvalidTypeError(f"{name} must be a real number; got {type(value).__name__}")
    try:
        v = float(value)
    except OverflowError:  # an int beyond float range
        v = np.inf
    if not (np.isfinite(v) and lo < v <= hi):
        raise InvalidArgumentError(f"{name} must be in ({lo}, {hi}] {unit}; got {_brief(value)}")
    return v


def _bandwidth(name: str, value: object, hi: float, unit: str) -> float:
    """A bandwidth in [MIN_SIGMA_M, hi]: narrower ones make 1 / sigma^2 overflow."""
    v = _positive(name, value, 0.0, hi, unit)
    if v < MIN_SIGMA_M:
        raise InvalidArgumentError(
            f"{name} must be at least {MIN_SIGMA_M} {unit} (narrower kernels overflow); got {_brief(value)}"
        )
    return v


def _finite(arr: ArrayLike, name: str, shape: tuple[int | None, ...], want: str) -> FloatArray:
    """A read-only float64 copy of ``arr`` with ``shape`` (None: any length; described as
    ``want``), all finite. Strings, bools, complex and objects are InvalidTypeError."""
    try:
        given = np.asarray(arr)
    except (TypeError, ValueError) as exc:  # ragged nesting
        raise InvalidTypeError(f"{name} must be a float array of shape {want}; got {_brief(arr)}") from exc
    if given.dtype.kind not in "iuf":
        raise InvalidTypeError(
            f"{name} must be a float array of shape {want}; got {given.dtype} {_brief(arr)}"
        )
    fits = given.ndim == len(shape) and all(s in (None, g) for s, g in zip(shape, given.shape, strict=True))
    if not fits:
        raise InvalidArgumentError(f"{name} must have shape {want}; got {given.shape}")
    with np.errstate(over="ignore"):  # long doubles beyond float64 become inf, refused below
        out = np.array(given, dtype=np.float64)
    if not np.all(np.isfinite(out)):
        bad = np.count_nonzero(~np.isfinite(out))
        raise InvalidArgumentError(f"{name} must be finite; got {bad} NaN/inf of {out.size}")
    out.setflags(write=False)
    return out


def _poses(arr: ArrayLike, name: str, want: str) -> FloatArray:
    """(n, 3) finite poses with positions within MAX_ABS_POSITION_M."""
    out = _finite(arr, name, (None, 3), want)
    farthest = float(np.abs(SE2.translation(out)).max()) if out.size else 0.0
    if farthest > MAX_ABS_POSITION_M:
        raise InvalidArgumentError(
            f"{name} positions must be within +-{MAX_ABS_POSITION_M:g} m; got {farthest:.3g}"
        )
    return out


def _curvature(arr: ArrayLike, name: str, n: int | None, want: str) -> FloatArray:
    """(n,) finite curvature values within MAX_ABS_CURVATURE_PER_M."""
    out = _finite(arr, name, (n,), want)
    if out.size and np.abs(out).max() > MAX_ABS_CURVATURE_PER_M:
        raise InvalidArgumentError(
            f"{name} must be within +-{MAX_ABS_CURVATURE_PER_M:g} 1/m; got {np.abs(out).max():.3g}"
        )
    return out


def _weights(weights: ArrayLike, n: int) -> FloatArray:
    w = _finite(weights, "weights", (n,), f"({n},) to match the kernels")
    if np.any(w < 0.0):
        raise InvalidArgumentError(f"weights must be >= 0; got min {w.min():.3g}")
    with np.errstate(over="ignore"):  # an infinite sum is refused below
        total = w.sum()
    if not 0.0 < total < np.inf:
        raise InvalidArgumentError(
            f"weights must have a positive sum (at least one kernel), and a finite one; got {total}"
        )
    out = w / total
    out.setflags(write=False)
    return out


def curvature_bandwidth(
    curvature: ArrayLike, weights: ArrayLike | None = None, *, floor: float = DEFAULT_SIGMA_R_FLOOR
) -> float:
    """Silverman's rule on weighted curvature values (n,) 1/m: ``0.9 * min(sd, IQR / 1.34) *
    n_eff^(-1/5)`` with Kish's effective sample size ``n_eff = 1 / sum(w^2)`` (w normalised), the
    weighted sd and the weighted inter-quartile range; the IQR term is skipped when it is zero
    (most features on flat faces), and the result is at least ``floor`` (1/m)."""
    r = _curvature(curvature, "curvature", None, "(n,)")
    w = _weights(np.ones(len(r)) if weights is None else weights, len(r))
    floor = _positive("floor", floor, 0.0, np.inf, "1/m")
    mean = float(w @ r)
    sd = float(np.sqrt(w @ (r - mean) ** 2))
    order = np.argsort(r)
    cum = np.cumsum(w[order]) - 0.5 * w[order]
    q1, q3 = np.interp([0.25, 0.75], cum, r[order])
    spread = min(sd, (q3 - q1) / 1.34) if q3 > q1 else sd
    return max(floor, 0.9 * spread * float(np.sum(w * w)) ** 0.2)


@dataclass(frozen=True, eq=False)
class PoseKDE:
    """n kernels: ``centres`` (n, 3) poses (x, z, theta) m/rad; ``weights`` (n,) >= 0, stored
    normalised to sum 1; ``curvature`` (n,) 1/m or None (density on SE(2) only). Bandwidths:
    ``sigma_p_m`` position std (m), ``sigma_theta_rad`` (von Mises kappa = 1 / sigma^2), ``sigma_r``
    curvature std (1/m; required iff curvature is given, see ``from_data`` to estimate it).
    ``cutoff_sigmas`` is the cut-off path's radius in units of ``sigma_p_m``. Compared by identity."""

    centres: FloatArray
    weights: FloatArray
    curvature: FloatArray | None = None
    _: KW_ONLY
    sigma_p_m: float = DEFAULT_SIGMA_P_M
    sigma_theta_rad: float = DEFAULT_SIGMA_THETA_RAD
    sigma_r: float | None = None
    cutoff_sigmas: float = DEFAULT_CUTOFF_SIGMAS

    def __post_init__(self) -> None:
        centres = _poses(self.centres, "centres", "(n, 3) = (x, z, theta)").copy()
        n = len(centres)
        centres[:, 2] = wrap_angle(centres[:, 2])
        centres.setflags(write=False)
        object.__setattr__(self, "centres", centres)
        object.__setattr__(self, "weights", _weights(self.weights, n))
        object.__setattr__(self, "sigma_p_m", _bandwidth("sigma_p_m", self.sigma_p_m, 1.0, "m"))
        theta = _positive("sigma_theta_rad", self.sigma_theta_rad, 1e-4, np.pi, "rad")
        object.__setattr__(self, "sigma_theta_rad", theta)
        object.__setattr__(
            self, "cutoff_sigmas", _positive("cutoff_sigmas", self.cutoff_sigmas, 0.0, 50.0, "sigma_p")
        )
        if self.curvature is None:
            if self.sigma_r is not None:
                raise InvalidArgumentError(f"sigma_r={self.sigma_r} given but curvature is None")
            return
        r = _curvature(self.curvature, "curvature", n, f"({n},) to match the centres")
        object.__setattr__(self, "curvature", r)
        if self.sigma_r is None:
            raise InvalidArgumentError("sigma_r (1/m) is required with curvature; from_data estimates it")
        object.__setattr__(self, "sigma_r", _bandwidth("sigma_r", self.sigma_r, MAX_SIGMA_R, "1/m"))

    @classmethod
    def from_data(
        cls,
        centres: ArrayLike,
        weights: ArrayLike,
        curvature: ArrayLike | None = None,
        *,
        sigma_r_floor: float = DEFAULT_SIGMA_R_FLOOR,
        **bandwidths: float,
    ) -> PoseKDE:
        """A KDE whose ``sigma_r`` (when curvature is given) comes from ``curvature_bandwidth`` on
        the kernels' own weighted curvature values; other bandwidths pass through as keywords
        (``sigma_p_m``, ``sigma_theta_rad``, ``sigma_r``, ``cutoff_sigmas``)."""
        unknown = sorted(set(bandwidths) - _BANDWIDTHS)
        if unknown:
            raise InvalidTypeError(f"unknown PoseKDE option(s) {unknown}; choose from {sorted(_BANDWIDTHS)}")
        if curvature is not None and bandwidths.get("sigma_r") is None:
            bandwidths["sigma_r"] = curvature_bandwidth(curvature, weights, floor=sigma_r_floor)
        return cls(centres, weights, curvature, **bandwidths)  # type: ignore[arg-type]  # checked there

    def __len__(self) -> int:
        return len(self.centres)

    @property
    def kappa(self) -> float:
        """Von Mises concentration ``1 / sigma_theta_rad^2``."""
        return 1.0 / self.sigma_theta_rad**2

    @cached_property
    def _active(self) -> IndexArray:
        return np.flatnonzero(self.weights > 0.0)

    @cached_property
    def _tree(self) -> cKDTree:
        return cKDTree(self._kernel_columns[0][:, :2])

    @cached_property
    def _log_norm(self) -> float:
        """Log normaliser of one kernel, with the von Mises's ``kappa`` folded into cos - 1."""
        out = -np.log(2.0 * np.pi * self.sigma_p_m**2) - np.log(2.0 * np.pi * i0e(self.kappa))
        if self.sigma_r is not None:
            out -= 0.5 * np.log(2.0 * np.pi * self.sigma_r**2)
        return float(out)

    def _columns(self, poses: FloatArray, r: FloatArray | None) -> FloatArray:
        """(k, 5) rows (x, z, cos theta, sin theta, r): positions relative to the kernels' first
        centre (keeps the dense path's expanded squares well conditioned), r = 0 without curvature."""
        r = np.zeros(len(poses)) if r is None else r
        return np.column_stack([SE2.kernel_coordinates(poses, self.centres[0]), r])

    @cached_property
    def _kernel_columns(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Active kernels' columns (n, 5), per-column scales (5,) and log weights (n,)."""
        k = self._active
        r = None if self.curvature is None else self.curvature[k]
        scale_r = 0.0 if self.sigma_r is None else 1.0 / self.sigma_r**2
        scale = np.array([1.0 / self.sigma_p_m**2] * 2 + [self.kappa] * 2 + [scale_r])
        return self._columns(self.centres[k], r), scale, np.log(self.weights[k])

    def _dense_chunk(self, q: FloatArray) -> FloatArray:
        """log sum_j w_j K_j (c,) of query columns q (c, 5) minus the log normaliser. The exponent
        -(1/2) sum_d s_d (q_d - c_d)^2 (the von Mises's kappa (cos - 1) is this on the unit circle)
        is expanded into one matrix product."""
        cols, scale, logw = self._kernel_columns
        half_sq_q = 0.5 * (q * q) @ scale
        a = (q * scale) @ cols.T
        a += (logw - 0.5 * (cols * cols) @ scale)[None, :]
        a -= half_sq_q[:, None]
        peak = a.max(1)
        a -= peak[:, None]
        np.maximum(a, -700.0, out=a)  # terms below e^-700 of the peak are nil; exp is slow down there
        np.exp(a, out=a)
        return np.log(a.sum(1)) + peak

    def _cutoff_chunk(self, q: FloatArray) -> FloatArray:
        """Like ``_dense_chunk`` but over the (query, kernel) pairs within the cut-off only (-inf
        for a query with none): a per-query max (``np.maximum.at``) and sum (``np.bincount``)."""
        cols, scale, logw = self._kernel_columns
        pairs = cKDTree(q[:, :2]).sparse_distance_matrix(
            self._tree, self.cutoff_sigmas * self.sigma_p_m, output_type="ndarray"
        )
        i, j = pairs["i"].astype(np.intp), pairs["j"].astype(np.intp)
        logk = logw[j] - 0.5 * scale[0] * pairs["v"] ** 2
        logk += self.kappa * (q[i, 2] * cols[j, 2] + q[i, 3] * cols[j, 3] - 1.0)
        if self.curvature is not None:
            logk -= 0.5 * scale[4] * (q[i, 4] - cols[j, 4]) ** 2
        peak = np.full(len(q), -np.inf)
        np.maximum.at(peak, i, logk)
        total = np.bincount(i, weights=np.exp(logk - peak[i]), minlength=len(q))
        with np.errstate(divide="ignore"):
            return np.log(total) + peak

    def log_density(
        self, poses: ArrayLike, curvature: ArrayLike | None = None, *, method: Method = "auto"
    ) -> FloatArray:
        """Log density (m,) at ``poses`` (m, 3) (x, z, theta) and, iff the KDE has curvature,
        ``curvature`` (m,) 1/m. ``method``: "dense" sums every kernel; "cutoff" only those within
        ``cutoff_sigmas * sigma_p_m`` (-inf where there are none); "auto" picks "cutoff" when there
        are at least ``AUTO_CUTOFF_PAIRS`` kernel-query pairs and the kernels spread over an area
        (bounding box) of more than ``AUTO_CUTOFF_AREAS`` cut-off discs (so it can give -inf far from
        every kernel), else "dense"."""
        q = _poses(poses, "poses", "(m, 3) = (x, z, theta)")
        m = len(q)
        if (curvature is None) != (self.curvature is None):
            has = "has" if self.curvature is not None else "has no"
            raise InvalidArgumentError(f"this KDE {has} curvature: pass curvature (m,) iff it does")
        r = None if curvature is None else _curvature(curvature, "curvature", m, f"({m},) to match the poses")
        if not isinstance(method, str) or method not in ("auto", "dense", "cutoff"):
            raise InvalidArgumentError(f"method must be 'auto', 'dense' or 'cutoff'; got {_brief(method)}")
        n = len(self._active)
        if method == "auto":
            radius = self.cutoff_sigmas * self.sigma_p_m
            extent = np.ptp(self.centres[self._active, :2], axis=0) + 2.0 * radius
            sparse = extent.prod() > AUTO_CUTOFF_AREAS * np.pi * radius**2
            method = "cutoff" if n * m >= AUTO_CUTOFF_PAIRS and sparse else "dense"
        chunk_log_density = self._dense_chunk if method == "dense" else self._cutoff_chunk
        cols, out, step = self._columns(q, r), np.empty(m), max(1, MAX_PAIRS // n)
        for start in range(0, m, step):
            out[start : start + step] = chunk_log_density(cols[start : start + step])
        return out + self._log_norm

    def density(
        self, poses: ArrayLike, curvature: ArrayLike | None = None, *, method: Method = "auto"
    ) -> FloatArray:
        """``exp(log_density(...))`` (m,), in 1/(m^2 rad) (1/(m^2 rad (1/m)) with curvature)."""
        return np.exp(self.log_density(poses, curvature, method=method))

    def sample(self, rng: np.random.Generator, n: int) -> PoseSamples:
        """n samples (0 <= n <= ``MAX_SAMPLES``): kernels by weight (``rng.choice``), then positions
        and curvature from ``rng.normal`` and angles from ``rng.vonmises`` (wrapped to (-pi, pi]).
        Same seed, same samples."""
        if not isinstance(rng, np.random.Generator):
            raise InvalidTypeError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
        if isinstance(n, bool) or not isinstance(n, int | np.integer):
            raise InvalidTypeError(f"n must be an int; got {type(n).__name__}")
        if n < 0:
            raise InvalidArgumentError(f"n must be >= 0; got {_brief(n)}")
        if n > MAX_SAMPLES:
            raise InvalidArgumentError(f"n must be at most MAX_SAMPLES = {MAX_SAMPLES}; got {_brief(n)}")
        k = rng.choice(len(self), size=n, p=self.weights)
        xz = rng.normal(self.centres[k, :2], self.sigma_p_m)
        theta = wrap_angle(rng.vonmises(self.centres[k, 2], self.kappa))
        poses = np.concatenate([xz, theta[:, None]], -1).reshape(n, 3)
        if self.curvature is None or self.sigma_r is None:
            return PoseSamples(poses, None)
        return PoseSamples(poses, rng.normal(self.curvature[k], self.sigma_r))
