"""3D surface features s = (p, frame, r) from a fused depth point cloud (the spatial world).

The cloud is thinned to an even spacing; at each kept point the neighbours within a radius in the
FULL cloud give a PCA tangent frame (normal = least-variance axis, oriented toward the cameras
by a vote of the neighbours, each for the side its own camera saw, so that one grazing view
cannot flip it) and a least-squares quadric h = a u^2 + b uv + c v^2 + d u + e v + f over it. The
quadric's gradient at the point refines the normal (PCA tilts on one-sided neighbourhoods) and its
second fundamental form gives the principal curvatures k1 >= k2 (convex positive) and the k1
direction. Everything is batched numpy: no Python loop over features.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from mjassist.arrays import FloatArray, IntArray
from mjassist.checks import brief, real
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry.se3 import quat_from_matrix
from mjassist.perception.depth import PointCloud

DEFAULT_SPACING_M = 0.004
DEFAULT_RADIUS_M = 0.008
MIN_NEIGHBOURS = 12  # the quadric has 6 coefficients: twice that keeps the fit overdetermined
MAX_NEIGHBOURS = 64  # ~ the points of an 8 mm disc seen by 2-3 cameras at 2.7 mm pixel pitch
# k1 and k2 closer than max(UMBILIC_ABS_PER_M, UMBILIC_REL * max(|k1|, |k2|)) count as equal:
# flat faces and spheres, where the k1 direction is noise.
UMBILIC_ABS_PER_M = 10.0
UMBILIC_REL = 0.25
# Condition number of the quadric's normal equations (in radius-scaled coordinates) above which
# the neighbours do not span the tangent plane (a strip along an edge, a few collinear points).
MAX_CONDITION = 1e5
# The quadric's normal may tilt from the PCA one by up to this much (deg): a one-sided patch on
# a 2 cm sphere's rim tilts PCA by ~10 degrees; edges tilt the fit by far more.
MAX_TILT_DEG = 25.0
# The normal's side is the neighbours' cameras' majority vote; a point is dropped unless it wins
# by this margin (|for - against| / count), i.e. 60 % of the votes: ties occur across creases.
MIN_VOTE_MARGIN = 0.2


@dataclass(frozen=True)
class SpatialFeatures:
    """n surface features in the world frame.

    ``points`` (n, 3) m; ``normals`` (n, 3) unit, outward (toward the sensor); ``curvatures``
    (n, 2) principal curvatures (k1, k2), k1 >= k2, 1/m, convex positive (a sphere of radius rho
    seen from outside has k1 = k2 = 1/rho, a flat face 0); ``k1_directions`` (n, 3) unit tangent
    along k1; ``frames`` (n, 7) poses (x, y, z, qw, qx, qy, qz) whose z axis is the normal and x
    axis the k1 direction. ``umbilic`` (n,) marks k1 ~= k2 (see ``UMBILIC_ABS_PER_M`` and
    ``UMBILIC_REL``): there the k1 direction is undefined, and x is set to a canonical tangent
    instead (world z projected on the tangent plane, world x where the normal is near vertical).
    The frame is ambiguous by a rotation of pi about the normal everywhere (x and -x are the same
    principal direction), and in its x axis wherever ``umbilic``. ``camera_id`` (n,) indexes the
    cloud's cameras; ``object_id`` (n,) (-1 for none) is ground truth for evaluation only.
    """

    points: FloatArray
    normals: FloatArray
    curvatures: FloatArray
    k1_directions: FloatArray
    frames: FloatArray
    umbilic: NDArray[np.bool_]
    camera_id: IntArray
    object_id: IntArray

    def __post_init__(self) -> None:
        n = len(self.points)
        for name, tail in (
            ("points", (3,)),
            ("normals", (3,)),
            ("curvatures", (2,)),
            ("k1_directions", (3,)),
            ("frames", (7,)),
            ("umbilic", ()),
            ("camera_id", ()),
            ("object_id", ()),
        ):
            shape = getattr(self, name).shape
            if shape != (n, *tail):
                raise InvalidArgumentError(f"{name} must have shape {(n, *tail)}; got {shape}")

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, mask: NDArray[np.bool_] | IntArray) -> SpatialFeatures:
        """The features selected by a boolean mask (n,) or an index array."""
        return SpatialFeatures(
            self.points[mask],
            self.normals[mask],
            self.curvatures[mask],
            self.k1_directions[mask],
            self.frames[mask],
            self.umbilic[mask],
            self.camera_id[mask],
            self.object_id[mask],
        )


def even_subsample(points: FloatArray, spacing_m: float) -> IntArray:
    """Sorted indices of a deterministic, even subset of ``points`` (n, 3): one point per voxel
    of edge ``spacing_m`` (the one nearest the voxel's mean), then greedily (in voxel order)
    none closer than ``spacing_m / 2`` to an earlier kept one. Every point lies within about
    ``spacing_m`` of a kept point."""
    if len(points) == 0:
        return np.zeros(0, np.int64)
    cell = np.floor(points / spacing_m).astype(np.int64)
    cell -= cell.min(0)
    dims = cell.max(0) + 1
    # One int64 per voxel (C order): a 1-D unique is several times faster than unique rows.
    key = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    _, voxel = np.unique(key, return_inverse=True)
    voxel = voxel.ravel()
    count = np.bincount(voxel)
    mean = np.stack([np.bincount(voxel, points[:, i]) for i in range(3)], -1) / count[:, None]
    off = np.linalg.norm(points - mean[voxel], axis=1)
    order = np.lexsort((off, voxel))
    first = np.ones(len(order), bool)
    first[1:] = voxel[order][1:] != voxel[order][:-1]
    cand = order[first]  # one per voxel, in voxel order
    # Neighbouring voxels' representatives can nearly touch; resolve those few conflicts greedily.
    pairs = cKDTree(points[cand]).query_pairs(0.5 * spacing_m, output_type="ndarray")
    keep = np.ones(len(cand), bool)
    # Sorted by the first index, every pair (h, i) is settled before any (i, j): greedy in order.
    for i, j in pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]:
        if keep[i]:
            keep[j] = False
    return np.sort(cand[keep]).astype(np.int64)


def estimate_spatial_features(
    cloud: PointCloud,
    *,
    spacing_m: float = DEFAULT_SPACING_M,
    radius_m: float = DEFAULT_RADIUS_M,
    min_neighbours: int = MIN_NEIGHBOURS,
) -> SpatialFeatures:
    """Features at an even subset (``spacing_m`` apart, see ``even_subsample``) of ``cloud``'s
    points, each fitted to its neighbours within ``radius_m`` in the whole cloud (the nearest
    ``MAX_NEIGHBOURS`` of them). Points are dropped with fewer than ``min_neighbours``
    neighbours (itself included), with neighbours that do not span a surface patch
    (``MAX_CONDITION``) or whose cameras do not agree on the surface's side (``MIN_VOTE_MARGIN``)."""
    if not isinstance(cloud, PointCloud):
        raise InvalidTypeError(f"cloud must be a PointCloud (from depth_point_cloud); got {brief(cloud)}")
    spacing = real("spacing_m", spacing_m, 5e-4, 0.05, unit="m")
    radius = real("radius_m", radius_m, 5e-4, 0.05, unit="m")
    if isinstance(min_neighbours, bool) or not isinstance(min_neighbours, int | np.integer):
        raise InvalidTypeError(f"min_neighbours must be an int; got {brief(min_neighbours)}")
    if not 6 <= min_neighbours <= MAX_NEIGHBOURS:
        raise InvalidArgumentError(
            f"min_neighbours must be in [6, {MAX_NEIGHBOURS}] (the quadric has 6 coefficients); "
            f"got {min_neighbours}"
        )
    kept = even_subsample(cloud.points, spacing)
    if len(kept) == 0:
        return _empty()
    pts = cloud.points
    k = min(MAX_NEIGHBOURS, len(pts))
    dist, idx = cKDTree(pts).query(pts[kept], k=k, distance_upper_bound=radius)
    dist, idx = dist.reshape(len(kept), k), idx.reshape(len(kept), k)
    w = np.isfinite(dist).astype(np.float64)  # (m, k): 1 for a neighbour, 0 for padding
    count = w.sum(1)
    nbr = np.where(w > 0, idx, 0)
    nbr_pts = pts[nbr]  # (m, k, 3)
    rel = nbr_pts - pts[kept][:, None, :]  # about the point
    # Every neighbour's view direction (toward the camera that saw it) votes on the normal's side.
    view = cloud.camera_positions[cloud.camera_id[nbr]] - nbr_pts
    normal, k1_dir, curv, ok = _fit(rel, w, count, view, radius)
    ok &= count >= min_neighbours
    normal, k1_dir, curv = normal[ok], k1_dir[ok], curv[ok]
    umbilic = curv[:, 0] - curv[:, 1] <= np.maximum(UMBILIC_ABS_PER_M, UMBILIC_REL * np.abs(curv).max(1))
    k1_dir[umbilic] = _canonical_tangent(normal[umbilic])
    R = np.stack([k1_dir, np.cross(normal, k1_dir), normal], -1)  # columns: frame axes in world
    sel = kept[ok]
    return SpatialFeatures(
        points=pts[sel].copy(),
        normals=normal,
        curvatures=curv,
        k1_directions=k1_dir,
        frames=np.concatenate([pts[sel], quat_from_matrix(R)], -1),
        umbilic=umbilic,
        camera_id=cloud.camera_id[sel].copy(),
        object_id=cloud.object_id[sel].copy(),
    )


def _fit(
    rel: FloatArray, w: FloatArray, count: FloatArray, view: FloatArray, radius: float
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """Per point, from neighbours ``rel`` (m, k, 3) relative to it with weights ``w`` (m, k)
    and their view directions ``view`` (m, k, 3): unit outward normals (m, 3), unit k1
    directions (m, 3), curvatures (m, 2) and a validity mask (m,)."""
    m = len(rel)
    safe = np.maximum(count, 1.0)[:, None]
    mean = (w[:, None, :] @ rel)[:, 0] / safe
    d = (rel - mean[:, None, :]) * w[..., None]
    cov = np.swapaxes(d, 1, 2) @ d / safe[..., None]  # batched matmul: BLAS, unlike einsum
    _, vecs = np.linalg.eigh(cov)  # ascending: column 0 normal, column 2 the widest tangent
    n0 = vecs[:, :, 0]
    # Majority vote: a surface faces the cameras that see it. A single grazing view (or one
    # across an edge) can be wrong, and an even vote means the side is unknown: drop the point.
    vote = (np.sign(view @ n0[:, :, None])[..., 0] * w).sum(1) / safe[:, 0]
    n0 *= np.where(vote < 0.0, -1.0, 1.0)[:, None]
    e1 = vecs[:, :, 2]
    e2 = np.cross(n0, e1)
    # Radius-scaled coordinates keep the normal equations' conditioning independent of units.
    local = rel @ np.stack([e1, e2, n0], -1) / radius  # (m, k, 3): u, v, h
    u, v, h = local[..., 0], local[..., 1], local[..., 2]
    A = np.stack([u * u, u * v, v * v, u, v, np.ones_like(u)], -1) * w[..., None]  # (m, k, 6)
    AtA = np.swapaxes(A, 1, 2) @ A
    Aty = (np.swapaxes(A, 1, 2) @ (h * w)[..., None])[..., 0]
    eig = np.linalg.eigvalsh(AtA)  # ascending; AtA is symmetric positive semi-definite
    well_posed = eig[:, 0] > eig[:, -1] / MAX_CONDITION
    ok = well_posed & (np.abs(vote) >= MIN_VOTE_MARGIN)
    coef = np.zeros((m, 6))
    coef[ok] = np.linalg.solve(AtA[ok], Aty[ok][..., None])[..., 0]
    # Back to metres: h = r H(u/r, v/r), so second derivatives gain 1/r, first ones are unchanged.
    huu, huv, hvv = 2.0 * coef[:, 0] / radius, coef[:, 1] / radius, 2.0 * coef[:, 2] / radius
    hu, hv = coef[:, 3], coef[:, 4]
    # A steep quadric at the point is a crease (an edge, a corner) fitted by a paraboloid, not a
    # tilted PCA normal: there keep the PCA normal, which averages the faces and stays outward.
    creased = hu * hu + hv * hv > np.tan(np.deg2rad(MAX_TILT_DEG)) ** 2
    hu, hv = np.where(creased, 0.0, hu), np.where(creased, 0.0, hv)
    g = np.sqrt(1.0 + hu * hu + hv * hv)
    normal = (n0 - hu[:, None] * e1 - hv[:, None] * e2) / g[:, None]
    # Principal curvatures of the graph: II x = k I x, with I the first fundamental form and II
    # the second toward +h (outward); convex surfaces bend away from the normal, hence the minus.
    first = np.stack([np.stack([1 + hu * hu, hu * hv], -1), np.stack([hu * hv, 1 + hv * hv], -1)], -2)
    second = -np.stack([np.stack([huu, huv], -1), np.stack([huv, hvv], -1)], -2) / g[:, None, None]
    L = np.linalg.cholesky(first)  # I is positive definite for any gradient
    Linv = np.linalg.inv(L)
    vals, w2 = np.linalg.eigh(Linv @ second @ np.swapaxes(Linv, -1, -2))
    t = np.einsum("mji,mj->mi", Linv, w2[:, :, 1])  # L^-T w: the k1 direction in (u, v)
    k1_dir = t[:, :1] * (e1 + hu[:, None] * n0) + t[:, 1:] * (e2 + hv[:, None] * n0)
    k1_dir /= np.linalg.norm(k1_dir, axis=1, keepdims=True)
    curv = vals[:, ::-1].copy()  # (k1, k2), k1 >= k2
    ok &= np.isfinite(curv).all(1) & np.isfinite(normal).all(1) & np.isfinite(k1_dir).all(1)
    return normal, k1_dir, curv, ok


def _canonical_tangent(normal: FloatArray) -> FloatArray:
    """(n, 3) unit tangents for umbilic points: world z projected on the tangent plane, or world
    x where the normal is within ~25 degrees of vertical (z's projection is short there)."""
    ref = np.where(np.abs(normal[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    t = ref - np.einsum("ni,ni->n", ref, normal)[:, None] * normal
    return t / np.linalg.norm(t, axis=1, keepdims=True)


def _empty() -> SpatialFeatures:
    z3 = np.zeros((0, 3))
    zi = np.zeros(0, np.int64)
    return SpatialFeatures(z3, z3, np.zeros((0, 2)), z3, np.zeros((0, 7)), np.zeros(0, bool), zi, zi)
