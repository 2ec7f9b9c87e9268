"""A simulated planar range scanner on MuJoCo ray casting, and surface features from its points.

The scanner casts fans of rays in the plane y = 0 from viewpoints above and beside the scene
(the seven ``scanner_*`` sites of ``scene.xml``) with ``mj_multiRay``, seeing only the objects' geom
group, so the gripper and the (known, segmented-out) floor are ignored.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mjassist.arrays import FloatArray, IntArray
from mjassist.errors import InvalidArgumentError
from mjassist.geometry import plane, se2
from mjassist.scene.objects import OBJECT_GROUP
from mjassist.scene.scene import Scene

VIEWPOINT_SITES = (
    "scanner_top",
    "scanner_left",
    "scanner_right",
    "scanner_low_left",
    "scanner_low_right",
    "scanner_high_left",
    "scanner_high_right",
)
WORKSPACE_X_M = (-0.36, 0.36)  # the region the fans are aimed at, world x and z, m
WORKSPACE_Z_M = (0.0, 0.26)
RAY_CUTOFF_M = 2.0


@dataclass(frozen=True)
class RangeScan:
    """Hit points of every viewpoint's fan; rays that hit nothing are dropped.

    ``points``: (n, 2) world (x, z), m. ``viewpoint``: (n,) index into ``viewpoints`` (v, 2).
    ``geom_id``: (n,) hit geom. ``object_id``: (n,) object hit, -1 for none (evaluation only).
    """

    points: FloatArray
    viewpoint: IntArray
    viewpoints: FloatArray
    geom_id: IntArray
    object_id: IntArray

    def __len__(self) -> int:
        return len(self.points)


def viewpoints_of(scene: Scene) -> FloatArray:
    """(v, 2) world (x, z) of the scanner sites in the scene's model."""
    return np.array([plane.from_world(scene.model.site(n).pos) for n in VIEWPOINT_SITES])


def _fan(viewpoint: FloatArray, angular_step_rad: float) -> FloatArray:
    """(k, 3) unit ray directions in the x-z plane covering the workspace box from ``viewpoint``."""
    corners = np.array([[x, z] for x in WORKSPACE_X_M for z in WORKSPACE_Z_M]) - viewpoint
    angles = np.arctan2(corners[:, 1], corners[:, 0])
    # Unwrap around the box's mean direction so the fan never straddles the +-pi cut.
    mid = np.arctan2(np.mean(np.sin(angles)), np.mean(np.cos(angles)))
    rel = se2.angle_difference(angles, mid)
    fan = mid + np.arange(rel.min(), rel.max() + angular_step_rad, angular_step_rad)
    return np.stack([np.cos(fan), np.zeros_like(fan), np.sin(fan)], -1)


def range_scan(
    scene: Scene,
    data: mujoco.MjData | None = None,
    *,
    viewpoints: FloatArray | None = None,
    angular_step_rad: float = 2e-3,
    range_noise_m: float = 0.0,
    rng: np.random.Generator | None = None,
) -> RangeScan:
    """Cast every viewpoint's fan. ``data`` defaults to the scene's settled state.

    ``angular_step_rad``: angle between neighbouring rays (2 mrad: 1 mm apart at 0.5 m).
    ``range_noise_m``: std of Gaussian noise on each range, drawn from ``rng`` (required if > 0).
    """
    if not (np.isfinite(angular_step_rad) and 1e-4 <= angular_step_rad <= 0.05):
        raise InvalidArgumentError(f"angular_step_rad must be in [1e-4, 0.05] rad; got {angular_step_rad}")
    if not (np.isfinite(range_noise_m) and range_noise_m >= 0.0):
        raise InvalidArgumentError(f"range_noise_m must be >= 0; got {range_noise_m}")
    if range_noise_m > 0.0 and rng is None:
        raise InvalidArgumentError("range_noise_m > 0 needs an rng (np.random.Generator) to draw the noise")
    model = scene.model
    data = scene.new_data() if data is None else data
    vps = viewpoints_of(scene) if viewpoints is None else np.asarray(viewpoints, float).reshape(-1, 2)
    geomgroup = np.zeros(6, np.uint8)
    geomgroup[OBJECT_GROUP] = 1
    pts, vp_idx, gids = [], [], []
    for v, viewpoint in enumerate(vps):
        vec = _fan(viewpoint, angular_step_rad)
        n = len(vec)
        geom_id = np.full(n, -1, np.int32)
        dist = np.full(n, -1.0)
        origin = plane.to_world(viewpoint)
        mujoco.mj_multiRay(
            model, data, origin, vec.ravel(), geomgroup, 1, -1, geom_id, dist, None, n, RAY_CUTOFF_M
        )
        hit = geom_id >= 0
        d = dist[hit]
        if range_noise_m > 0.0:
            d = d + rng.normal(0.0, range_noise_m, d.shape)  # type: ignore[union-attr]
        pts.append(viewpoint + d[:, None] * plane.from_world(vec[hit]))
        vp_idx.append(np.full(hit.sum(), v))
        gids.append(geom_id[hit].astype(np.int64))
    hit_geoms: IntArray = np.concatenate(gids)
    return RangeScan(
        points=np.concatenate(pts),
        viewpoint=np.concatenate(vp_idx),
        viewpoints=vps,
        geom_id=hit_geoms,
        object_id=scene.geom_object[hit_geoms],
    )
