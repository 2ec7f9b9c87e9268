"""Offscreen rendering of scenes with overlays (sensed features, grasp candidates, polylines,
arrows) drawn into MuJoCo's scene as extra ``mjvGeom``s, and a text line composited on the pixels."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from mjassist.errors import InvalidArgumentError
from mjassist.geometry import plane, se2, se3
from mjassist.grasping.grasps import GraspCandidate
from mjassist.grasping.spatial_grasps import SpatialGraspCandidate
from mjassist.hands.hand import Hand, shipped_hand
from mjassist.hands.spatial_hand import SpatialHand
from mjassist.perception.features import SurfaceFeatures
from mjassist.perception.surface3d import SpatialFeatures
from mjassist.scene.scene import Scene
from mjassist.scene.spatial_scene import SpatialScene

OVERLAY_Y_M = -0.03  # overlays sit just in front of the 4 cm deep props, toward the camera
NORMAL_TICK_M = 0.012
FLAT_CURVATURE = 20.0  # 1/m: below this a feature is drawn as flat (radius > 5 cm)
# Spatial features: flat below 10 /m, fully red at 60 /m (a 1.7 cm radius), so spheres and
# cylinders of 2-3 cm stand out from flat faces and box edges are red.
SPATIAL_FLAT_CURVATURE, SPATIAL_CURVATURE_SPAN = 10.0, 50.0
SPATIAL_TICK_M = 0.006
TEXT_BOX_ALPHA = 0.6  # opacity of the black box behind ``draw_text`` text


def curvature_rgba(
    curvature: NDArray[np.float64], *, flat: float = FLAT_CURVATURE, span: float = 200.0
) -> NDArray[np.float32]:
    """(n, 4) colours: green flat (|curvature| <= ``flat`` 1/m), shading to red convex (corners,
    discs) and blue concave at ``flat + span``."""
    rgba = np.tile(np.array([0.1, 0.8, 0.2, 1.0], np.float32), (len(curvature), 1))
    strength = np.clip((np.abs(curvature) - flat) / span, 0.0, 1.0)[:, None]
    convex = np.array([0.95, 0.1, 0.1, 1.0], np.float32)
    concave = np.array([0.1, 0.3, 0.95, 1.0], np.float32)
    target = np.where((curvature > 0)[:, None], convex, concave)
    return ((1 - strength) * rgba + strength * target).astype(np.float32)


def spatial_curvature_rgba(curvatures: NDArray[np.float64]) -> NDArray[np.float32]:
    """(n, 4) colours of spatial features (n, 2) principal curvatures: by the one of larger
    magnitude, on the spatial scale (``SPATIAL_FLAT_CURVATURE``, ``SPATIAL_CURVATURE_SPAN``)."""
    k = np.asarray(curvatures, dtype=np.float64)
    signed = np.where(np.abs(k[:, 0]) >= np.abs(k[:, 1]), k[:, 0], k[:, 1])
    return curvature_rgba(signed, flat=SPATIAL_FLAT_CURVATURE, span=SPATIAL_CURVATURE_SPAN)


class SceneDrawer:
    """Overlay primitives that append geoms to any ``MjvScene``: an offscreen renderer's, or the
    MuJoCo viewer's ``user_scn``. Overlays sit at ``OVERLAY_Y_M``, in front of the props."""

    def __init__(self, scn: mujoco.MjvScene) -> None:
        self.scn = scn

    def _add(
        self, gtype: mujoco.mjtGeom, size: ArrayLike, pos: ArrayLike, rgba: ArrayLike
    ) -> mujoco.MjvGeom | None:
        scn = self.scn
        if scn.ngeom >= scn.maxgeom:
            return None
        geom = scn.geoms[scn.ngeom]
        mujoco.mjv_initGeom(
            geom,
            gtype,
            np.asarray(size, float),
            np.asarray(pos, float),
            np.eye(3).ravel(),
            np.asarray(rgba, np.float32),
        )
        scn.ngeom += 1
        return geom

    def draw_features(self, features: SurfaceFeatures | SpatialFeatures) -> None:
        """Points as small spheres, outward normals as ticks, coloured by curvature (in the
        spatial world by the principal curvature of larger magnitude)."""
        if isinstance(features, SpatialFeatures):
            colours = spatial_curvature_rgba(features.curvatures)
            for p, n, rgba in zip(features.points, features.normals, colours, strict=True):
                self._tick(p, p + SPATIAL_TICK_M * n, rgba, radius_m=0.001)
            return
        colours = curvature_rgba(features.curvature)
        for p, n, rgba in zip(features.points, features.normals, colours, strict=True):
            a = np.array([p[0], OVERLAY_Y_M, p[1]])
            self._tick(a, a + NORMAL_TICK_M * plane.to_world(n), rgba)

    def _tick(
        self, a: NDArray[np.float64], b: NDArray[np.float64], rgba: ArrayLike, *, radius_m: float = 0.0015
    ) -> None:
        """A point at ``a`` (3,) world m with a line to ``b``."""
        self._add(mujoco.mjtGeom.mjGEOM_SPHERE, [radius_m, 0, 0], a, rgba)
        geom = self._add(mujoco.mjtGeom.mjGEOM_LINE, [1, 0, 0], a, rgba)
        if geom is not None:
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, 2.0, a, b)

    def polyline(
        self, points_xz: NDArray[np.float64], rgba: ArrayLike, width: float = 2.0, *, y_m: float = OVERLAY_Y_M
    ) -> None:
        """Line segments through ``points_xz`` (k, 2) world (x, z) m at depth ``y_m``; ``width`` px."""
        for a, b in itertools.pairwise(points_xz):
            geom = self._add(mujoco.mjtGeom.mjGEOM_LINE, [1, 0, 0], [a[0], y_m, a[1]], rgba)
            if geom is not None:
                mujoco.mjv_connector(
                    geom,
                    mujoco.mjtGeom.mjGEOM_LINE,
                    width,
                    np.array([a[0], y_m, a[1]]),
                    np.array([b[0], y_m, b[1]]),
                )

    def draw_polyline(
        self,
        points_xz: NDArray[np.float64],
        rgba: ArrayLike,
        width: float = 2.0,
        *,
        closed: bool = False,
        y_m: float = OVERLAY_Y_M,
    ) -> None:
        """A polyline through ``points_xz`` (k, 2) world (x, z) m, ``width`` px, closed if asked."""
        pts = np.asarray(points_xz, float)
        self.polyline(np.vstack([pts, pts[:1]]) if closed and len(pts) > 2 else pts, rgba, width, y_m=y_m)

    def draw_arrow(
        self,
        start_xz: NDArray[np.float64],
        end_xz: NDArray[np.float64],
        rgba: ArrayLike,
        radius_m: float = 0.002,
        *,
        y_m: float = OVERLAY_Y_M,
    ) -> None:
        """A shaded arrow from ``start_xz`` to ``end_xz`` (2,) world (x, z) m, shaft radius ``radius_m``."""
        a = np.array([start_xz[0], y_m, start_xz[1]], float)
        b = np.array([end_xz[0], y_m, end_xz[1]], float)
        geom = self._add(mujoco.mjtGeom.mjGEOM_ARROW, [radius_m, radius_m, 1.0], a, rgba)
        if geom is not None:
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, radius_m, a, b)
            geom.emission = 0.4  # stays bright whatever the lighting
            geom.castshadow = 0  # an overlay, not a thing in the scene

    def draw_spatial_grasps(self, grasps: Sequence[SpatialGraspCandidate]) -> None:
        """Each spatial candidate as its open hand (palm, fingers, pads as boxes at the grasp
        pose), coloured as ``grasp_rgba`` colours the planar ones, best drawn last."""
        n = len(grasps)
        for rank in reversed(range(n)):
            c = grasps[rank]
            rgba = grasp_rgba(c, rank, n)  # type: ignore[arg-type]  # only .verification is read
            R = se3.matrix_from_quat(c.pose[3:])
            # The palm faint and the fingers half-transparent, so that the pads (and the objects
            # under many overlapping hands) stay visible.
            for (centre_tcp, half), alpha in zip(
                spatial_hand_boxes(c.hand, c.open_aperture_m), (0.12, 1.0, 0.35, 1.0, 0.35), strict=True
            ):
                shade = np.array(rgba, dtype=np.float32)
                shade[3] *= alpha
                geom = self._add(mujoco.mjtGeom.mjGEOM_BOX, half, c.pose[:3] + R @ centre_tcp, shade)
                if geom is not None:
                    geom.mat[:] = R
                    geom.castshadow = 0

    # -- Spatial primitives (world frame, m): used by ``spatial_video``; the planar ones are above. --

    def draw_polyline3d(self, points: ArrayLike, rgba: ArrayLike, width: float = 2.0) -> None:
        """Line segments through ``points`` (k, 3) world m, ``width`` px wide."""
        for a, b in itertools.pairwise(np.asarray(points, float)):
            geom = self._add(mujoco.mjtGeom.mjGEOM_LINE, [1, 0, 0], a, rgba)
            if geom is not None:
                mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, width, a, b)

    def draw_arrow3d(
        self, start: ArrayLike, end: ArrayLike, rgba: ArrayLike, radius_m: float = 0.002
    ) -> None:
        """A shaded arrow from ``start`` to ``end`` (3,) world m, shaft radius ``radius_m``."""
        a, b = np.asarray(start, float), np.asarray(end, float)
        geom = self._add(mujoco.mjtGeom.mjGEOM_ARROW, [radius_m, radius_m, 1.0], a, rgba)
        if geom is not None:
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, radius_m, a, b)
            geom.emission = 0.4  # stays bright whatever the lighting
            geom.castshadow = 0  # an overlay, not a thing in the scene

    def draw_sphere(self, centre: ArrayLike, radius_m: float, rgba: ArrayLike) -> None:
        """A marker sphere at ``centre`` (3,) world m that casts no shadow."""
        geom = self._add(mujoco.mjtGeom.mjGEOM_SPHERE, [radius_m, 0, 0], centre, rgba)
        if geom is not None:
            geom.emission = 0.3
            geom.castshadow = 0

    def draw_spatial_hand(
        self,
        pose: ArrayLike,
        aperture_m: float,
        hand: SpatialHand,
        rgba: ArrayLike,
        *,
        wireframe: bool = False,
        width: float = 2.0,
    ) -> None:
        """One spatial hand at TCP ``pose`` (7,) with its pads ``aperture_m`` apart, in one colour:
        its boxes (``spatial_hand_boxes``) solid, or their 12 edges as ``width`` px lines."""
        pose = np.asarray(pose, float)
        R = se3.matrix_from_quat(pose[3:])
        corners = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))  # (8, 3), index = 4x + 2y + z
        edges = [(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1]
        for centre_tcp, half in spatial_hand_boxes(hand, aperture_m):
            centre = pose[:3] + R @ centre_tcp
            if not wireframe:
                geom = self._add(mujoco.mjtGeom.mjGEOM_BOX, half, centre, rgba)
                if geom is not None:
                    geom.mat[:] = R
                    geom.castshadow = 0
                continue
            world = centre + (corners * np.asarray(half)) @ R.T
            for i, j in edges:
                self.draw_polyline3d(world[[i, j]], rgba, width)

    def draw_grasps(self, grasps: Sequence[GraspCandidate]) -> None:
        """Each candidate as the outline of its open gripper (``candidate.hand``) at its grasp pose
        (palm, fingers, fingertips), best drawn last so it stays on top, coloured by ``grasp_rgba``."""
        n = len(grasps)
        for rank in reversed(range(n)):
            c = grasps[rank]
            for outline in gripper_outline(c.pose, c.open_aperture_m, hand=c.hand):
                self.polyline(outline, grasp_rgba(c, rank, n), width=3.0 if rank == 0 else 1.5)


class SceneRenderer(SceneDrawer):
    """Context-managed offscreen renderer of a scene of either world from one of its cameras
    (default ``front`` for planar scenes, ``overview`` for spatial ones) or a free
    ``mujoco.MjvCamera``.

    >>> with SceneRenderer(scene, width=640, height=480) as r:
    ...     rgb = r.render(data, features=features)   # (480, 640, 3) uint8

    Custom overlays: ``update(data)``, then ``draw_*`` calls, then ``pixels()``. ``shadows=False``
    skips the shadow pass (the model's 4096 px shadow map): about 3x faster on CPU Mesa.
    """

    def __init__(
        self,
        scene: Scene | SpatialScene,
        *,
        width: int = 640,
        height: int = 480,
        camera: str | mujoco.MjvCamera | None = None,
        shadows: bool = True,
    ) -> None:
        if camera is None:
            camera = "overview" if isinstance(scene, SpatialScene) else "front"
        offw, offh = scene.model.vis.global_.offwidth, scene.model.vis.global_.offheight
        if not (16 <= width <= offw and 16 <= height <= offh):
            raise InvalidArgumentError(
                f"frame {width}x{height} must be between 16x16 and the model's offscreen buffer {offw}x{offh}"
            )
        if isinstance(camera, mujoco.MjvCamera):
            pass  # a free camera (e.g. ``spatial_video.framing_camera``): nothing to look up
        elif mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            cams = [scene.model.camera(i).name for i in range(scene.model.ncam)]
            raise InvalidArgumentError(f"no camera {camera!r}; the scene has {cams}")
        self.scene, self.camera = scene, camera
        self.width, self.height = int(width), int(height)
        self._renderer = mujoco.Renderer(scene.model, height=height, width=width, max_geom=20000)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        super().__init__(self._renderer.scene)
        self._text: str | None = None
        self._text_raster: _TextRaster | None = None

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        self._renderer.close()

    def draw_text(self, text: str) -> None:
        """One line of ``text`` at the frame's top-left, white on a translucent black box; it is
        composited onto the pixels by ``pixels()`` (see ``_TextRaster``), not part of the scene."""
        self._text = str(text)

    def render(
        self,
        data: mujoco.MjData,
        *,
        features: SurfaceFeatures | SpatialFeatures | None = None,
        grasps: Sequence[GraspCandidate] | Sequence[SpatialGraspCandidate] | None = None,
    ) -> NDArray[np.uint8]:
        """(height, width, 3) RGB frame of ``data`` with optional feature and grasp overlays."""
        self.update(data)
        if features is not None:
            self.draw_features(features)
        if grasps is not None and len(grasps) and isinstance(grasps[0], SpatialGraspCandidate):
            self.draw_spatial_grasps(grasps)  # type: ignore[arg-type]  # checked on the first
        elif grasps is not None:
            self.draw_grasps(grasps)  # type: ignore[arg-type]
        return self.pixels()

    def update(self, data: mujoco.MjData) -> None:
        """Rebuild the scene from ``data`` seen from the camera (earlier overlays are dropped)."""
        self._renderer.update_scene(data, camera=self.camera)
        self._text = None

    def pixels(self) -> NDArray[np.uint8]:
        """(height, width, 3) RGB frame of the scene as it stands, with what was drawn since ``update``."""
        rgb = self._renderer.render()
        if self._text:
            if self._text_raster is None:
                self._text_raster = _TextRaster(self.width, self.height)
            self._text_raster.composite(rgb, self._text)
        return rgb


class _TextRaster:
    """One line of text rasterised by matplotlib's Agg canvas (no GL, public API only): white
    DejaVu Sans Mono, ``height / 28`` px (at least 10 px), on a ``TEXT_BOX_ALPHA`` black box 4 px
    from the top-left corner; one canvas reused for every frame of a size (about 4 ms a line)."""

    def __init__(self, width: int, height: int) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        size_px = max(10.0, height / 28.0)
        self.rows = min(height, int(np.ceil(2.0 * size_px)) + 4)
        fig = Figure(figsize=(width / 100.0, self.rows / 100.0), dpi=100)
        fig.patch.set_alpha(0.0)
        self._canvas = FigureCanvasAgg(fig)
        box = {
            "facecolor": "black",
            "alpha": TEXT_BOX_ALPHA,
            "edgecolor": "none",
            "boxstyle": "square,pad=0.3",
        }
        self._label = fig.text(
            (4.0 + 0.3 * size_px) / width,
            1.0 - (4.0 + 0.95 * size_px) / self.rows,  # 4 px margin, 0.3 em pad, half a 1.3 em line
            "",
            color="white",
            fontsize=size_px * 72.0 / 100.0,  # points at 100 dpi
            family="DejaVu Sans Mono",
            va="center",
            bbox=box,
        )

    def composite(self, rgb: NDArray[np.uint8], text: str) -> None:
        """Draw ``text`` onto ``rgb`` (height, width, 3) uint8, in place."""
        self._label.set_text(text)
        self._canvas.draw()
        over = np.asarray(self._canvas.buffer_rgba())  # (rows, width, 4), straight alpha
        alpha = over[..., 3:].astype(np.float32) / 255.0
        top = rgb[: self.rows].astype(np.float32)
        rgb[: self.rows] = np.rint(top + alpha * (over[..., :3] - top)).astype(np.uint8)


def gripper_outline(
    pose: NDArray[np.float64], aperture_m: float, *, hand: Hand | None = None
) -> list[NDArray[np.float64]]:
    """Polylines (k, 2) in world (x, z) of the gripper drawn at TCP ``pose`` (3,) with its fingers
    at ``aperture_m``: the palm's rectangle, the two fingers from the fingertips up to the palm and
    the fingertip circles, with the dimensions of ``hand`` (the scene's; default the shipped
    gripper's)."""
    hand = shipped_hand() if hand is None else hand
    w, z0, z1 = hand.palm_half_extents_m[0], hand.palm_bottom_m, hand.palm_top_m
    r = hand.fingertip_radius_m
    half = aperture_m / 2.0
    a = np.linspace(0.0, 2.0 * np.pi, 17)
    circle = r * np.stack([np.cos(a), np.sin(a)], -1)
    local = [
        np.array([[-w, z0], [w, z0], [w, z1], [-w, z1], [-w, z0]]),
        np.array([[-half, r], [-half, z0]]),
        np.array([[half, r], [half, z0]]),
        circle + np.array([-half, 0.0]),
        circle + np.array([half, 0.0]),
    ]
    return [se2.transform_points(pose, p) for p in local]


def spatial_hand_boxes(hand: SpatialHand, aperture_m: float) -> list[tuple[NDArray[np.float64], list[float]]]:
    """The spatial hand as boxes in the TCP frame at ``aperture_m``: (centre (3,), half sizes)
    of the palm, the two fingers (from the pads up to the palm) and the two pads."""
    px, py, pz = hand.pad_half_size_m
    half = 0.5 * aperture_m
    top = hand.palm_bottom_m
    out = [(np.array([0.0, 0.0, hand.palm_offset_m]), list(hand.palm_half_extents_m))]
    for side in (-1.0, 1.0):
        out.append((np.array([side * (half + px), 0.0, 0.0]), [px, py, pz]))
        finger = 0.5 * (top - pz)
        out.append((np.array([side * (half + px), 0.0, pz + finger]), [0.6 * px, 0.5 * py, finger]))
    return out


def grasp_rgba(candidate: GraspCandidate, rank: int, n: int) -> NDArray[np.float32]:
    """Overlay colour of a candidate: hue by verification (green verified, red failed), darker
    with rank; unverified ones by rank alone, yellow (best) to purple."""
    t = rank / max(1, n - 1)
    v = candidate.verification
    if v is not None:
        rgb = np.array([0.1, 0.85, 0.2] if v.ok else [0.9, 0.15, 0.1]) * (1.0 - 0.5 * t)
        return np.append(rgb, 1.0).astype(np.float32)
    return np.array([1.0 - 0.5 * t, 0.85 - 0.75 * t, 0.1 + 0.6 * t, 1.0 - 0.4 * t], np.float32)


def save_png(path: str | Path, rgb: NDArray[np.uint8]) -> Path:
    """Write an RGB frame to ``path`` (folders created)."""
    import matplotlib.image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    matplotlib.image.imsave(path, rgb)
    return path
