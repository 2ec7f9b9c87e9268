"""Simulated depth cameras for the spatial world, fused into one world-frame point cloud.

MuJoCo's offscreen depth rendering (``mujoco.Renderer``) gives metric z-depth along each camera's
optical axis; every pixel is back-projected along the ray through its centre (pinhole intrinsics
from ``cam_fovy`` and the image size, principal point at the image centre; a MuJoCo camera looks
along its -z with y up). Only geom groups 0 (objects) and 1 (table, floor) are drawn, so the
gripper (groups 2-3) and sites are invisible to the sensor; the table is then dropped as a known
support plane. ``pixel_rays`` gives the same rays to ``mj_multiRay``, the tests' oracle.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from mjassist.arrays import FloatArray, IntArray
from mjassist.checks import brief, real
from mjassist.errors import InvalidArgumentError, InvalidTypeError

DEPTH_CAMERAS = ("depth_top", "depth_front", "depth_back", "depth_left", "depth_right")
SENSOR_GEOM_GROUPS = (0, 1)  # objects, table and floor; the gripper's 2-3 are never drawn
# MuJoCo draws spheres, cylinders and capsules as inscribed polygon meshes built when a renderer
# is made; at the model default (28 slices, 16 stacks) a 3 cm sphere's depth is off by 0.26 mm
# median, 2.4 mm p99 (grazing pixels) against mj_multiRay. 128 x 64 brings that to 0.08 mm p99.
SENSOR_SLICES = 128
SENSOR_STACKS = 64
# Background pixels read back as the far clipping plane; anything this close to it is no return.
_FAR_FRACTION = 0.999


@dataclass(frozen=True)
class PointCloud:
    """n points fused from K depth cameras, all in the world frame.

    ``points`` (n, 3) m; ``camera_id`` (n,) index into ``camera_names`` (K,) and
    ``camera_positions`` (K, 3) m (the optical centres, for orienting normals). ``geom_id`` (n,)
    is the geom drawn at the pixel (MuJoCo's segmentation render, -1 if none) and ``object_id``
    (n,) the object it belongs to (-1 for none): ground truth for evaluation only.
    """

    points: FloatArray
    camera_id: IntArray
    camera_names: tuple[str, ...]
    camera_positions: FloatArray
    geom_id: IntArray
    object_id: IntArray

    def __post_init__(self) -> None:
        n, k = len(self.points), len(self.camera_names)
        if self.points.shape != (n, 3):
            raise InvalidArgumentError(f"points must have shape (n, 3); got {self.points.shape}")
        if self.camera_positions.shape != (k, 3):
            raise InvalidArgumentError(
                f"camera_positions must have shape ({k}, 3) for {k} camera names; "
                f"got {self.camera_positions.shape}"
            )
        for name in ("camera_id", "geom_id", "object_id"):
            arr = getattr(self, name)
            if arr.shape != (n,) or arr.dtype.kind not in "iu":
                raise InvalidArgumentError(f"{name} must be ({n},) integers; got {arr.dtype} {arr.shape}")
        if n and (self.camera_id.min() < 0 or self.camera_id.max() >= k):
            raise InvalidArgumentError(f"camera_id must index the {k} camera names, in [0, {k - 1}]")
        if not np.isfinite(self.points).all():
            raise InvalidArgumentError("points must be finite")

    def __len__(self) -> int:
        return len(self.points)


def camera_index(model: mujoco.MjModel, camera: object) -> int:
    """The id of the camera named ``camera``; InvalidArgumentError listing the model's cameras."""
    if not isinstance(camera, str):
        raise InvalidTypeError(f"a camera must be given by name (str); got {brief(camera)}")
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cam < 0:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise InvalidArgumentError(f"unknown camera {camera!r}; the model's cameras: {names}")
    if (
        model.cam_projection[cam] != mujoco.mjtProjection.mjPROJ_PERSPECTIVE
        or np.any(model.cam_sensorsize[cam] > 0)
        or np.any(model.cam_distortion[cam] != 0)
    ):
        # Only the undistorted fovy pinhole is modelled; sensor-size cameras have other intrinsics.
        raise InvalidArgumentError(
            f"camera {camera!r} must be a perspective camera defined by fovy (not orthographic or "
            "fisheye, no sensorsize/focal intrinsics, no distortion)"
        )
    return int(cam)


def _image_size(model: mujoco.MjModel, width: object, height: object) -> tuple[int, int]:
    """(width, height) checked against the model's offscreen buffer."""
    limits = {"width": model.vis.global_.offwidth, "height": model.vis.global_.offheight}
    out = []
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise InvalidTypeError(f"{name} must be an int number of pixels; got {brief(value)}")
        if not 1 <= value <= limits[name]:
            raise InvalidArgumentError(
                f"{name} must be in [1, {limits[name]}] pixels (the model's offscreen buffer); got {value}"
            )
        out.append(int(value))
    return out[0], out[1]


def pixel_rays(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    camera: str,
    width: int,
    height: int,
    stride: int = 1,
) -> tuple[FloatArray, FloatArray, IntArray]:
    """The rays through the centres of every ``stride``-th pixel of ``camera``'s image.

    Returns ``origins`` (m, 3) world m (the optical centre), ``directions`` (m, 3) unit world and
    ``pixel`` (m, 2) ints (row, column), row 0 at the top, so that ``image[row, col]`` is the pixel
    a rendered image shows there. ``data`` must be forwarded (``cam_xpos``, ``cam_xmat``).
    """
    cam = camera_index(model, camera)
    width, height = _image_size(model, width, height)
    if isinstance(stride, bool) or not isinstance(stride, int | np.integer) or stride < 1:
        raise InvalidArgumentError(f"stride must be an int >= 1; got {brief(stride)}")
    grid = np.meshgrid(np.arange(0, height, stride), np.arange(0, width, stride), indexing="ij")
    rows, cols = grid[0].ravel(), grid[1].ravel()
    directions = _camera_rays(model, cam, rows, cols, width, height) @ data.cam_xmat[cam].reshape(3, 3).T
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    origins = np.broadcast_to(data.cam_xpos[cam], directions.shape).copy()
    return origins, directions, np.stack([rows, cols], -1).astype(np.int64)


def _camera_rays(
    model: mujoco.MjModel, cam: int, rows: IntArray, cols: IntArray, width: int, height: int
) -> FloatArray:
    """(m, 3) rays through pixel centres in the camera frame, scaled to z = -1 (so a metric
    z-depth times the ray is the point): pinhole, square pixels, fovy spanning the height."""
    focal_px = 0.5 * height / np.tan(0.5 * np.deg2rad(model.cam_fovy[cam]))
    out = np.empty((len(rows), 3))
    out[:, 0] = (cols + 0.5 - 0.5 * width) / focal_px  # +0.5: the pixel's centre
    out[:, 1] = (0.5 * height - rows - 0.5) / focal_px  # image rows grow downward, camera y upward
    out[:, 2] = -1.0  # the camera looks along its -z
    return out


def sensor_option() -> mujoco.MjvOption:
    """Visualisation options of the sensor: geom groups 0-1 only, no sites, tendons or frames."""
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[list(SENSOR_GEOM_GROUPS)] = 1
    opt.sitegroup[:] = 0
    opt.jointgroup[:] = 0
    opt.tendongroup[:] = 0
    opt.actuatorgroup[:] = 0
    opt.flexgroup[:] = 0
    opt.skingroup[:] = 0
    return opt


def depth_renderer(model: mujoco.MjModel, width: int = 320, height: int = 240) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` (a context manager) for the depth cameras: its curved primitives are
    tessellated at ``SENSOR_SLICES`` x ``SENSOR_STACKS`` (or the model's own, if finer), so that
    depth is accurate to 0.1 mm. The model is left as it was."""
    width, height = _image_size(model, width, height)
    quality = model.vis.quality
    saved = int(quality.numslices), int(quality.numstacks)
    # The tessellation is baked into the renderer's context when it is made: set it just for that.
    quality.numslices, quality.numstacks = max(saved[0], SENSOR_SLICES), max(saved[1], SENSOR_STACKS)
    try:
        return mujoco.Renderer(model, height, width)
    finally:
        quality.numslices, quality.numstacks = saved


def render_depth(renderer: mujoco.Renderer, data: mujoco.MjData, camera: str) -> tuple[FloatArray, IntArray]:
    """Render ``camera``'s sensor view: metric z-depth (H, W) m along the optical axis (``inf``
    where nothing within the far plane was hit) and the drawn geom (H, W) (-1 for none).

    Leaves the renderer in RGB mode."""
    if not isinstance(renderer, mujoco.Renderer):
        raise InvalidTypeError(
            f"renderer must be a mujoco.Renderer (see depth_renderer); got {brief(renderer)}"
        )
    model = renderer.model
    cam = camera_index(model, camera)
    opt = sensor_option()
    try:
        renderer.update_scene(data, cam, opt)
        renderer.enable_depth_rendering()
        # mujoco's Renderer already undoes the (reversed-z) projection: this is metric z-depth,
        # the distance along the optical axis, not the length of the pixel's ray.
        depth = renderer.render().astype(np.float64)
        renderer.enable_segmentation_rendering()
        seg = renderer.render()
    finally:
        renderer.disable_depth_rendering()
        renderer.disable_segmentation_rendering()
    far = model.vis.map.zfar * model.stat.extent
    depth[~(depth < _FAR_FRACTION * far)] = np.inf
    geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1).astype(np.int64)
    return depth, geom


def _cameras(model: mujoco.MjModel, cameras: object) -> tuple[str, ...]:
    if isinstance(cameras, str) or not isinstance(cameras, Sequence) or len(cameras) == 0:
        raise InvalidTypeError(
            f"cameras must be a non-empty sequence of camera names, e.g. {DEPTH_CAMERAS}; "
            f"got {brief(cameras)}"
        )
    names = tuple(cameras)
    for name in names:
        camera_index(model, name)
    if len(set(names)) != len(names):
        raise InvalidArgumentError(f"cameras must not repeat a camera; got {names}")
    return names


def _geom_object(model: mujoco.MjModel, geom_object: object) -> IntArray:
    if geom_object is None:
        return np.full(model.ngeom, -1, np.int64)
    arr = np.asarray(geom_object)
    if arr.shape != (model.ngeom,) or arr.dtype.kind not in "iu":
        raise InvalidArgumentError(
            f"geom_object must be ({model.ngeom},) ints, an object id (or -1) per geom of the model; "
            f"got {arr.dtype} {arr.shape}"
        )
    return arr.astype(np.int64)


def depth_point_cloud(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    *,
    cameras: Sequence[str] = DEPTH_CAMERAS,
    width: int = 320,
    height: int = 240,
    geom_object: IntArray | None = None,
    support_z_m: float = 0.0,
    support_tolerance_m: float = 0.002,
    range_noise_m: float = 0.0,
    dropout: float = 0.0,
    rng: np.random.Generator | None = None,
    renderer: mujoco.Renderer | None = None,
) -> PointCloud:
    """Render every camera's depth image and fuse the returns into one world-frame cloud.

    ``data`` must be forwarded. ``geom_object`` (ngeom,) maps geoms to object ids for evaluation
    (default: -1 everywhere). Points below ``support_z_m + support_tolerance_m`` (the table top
    and the floor under it) are dropped as the known support; with range noise keep the tolerance
    above ~3 x ``range_noise_m`` or noisy table points survive. ``range_noise_m``: std (m) of
    Gaussian noise along each pixel's ray; ``dropout``: probability that a pixel returns nothing;
    both are drawn from ``rng`` (required if either is > 0). ``renderer``: a renderer of this
    model and size to reuse, best from ``depth_renderer`` (making one costs ~0.5 s, far more
    than a frame); by default one is made and closed here.
    """
    names = _cameras(model, cameras)
    width, height = _image_size(model, width, height)
    object_of = _geom_object(model, geom_object)
    support = real("support_z_m", support_z_m, unit="m")
    tol = real("support_tolerance_m", support_tolerance_m, 0.0, 0.1, unit="m")
    noise = real("range_noise_m", range_noise_m, 0.0, 0.05, unit="m")
    drop = real("dropout", dropout, 0.0, 1.0, unit="(a probability)")
    if rng is not None and not isinstance(rng, np.random.Generator):
        raise InvalidTypeError(f"rng must be a np.random.Generator or None; got {brief(rng)}")
    if (noise > 0.0 or drop > 0.0) and rng is None:
        raise InvalidArgumentError(
            "range_noise_m > 0 or dropout > 0 needs rng, a np.random.Generator (e.g. "
            f"np.random.default_rng(0)), to draw them; got rng={brief(rng)}"
        )
    if renderer is not None:
        if not isinstance(renderer, mujoco.Renderer):
            raise InvalidTypeError(f"renderer must be a mujoco.Renderer or None; got {brief(renderer)}")
        if renderer.model is not model:
            raise InvalidArgumentError(
                "renderer must have been made for this model (renderer.model is model)"
            )
        if (renderer.width, renderer.height) != (width, height):
            raise InvalidArgumentError(
                f"renderer is {renderer.width}x{renderer.height} pixels but width x height is "
                f"{width}x{height}; pass the renderer's size or none"
            )
        return _fuse(model, data, renderer, names, object_of, support + tol, noise, drop, rng)
    with depth_renderer(model, width, height) as own:
        return _fuse(model, data, own, names, object_of, support + tol, noise, drop, rng)


def _fuse(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    renderer: mujoco.Renderer,
    names: tuple[str, ...],
    object_of: IntArray,
    min_z: float,
    noise: float,
    drop: float,
    rng: np.random.Generator | None,
) -> PointCloud:
    pts, cam_ids, geoms, positions = [], [], [], []
    for k, name in enumerate(names):
        cam = camera_index(model, name)
        depth, geom = render_depth(renderer, data, name)
        rows, cols = np.nonzero(np.isfinite(depth))
        if drop > 0.0:
            kept = rng.random(len(rows)) >= drop  # type: ignore[union-attr]  # checked by the caller
            rows, cols = rows[kept], cols[kept]
        R, origin = data.cam_xmat[cam].reshape(3, 3), data.cam_xpos[cam].copy()
        # The ray scaled to unit z-depth: z-depth times it is the point (no ray length needed).
        rays = _camera_rays(model, cam, rows, cols, renderer.width, renderer.height) @ R.T
        p = origin + depth[rows, cols][:, None] * rays
        if noise > 0.0:
            unit = rays / np.linalg.norm(rays, axis=1, keepdims=True)
            p += rng.normal(0.0, noise, len(p))[:, None] * unit  # type: ignore[union-attr]
        above = p[:, 2] >= min_z  # the table top (and the floor below it) is the known support
        pts.append(p[above])
        geoms.append(geom[rows[above], cols[above]])
        cam_ids.append(np.full(int(above.sum()), k, np.int64))
        positions.append(origin)
    geom_id = np.concatenate(geoms)
    return PointCloud(
        points=np.concatenate(pts),
        camera_id=np.concatenate(cam_ids),
        camera_names=names,
        camera_positions=np.array(positions),
        geom_id=geom_id,
        object_id=np.where(geom_id >= 0, object_of[np.maximum(geom_id, 0)], -1),
    )
