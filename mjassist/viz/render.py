"""Offscreen rendering of scenes with overlays (sensed features, grasp candidates, polylines,
arrows) drawn into MuJoCo's scene as extra ``mjvGeom``s, and text (a panel of lines, labels at
projected points) composited on the pixels.

Text is drawn from a ``GlyphAtlas``: the printable ASCII glyphs of DejaVu Sans Mono rasterised
once per size by matplotlib's Agg canvas (public, antialiased, GL-independent) and laid out on the
font's monospace advance with numpy. Agg's own per-frame layout cost 15-55 ms a frame on this
project's panels; the atlas under 1 ms. MuJoCo's ``mjGEOM_LABEL`` font drops digit strokes below
150 % and is fixed with the renderer, illegible at 320x240.
"""

from __future__ import annotations

import copy
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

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
FONT_FAMILY = "DejaVu Sans Mono"  # ships with matplotlib: the same glyphs on every machine
TEXT_MARGIN_PX = 4  # the text panel's distance from the frame's top-left corner
LINE_PITCH_EM = 1.78  # the panel's line spacing: each line's box abuts the next
LABEL_EM = 0.8  # labels' text size, of the panel's
LABEL_BOX_ALPHA = 0.85
# Frames are rendered from a copy of the model with the shadow map at this many texels per 640
# frame px: 1024 looks the same as the shipped 4096 at 640x480 and halves the spatial frame time
# on CPU Mesa (the depth pass of a 4096^2 map costs more than the frame).
SHADOW_MAP_PX_PER_640 = 1024
PLANE_QUADS = 64  # planes' grids in frames, each way (see ``render_model``)
_EYE = np.eye(3).ravel()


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
            _EYE,
            np.asarray(rgba, np.float32),
        )
        geom.castshadow = 0  # an overlay, not a thing in the scene (nor in the shadow pass)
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

    # -- Spatial primitives (world frame, m): used by ``spatial_video``; the planar ones are above. --

    def draw_polyline3d(self, points: ArrayLike, rgba: ArrayLike, width: float = 2.0) -> None:
        """Line segments through ``points`` (k, 3) world m, ``width`` px wide."""
        for a, b in itertools.pairwise(np.asarray(points, float)):
            geom = self._add(mujoco.mjtGeom.mjGEOM_LINE, [1, 0, 0], a, rgba)
            if geom is not None:
                mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, width, a, b)

    def draw_flat_box(self, centre: ArrayLike, half_sizes: ArrayLike, rgba: ArrayLike) -> None:
        """An axis-aligned box centred at ``centre`` (3,) with ``half_sizes`` (3,), world m."""
        self._add(mujoco.mjtGeom.mjGEOM_BOX, half_sizes, centre, rgba)

    def draw_arrow3d(
        self, start: ArrayLike, end: ArrayLike, rgba: ArrayLike, radius_m: float = 0.002
    ) -> None:
        """A shaded arrow from ``start`` to ``end`` (3,) world m, shaft radius ``radius_m``."""
        a, b = np.asarray(start, float), np.asarray(end, float)
        geom = self._add(mujoco.mjtGeom.mjGEOM_ARROW, [radius_m, radius_m, 1.0], a, rgba)
        if geom is not None:
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, radius_m, a, b)
            geom.emission = 0.4  # stays bright whatever the lighting

    def draw_ellipsoid(self, centre: ArrayLike, half_m: ArrayLike, mat: ArrayLike, rgba: ArrayLike) -> None:
        """An ellipsoid at ``centre`` (3,) world m with half axes ``half_m`` (3,) along the columns
        of the rotation ``mat`` (3, 3)."""
        geom = self._add(mujoco.mjtGeom.mjGEOM_ELLIPSOID, half_m, centre, rgba)
        if geom is not None:
            geom.mat[:] = np.asarray(mat, float)

    def draw_sphere(self, centre: ArrayLike, radius_m: float, rgba: ArrayLike) -> None:
        """A marker sphere at ``centre`` (3,) world m that casts no shadow."""
        geom = self._add(mujoco.mjtGeom.mjGEOM_SPHERE, [radius_m, 0, 0], centre, rgba)
        if geom is not None:
            geom.emission = 0.3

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

    Custom overlays: ``update(data)``, then ``draw_*`` calls (geoms in the scene; ``draw_text`` and
    ``draw_label`` composited on the pixels), then ``pixels()``. It renders from
    ``render_model(scene.model, width, height)`` (see there) and renders one frame of the model's
    default state when made: Mesa's very first frame differs from later ones by a level or two,
    so every frame it returns is rendered alike. ``shadows=False`` skips the shadow pass and
    ``multisample=False`` the model's multisampling (4x, antialiased edges): each about 2x
    faster on CPU Mesa.
    """

    def __init__(
        self,
        scene: Scene | SpatialScene,
        *,
        width: int = 640,
        height: int = 480,
        camera: str | mujoco.MjvCamera | None = None,
        shadows: bool = True,
        multisample: bool = True,
    ) -> None:
        camera = check_view(scene, width, height, camera)
        self.scene, self.camera = scene, camera
        self.width, self.height = int(width), int(height)
        model = render_model(scene.model, self.width, self.height, multisample=multisample)
        self._renderer = mujoco.Renderer(model, height=height, width=width, max_geom=20000)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        super().__init__(self._renderer.scene)
        self._lines: list[str] = []
        self._labels: list[
            tuple[str, NDArray[np.float64], ArrayLike, ArrayLike, ArrayLike | None, float | None]
        ] = []
        self._panel: TextPanel | None = None
        self._label_atlas: GlyphAtlas | None = None
        self.labels: list[PlacedLabel] = []  # where ``pixels()`` put the labels it drew
        warm = mujoco.MjData(scene.model)
        mujoco.mj_forward(scene.model, warm)
        self.update(warm)
        self._renderer.render()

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

    def draw_text(self, text: str | Sequence[str]) -> None:
        """``text`` (one line, or a sequence of lines) at the frame's top-left, white on
        translucent black boxes (``TextPanel``); composited onto the pixels by ``pixels()``."""
        self._lines = [text] if isinstance(text, str) else [str(line) for line in text]

    def draw_label(
        self,
        text: str,
        point: ArrayLike,
        *,
        fg: ArrayLike = (0.0, 0.0, 0.0),
        bg: ArrayLike = (1.0, 1.0, 1.0),
        ring: ArrayLike | None = None,
        beside_px: float | None = None,
    ) -> None:
        """A short label (``fg`` text on a ``bg`` box, RGB in [0, 1], framed in ``ring`` if
        given) centred where the camera sees ``point`` (3,) world m, or with its left edge
        ``beside_px`` to the right of it; moved up or down to clear earlier labels and the text
        panel. Composited by ``pixels()``, which lists it in ``labels``."""
        self._labels.append((str(text), np.asarray(point, float).reshape(3), fg, bg, ring, beside_px))

    def project(self, points: ArrayLike) -> NDArray[np.float64]:
        """(k, 2) pixel (column, row) of world ``points`` (k, 3) m as the camera of the last
        ``update`` sees them (NaN for points behind it)."""
        scn = self._renderer.scene
        cam = mujoco.mjv_averageCamera(scn.camera[0], scn.camera[1])
        forward, up = np.asarray(cam.forward, float), np.asarray(cam.up, float)
        right = np.cross(forward, up)
        v = np.asarray(points, float).reshape(-1, 3) - np.asarray(cam.pos, float)
        depth = v @ forward
        near, bottom, top = cam.frustum_near, cam.frustum_bottom, cam.frustum_top
        half_w = cam.frustum_width or 0.5 * (top - bottom) * self.width / self.height
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(depth > 1e-9, near / depth, np.nan)
        x = (v @ right * scale - cam.frustum_center + half_w) / (2.0 * half_w) * self.width
        y = (top - v @ up * scale) / (top - bottom) * self.height
        return np.stack([x, y], axis=-1)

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
        self._lines, self._labels = [], []

    def pixels(self) -> NDArray[np.uint8]:
        """(height, width, 3) RGB frame of the scene as it stands, with what was drawn since ``update``."""
        rgb = self._renderer.render()
        avoid: list[tuple[int, int, int, int]] = []
        if self._lines:
            if self._panel is None:
                self._panel = TextPanel(self.width, self.height)
            avoid.append(self._panel.composite(rgb, self._lines))
        self.labels = []
        if self._labels:
            if self._label_atlas is None:
                self._label_atlas = GlyphAtlas(LABEL_EM * text_size_px(self.height))
            where = self.project(np.array([label[1] for label in self._labels]))
            for (text, _, fg, bg, ring, beside), xy in zip(self._labels, where, strict=True):
                if not np.all(np.isfinite(xy)):
                    continue  # behind the camera
                box = place_label(
                    self._label_atlas, text, xy, avoid, self.width, self.height, beside_px=beside
                )
                paint_label(rgb, self._label_atlas, text, box, fg=fg, bg=bg, ring=ring)
                avoid.append(box)
                self.labels.append(PlacedLabel(text, box))
        return rgb


def check_view(
    scene: Scene | SpatialScene, width: int, height: int, camera: str | mujoco.MjvCamera | None
) -> str | mujoco.MjvCamera:
    """``camera`` (None: the world's default) if the scene has it and ``width`` x ``height`` fits
    the model's offscreen buffer; what ``SceneRenderer`` checks, without making a GL context."""
    if camera is None:
        camera = "overview" if isinstance(scene, SpatialScene) else "front"
    offw, offh = scene.model.vis.global_.offwidth, scene.model.vis.global_.offheight
    if not (16 <= width <= offw and 16 <= height <= offh):
        raise InvalidArgumentError(
            f"frame {width}x{height} must be between 16x16 and the model's offscreen buffer {offw}x{offh}"
        )
    if isinstance(camera, mujoco.MjvCamera):
        return camera  # a free camera (e.g. ``spatial_video.framing_camera``): nothing to look up
    if mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        cams = [scene.model.camera(i).name for i in range(scene.model.ncam)]
        raise InvalidArgumentError(f"no camera {camera!r}; the scene has {cams}")
    return camera


def render_model(
    model: mujoco.MjModel, width: int, height: int, *, multisample: bool = True
) -> mujoco.MjModel:
    """A copy of ``model`` to render ``width`` x ``height`` frames from, cheaper on CPU Mesa and
    alike at that size (the physics never sees it):

    - the offscreen buffer is the frame's size (the model's is 1280x960 with 4x multisampling,
      cleared and resolved every frame);
    - the shadow map has ``SHADOW_MAP_PX_PER_640`` texels per 640 px of the frame's longer side
      (at most the model's own);
    - infinite planes (size 0 0, the floor) are finite, reaching 0.9 of the far clipping
      distance each way from their centre, in at most ``PLANE_QUADS`` quads each way: MuJoCo
      draws an infinite plane, and a finite one at the floor's 5 cm grid spacing, as 200x200
      quads in every pass (lit per vertex, so a few dozen look the same): half the frame time
      of both worlds on Mesa. The haze MuJoCo blends into an infinite plane's horizon is gone:
      the far floor meets the sky in a sharp line;
    - without multisampling if ``multisample`` is False (aliased edges, half the frame time).
    """
    m = copy.deepcopy(model)
    m.vis.global_.offwidth, m.vis.global_.offheight = int(width), int(height)
    shadow = SHADOW_MAP_PX_PER_640 * math.ceil(max(width, height) / 640)
    m.vis.quality.shadowsize = min(int(model.vis.quality.shadowsize), shadow)
    if not multisample:
        m.vis.quality.offsamples = 0
    half_m = 0.9 * m.vis.map.zfar * m.stat.extent
    for g in np.flatnonzero(m.geom_type == mujoco.mjtGeom.mjGEOM_PLANE):
        size = m.geom_size[g]
        size[:2] = np.where(size[:2] <= 0.0, half_m, size[:2])
        size[2] = max(size[2], 2.0 * size[:2].max() / PLANE_QUADS)  # the grid spacing
    return m


def text_size_px(height: int) -> float:
    """The text panel's font size in px for frames ``height`` px tall (at least 10 px)."""
    return max(10.0, height / 28.0)


class GlyphAtlas:
    """The printable ASCII glyphs of ``FONT_FAMILY`` at ``size_px``, rasterised once by matplotlib's
    Agg canvas as alpha masks (``rows`` x ``cell`` px each, the glyph's origin ``pad`` px from the
    left, its baseline at row ``baseline``), and ``advance`` px, the font's monospace advance."""

    CHARS = "".join(map(chr, range(32, 127)))

    def __init__(self, size_px: float) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.transforms import IdentityTransform

        self.size_px = float(size_px)
        self.pad = pad = math.ceil(0.3 * size_px)  # room for antialiased edges and overhangs
        self.cell = cell = math.ceil(0.65 * size_px) + 2 * pad
        self.rows = rows = math.ceil(1.3 * size_px) + 2 * pad
        self.baseline = pad + math.ceil(size_px)  # DejaVu's ascent is 0.93 em, its descent 0.24
        n = len(self.CHARS)
        # Half a pixel more each way: Agg's canvas is int(figsize * dpi) px, which float error
        # can round down; the glyphs are placed in pixels (origin bottom-left), not fractions.
        fig = Figure(figsize=((n * cell + 0.5) / 100.0, (rows + 0.5) / 100.0), dpi=100)
        fig.patch.set_alpha(0.0)
        canvas = FigureCanvasAgg(fig)
        style: dict[str, Any] = {
            "fontsize": size_px * 72.0 / 100.0,  # points at 100 dpi
            "family": FONT_FAMILY,
            "va": "baseline",
            "ha": "left",
            "transform": IdentityTransform(),
        }
        probe = fig.text(0.0, 0.0, "0" * 50, **style)
        self.advance = float(probe.get_window_extent(canvas.get_renderer()).width) / 50.0
        probe.remove()
        for k, char in enumerate(self.CHARS):
            fig.text(k * cell + pad, rows - self.baseline, char, color="white", **style)
        canvas.draw()
        alpha = np.asarray(canvas.buffer_rgba())[:rows, : n * cell, 3].astype(np.float32) / 255.0
        self._glyphs = np.ascontiguousarray(
            alpha.reshape(rows, n, cell).transpose(1, 0, 2)
        )  # (n, rows, cell)

    def width_px(self, n_chars: int) -> int:
        """Pixels ``n_chars`` characters advance."""
        return round(n_chars * self.advance)

    def line(self, text: str) -> NDArray[np.float32]:
        """(rows, cols) alpha of ``text`` on one line (origin ``pad`` px from the left; characters
        outside printable ASCII as '?')."""
        out = np.zeros((self.rows, self.width_px(len(text)) + self.cell + self.pad), np.float32)
        for j, char in enumerate(text):
            k = ord(char) - 32
            k = k if 0 <= k < len(self.CHARS) else ord("?") - 32
            if k:  # 0 is the space
                x = round(j * self.advance)
                cols = out[:, x : x + self.cell]
                np.maximum(cols, self._glyphs[k], out=cols)
        return out


def _paint(
    rgb: NDArray[np.uint8], top: int, left: int, alpha: NDArray[np.float32], colour: ArrayLike
) -> None:
    """Blend ``colour`` (3,) RGB in [0, 1] onto ``rgb`` with ``alpha`` (h, w) placed at (``top``,
    ``left``) px, clipped to the frame; in place."""
    h, w = alpha.shape
    y0, x0 = max(top, 0), max(left, 0)
    y1, x1 = min(top + h, rgb.shape[0]), min(left + w, rgb.shape[1])
    if y1 <= y0 or x1 <= x0:
        return
    a = alpha[y0 - top : y1 - top, x0 - left : x1 - left, None]
    region = rgb[y0:y1, x0:x1].astype(np.float32)
    target = 255.0 * np.asarray(colour, np.float32)[:3]
    rgb[y0:y1, x0:x1] = np.rint(region + a * (target - region)).astype(np.uint8)


class TextPanel:
    """Lines of white ``FONT_FAMILY`` text, ``text_size_px(height)`` px, at a frame's top left on
    ``TEXT_BOX_ALPHA`` black boxes padded to one width, each ``LINE_PITCH_EM`` em tall."""

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = int(width), int(height)
        self.atlas = GlyphAtlas(text_size_px(height))
        self.pitch = round(LINE_PITCH_EM * self.atlas.size_px)
        self.pad = round(0.3 * self.atlas.size_px)

    def composite(self, rgb: NDArray[np.uint8], lines: Sequence[str]) -> tuple[int, int, int, int]:
        """Draw ``lines`` onto ``rgb`` (height, width, 3) uint8, in place; returns the panel's box
        (left, top, right, bottom) px."""
        if not lines:
            return (0, 0, 0, 0)
        box_w = self.atlas.width_px(max(len(line) for line in lines)) + 2 * self.pad
        box = np.full((self.pitch, box_w), TEXT_BOX_ALPHA, np.float32)
        for k, line in enumerate(lines):
            top = TEXT_MARGIN_PX + k * self.pitch
            _paint(rgb, top, TEXT_MARGIN_PX, box, (0.0, 0.0, 0.0))
            # the baseline a third of an em below the box's middle: the digits' centre on it
            baseline = top + round(0.5 * self.pitch + 0.35 * self.atlas.size_px)
            left = TEXT_MARGIN_PX + self.pad - self.atlas.pad
            _paint(rgb, baseline - self.atlas.baseline, left, self.atlas.line(line), (1.0, 1.0, 1.0))
        bottom = TEXT_MARGIN_PX + len(lines) * self.pitch
        return (TEXT_MARGIN_PX, TEXT_MARGIN_PX, TEXT_MARGIN_PX + box_w, bottom)

    @staticmethod
    def reserved(height: int, lines: int = 3) -> float:
        """The fraction of the frame height ``lines`` panel lines cover (with a margin below)."""
        pitch = round(LINE_PITCH_EM * text_size_px(height))
        return min(0.5, (lines * pitch + 2 * TEXT_MARGIN_PX) / height)


@dataclass(frozen=True)
class PlacedLabel:
    """A label ``pixels()`` drew: its text and box (left, top, right, bottom) px."""

    text: str
    box: tuple[int, int, int, int]


def place_label(
    atlas: GlyphAtlas,
    text: str,
    xy: NDArray[np.float64],
    avoid: Sequence[tuple[int, int, int, int]],
    width: int,
    height: int,
    *,
    beside_px: float | None = None,
) -> tuple[int, int, int, int]:
    """The box (left, top, right, bottom) px of label ``text`` nearest to centred on ``xy``
    (column, row) px (or with its left edge ``beside_px`` right of it) that overlaps none of
    ``avoid``: tried there, then up and down by whole boxes (up to four each way), else there."""
    ring = max(2, round(atlas.size_px / 7.0))
    w = atlas.width_px(len(text)) + 2 * round(0.25 * atlas.size_px) + 2 * ring
    h = round(1.2 * atlas.size_px) + 2 * ring
    x = xy[0] - w / 2 if beside_px is None else xy[0] + beside_px
    left = min(max(round(x), 0), width - w)
    top0 = round(xy[1] - h / 2)
    for step in (0, -1, 1, -2, 2, -3, 3, -4, 4):
        top = top0 + step * (h + 1)
        box = (left, top, left + w, top + h)
        inside = top >= 0 and top + h <= height
        if inside and not any(_overlap(box, other) for other in avoid):
            return box
    return (left, top0, left + w, top0 + h)


def paint_label(
    rgb: NDArray[np.uint8],
    atlas: GlyphAtlas,
    text: str,
    box: tuple[int, int, int, int],
    *,
    fg: ArrayLike,
    bg: ArrayLike,
    ring: ArrayLike | None,
) -> None:
    """``text`` in ``fg`` centred on a ``bg`` box (``LABEL_BOX_ALPHA``), framed in ``ring`` (opaque)
    if given, at ``box`` (left, top, right, bottom) px of ``rgb``; in place."""
    left, top, right, bottom = box
    t = max(2, round(atlas.size_px / 7.0))
    if ring is not None:
        _paint(rgb, top, left, np.ones((bottom - top, right - left), np.float32), ring)
        _paint(rgb, top + t, left + t, np.ones((bottom - top - 2 * t, right - left - 2 * t), np.float32), bg)
    else:
        _paint(rgb, top, left, np.full((bottom - top, right - left), LABEL_BOX_ALPHA, np.float32), bg)
    mask = atlas.line(text)
    x = round(0.5 * (left + right - atlas.width_px(len(text)))) - atlas.pad
    baseline = round(0.5 * (top + bottom) + 0.36 * atlas.size_px)
    _paint(rgb, baseline - atlas.baseline, x, mask, fg)


def _overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def text_rgb(bg: ArrayLike) -> tuple[float, float, float]:
    """Black or white, whichever reads better on ``bg`` (RGB in [0, 1], by its luma)."""
    r, g, b = np.asarray(bg, float)[:3]
    return (0.0, 0.0, 0.0) if 0.299 * r + 0.587 * g + 0.114 * b > 0.45 else (1.0, 1.0, 1.0)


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
