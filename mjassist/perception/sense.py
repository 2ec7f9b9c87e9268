"""Sense a scene of either world: surface features from its simulated sensors.

``sense(scene)`` range-scans a planar ``Scene`` (``features.scan``) and renders the depth cameras
of a ``SpatialScene`` (``depth``), fusing their returns and fitting 3D features (``surface3d``);
the table, a known support, is segmented out at the scene's ``table_top_z_m``.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from mjassist.errors import InvalidTypeError
from mjassist.perception.depth import DEPTH_CAMERAS, PointCloud, depth_point_cloud
from mjassist.perception.features import SurfaceFeatures, scan
from mjassist.perception.surface3d import (
    DEFAULT_RADIUS_M,
    DEFAULT_SPACING_M,
    SpatialFeatures,
    estimate_spatial_features,
)
from mjassist.scene.scene import Scene
from mjassist.scene.spatial_scene import SpatialScene


def spatial_point_cloud(
    scene: SpatialScene,
    data: mujoco.MjData | None = None,
    *,
    cameras: Sequence[str] = DEPTH_CAMERAS,
    width: int = 320,
    height: int = 240,
    range_noise_m: float = 0.0,
    dropout: float = 0.0,
    rng: np.random.Generator | None = None,
    renderer: mujoco.Renderer | None = None,
) -> PointCloud:
    """The fused depth-camera cloud of ``scene`` at ``data`` (default its settled state), the
    table segmented out; ``object_id`` per point from the scene's ground truth (evaluation only)."""
    data = scene.new_data() if data is None else data
    return depth_point_cloud(
        scene.model,
        data,
        cameras=cameras,
        width=width,
        height=height,
        geom_object=scene.geom_object,
        support_z_m=scene.table_top_z_m,
        range_noise_m=range_noise_m,
        dropout=dropout,
        rng=rng,
        renderer=renderer,
    )


def sense_spatial(
    scene: SpatialScene,
    data: mujoco.MjData | None = None,
    *,
    spacing_m: float = DEFAULT_SPACING_M,
    radius_m: float = DEFAULT_RADIUS_M,
    range_noise_m: float = 0.0,
    dropout: float = 0.0,
    rng: np.random.Generator | None = None,
    renderer: mujoco.Renderer | None = None,
) -> SpatialFeatures:
    """3D surface features of ``scene`` from its depth cameras (see ``spatial_point_cloud``)."""
    cloud = spatial_point_cloud(
        scene, data, range_noise_m=range_noise_m, dropout=dropout, rng=rng, renderer=renderer
    )
    return estimate_spatial_features(cloud, spacing_m=spacing_m, radius_m=radius_m)


def sense(
    scene: Scene | SpatialScene, data: mujoco.MjData | None = None
) -> SurfaceFeatures | SpatialFeatures:
    """A scene's surface features with its world's default, noise-free sensing (``scan`` for
    planar scenes, ``sense_spatial`` for spatial ones; call those for noise or other options)."""
    if isinstance(scene, SpatialScene):
        return sense_spatial(scene, data)
    if isinstance(scene, Scene):
        return scan(scene, data)
    raise InvalidTypeError(f"scene must be a Scene or SpatialScene; got {type(scene).__name__}")
