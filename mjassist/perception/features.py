"""Surface features s = (p, theta, r) from range-scan points (the paper's section II-A).

Normals come from PCA over each point's neighbours (a scipy k-d tree), oriented toward the
viewpoint that saw the point. The curvature descriptor r is the signed curvature of a parabola
fitted to the neighbours in the point's (tangent, normal) frame: 1/rho on a disc of radius rho,
0 on a flat face, large on corners; positive where the surface is convex toward the sensor.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from mjassist.arrays import FloatArray, IntArray
from mjassist.errors import InvalidArgumentError
from mjassist.perception.sensing import RangeScan, range_scan
from mjassist.scene.scene import Scene

DEFAULT_RADIUS_M = 0.005
MAX_NEIGHBOURS = 32
MIN_NEIGHBOURS = 5


@dataclass(frozen=True)
class SurfaceFeatures:
    """n surface features. ``points`` (n, 2) world (x, z) m; ``theta`` (n,) outward normal angle,
    rad in (-pi, pi], so the normal is (cos theta, sin theta); ``curvature`` (n,) 1/m;
    ``viewpoint`` (n,) which scanner saw it. ``object_id`` (n,) is the object the ray hit, -1 for
    none: ground truth for evaluation only, never an input to grasp generation."""

    points: FloatArray
    theta: FloatArray
    curvature: FloatArray
    viewpoint: IntArray
    object_id: IntArray

    def __post_init__(self) -> None:
        n = len(self.points)
        if self.points.shape != (n, 2):
            raise InvalidArgumentError(f"points must have shape (n, 2); got {self.points.shape}")
        for name in ("theta", "curvature", "viewpoint", "object_id"):
            if getattr(self, name).shape != (n,):
                raise InvalidArgumentError(f"{name} must have shape ({n},); got {getattr(self, name).shape}")

    def __len__(self) -> int:
        return len(self.points)

    @property
    def normals(self) -> FloatArray:
        """(n, 2) unit outward normals in world (x, z)."""
        return np.stack([np.cos(self.theta), np.sin(self.theta)], -1)

    @property
    def poses(self) -> FloatArray:
        """(n, 3) feature frames v = (x, z, theta): first axis along the outward normal."""
        return np.concatenate([self.points, self.theta[:, None]], -1)

    def subset(self, mask: NDArray[np.bool_] | IntArray) -> SurfaceFeatures:
        return SurfaceFeatures(
            self.points[mask],
            self.theta[mask],
            self.curvature[mask],
            self.viewpoint[mask],
            self.object_id[mask],
        )


def estimate_features(
    scan: RangeScan, *, radius_m: float = DEFAULT_RADIUS_M, min_neighbours: int = MIN_NEIGHBOURS
) -> SurfaceFeatures:
    """Features at every scan point with at least ``min_neighbours`` within ``radius_m``
    (itself included); points with fewer (isolated grazing hits) are dropped."""
    if not (np.isfinite(radius_m) and 5e-4 <= radius_m <= 0.05):
        raise InvalidArgumentError(f"radius_m must be in [0.0005, 0.05] m; got {radius_m}")
    if not 3 <= min_neighbours <= MAX_NEIGHBOURS:
        raise InvalidArgumentError(f"min_neighbours must be in [3, {MAX_NEIGHBOURS}]; got {min_neighbours}")
    pts = scan.points
    if len(pts) == 0:
        return SurfaceFeatures(
            np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros(0, np.int64), np.zeros(0, np.int64)
        )
    k = min(MAX_NEIGHBOURS, len(pts))
    dist, idx = cKDTree(pts).query(pts, k=k, distance_upper_bound=radius_m)
    dist, idx = dist.reshape(len(pts), k), idx.reshape(len(pts), k)
    valid = np.isfinite(dist)  # (n, k)
    count = valid.sum(1)
    keep = count >= min_neighbours
    idx = np.where(valid, idx, 0)
    w = valid.astype(np.float64)
    nbr = pts[idx]  # (n, k, 2)
    mean = (w[..., None] * nbr).sum(1) / count[:, None]
    d = (nbr - mean[:, None, :]) * w[..., None]
    cov = np.einsum("nki,nkj->nij", d, d) / count[:, None, None]
    _, vecs = np.linalg.eigh(cov)  # ascending eigenvalues: column 0 is the normal direction
    normal = vecs[:, :, 0]
    to_sensor = scan.viewpoints[scan.viewpoint] - pts
    normal *= np.where(np.einsum("ni,ni->n", normal, to_sensor) < 0.0, -1.0, 1.0)[:, None]
    tangent = np.stack([-normal[:, 1], normal[:, 0]], -1)
    curvature = _parabola_curvature(nbr - pts[:, None, :], w, tangent, normal)
    theta = np.arctan2(normal[:, 1], normal[:, 0])
    ok = keep & np.isfinite(curvature)
    return SurfaceFeatures(
        pts[ok].copy(),
        theta[ok],
        curvature[ok],
        scan.viewpoint[ok].copy(),
        scan.object_id[ok].copy(),
    )


def _parabola_curvature(
    rel: FloatArray, w: FloatArray, tangent: FloatArray, normal: FloatArray
) -> FloatArray:
    """Fit h = a + b s + c s^2 to neighbours (weights w) in each point's frame; return -2c (1/m)."""
    s = np.einsum("nki,ni->nk", rel, tangent)
    h = np.einsum("nki,ni->nk", rel, normal)
    A = np.stack([np.ones_like(s), s, s * s], -1) * np.sqrt(w)[..., None]  # (n, k, 3)
    y = h * np.sqrt(w)
    AtA = np.einsum("nki,nkj->nij", A, A)
    Aty = np.einsum("nki,nk->ni", A, y)
    # Neighbours all on one side or bunched at one s leave the fit ill-posed: no descriptor.
    good = np.linalg.cond(AtA) < 1e12
    coef = np.full((len(s), 3), np.nan)
    coef[good] = np.linalg.solve(AtA[good], Aty[good][..., None])[..., 0]
    return -2.0 * coef[:, 2]


def scan(
    scene: Scene,
    data: mujoco.MjData | None = None,
    *,
    radius_m: float = DEFAULT_RADIUS_M,
    angular_step_rad: float = 2e-3,
    range_noise_m: float = 0.0,
    rng: np.random.Generator | None = None,
) -> SurfaceFeatures:
    """Range-scan ``scene`` (at ``data``, default its settled state) and return its features."""
    points = range_scan(scene, data, angular_step_rad=angular_step_rad, range_noise_m=range_noise_m, rng=rng)
    return estimate_features(points, radius_m=radius_m)
