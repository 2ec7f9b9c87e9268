"""Rerun recordings of a scene and what was sensed of it, in either world.

``record_scene(scene, "scene.rrd", features=...)`` writes one ``.rrd`` file (its own
``rerun.RecordingStream``, no viewer; written atomically, as ``recording.AtomicRecording`` writes).
The entity hierarchy is the trial recordings' (see
``recording``): the support at ``/world/floor`` (planar, a line) or ``/world/table`` (spatial, a
box), each object at ``/world/objects/<name>``, the sensed surface at ``/world/features/points``
and ``/world/features/normals``. Spatial scenes are logged in 3D, world frame, m: each object's
mesh (body frame, static) at ``/world/objects/<name>/mesh`` under a ``Transform3D`` at
``/world/objects/<name>`` that carries its pose on the ``sim_time`` timeline, so later stages
(trials) move it by logging poses only (``log_object_poses``). Planar scenes use the trial
recordings' 2D conventions (world (x, z) logged as (x, -z)).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import NDArray

from mjassist.arrays import FloatArray
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.perception.features import SurfaceFeatures
from mjassist.perception.surface3d import SpatialFeatures
from mjassist.scene.scene import Scene
from mjassist.scene.spatial_scene import TABLE_GEOM, SpatialScene
from mjassist.viz.recording import FLOOR_HALF_WIDTH_M, THIN, TIMELINE, AtomicRecording, _xy
from mjassist.viz.render import NORMAL_TICK_M, SPATIAL_TICK_M, curvature_rgba, spatial_curvature_rgba

POINT_RADIUS_M = 0.0012


def scene_blueprint(*, spatial: bool) -> rrb.Blueprint:
    """One world view: 3D for spatial scenes, 2D (x right, z up) for planar ones."""
    view: rrb.View = (
        rrb.Spatial3DView(origin="/world", name="World (z up, m)")
        if spatial
        else rrb.Spatial2DView(origin="/world", name="World (x right, z up, m)")
    )
    return rrb.Blueprint(view, rrb.TimePanel(timeline=TIMELINE), collapse_panels=True)


def _xyzw(quat_wxyz: FloatArray) -> FloatArray:
    """MuJoCo's (w, x, y, z) quaternions as rerun's (x, y, z, w)."""
    return np.asarray(quat_wxyz, dtype=np.float64)[..., [1, 2, 3, 0]]


class SceneRecording(AtomicRecording):
    """A ``.rrd`` file of one scene being written; a clean close moves the complete file to
    ``path`` (see ``AtomicRecording``).

    >>> with SceneRecording("out/scene.rrd", scene) as rec:
    ...     rec.log_scene(features)
    ...     rec.log_object_poses(time_s, poses)   # (T,), (T, n, 7): a spatial scene moving
    """

    def __init__(
        self, path: str | Path, scene: Scene | SpatialScene, *, application_id: str = "mjassist"
    ) -> None:
        if not isinstance(scene, Scene | SpatialScene):
            raise InvalidTypeError(f"scene must be a Scene or SpatialScene; got {type(scene).__name__}")
        self.scene = scene
        super().__init__(path, application_id, scene_blueprint(spatial=isinstance(scene, SpatialScene)))
        self.stream.send_recording_name(f"scene {scene.source}")

    def __enter__(self) -> SceneRecording:
        return self

    def log_scene(self, features: SurfaceFeatures | SpatialFeatures | None = None) -> None:
        """The support, every object at its settled pose (at sim_time 0) and the features."""
        scene, s = self.scene, self.stream
        if isinstance(scene, SpatialScene):
            table = scene.model.geom(TABLE_GEOM)
            box = rr.Boxes3D(centers=[table.pos], half_sizes=[table.size], colors=[150, 120, 90])
            s.log("/world/table", box, static=True)
            for obj in scene.objects:
                mesh = rr.Mesh3D(
                    vertex_positions=obj.mesh_vertices,
                    triangle_indices=obj.mesh_faces,
                    albedo_factor=scene.model.geom_rgba[obj.geom_ids[0]],
                )
                s.log(f"/world/objects/{obj.name}/mesh", mesh, static=True)
            poses = np.stack([o.pose for o in scene.objects])[None]
            self.log_object_poses(np.zeros(1), poses)
        else:
            floor = _xy(np.array([[-FLOOR_HALF_WIDTH_M, 0.0], [FLOOR_HALF_WIDTH_M, 0.0]]))
            s.log("/world/floor", rr.LineStrips2D([floor], colors=[120, 120, 120], radii=THIN), static=True)
            for planar in scene.objects:
                outline = planar.outline_world()
                strip = rr.LineStrips2D(
                    [_xy(np.vstack([outline, outline[:1]]))],
                    colors=scene.model.geom_rgba[planar.geom_ids[0]],
                    radii=THIN,
                )
                s.log(f"/world/objects/{planar.name}", strip, static=True)
        if features is not None:
            self._log_features(features)

    def _log_features(self, f: SurfaceFeatures | SpatialFeatures) -> None:
        s = self.stream
        if isinstance(f, SpatialFeatures):
            colours = spatial_curvature_rgba(f.curvatures)
            s.log(
                "/world/features/points",
                rr.Points3D(f.points, colors=colours, radii=POINT_RADIUS_M),
                static=True,
            )
            arrows = rr.Arrows3D(
                origins=f.points, vectors=SPATIAL_TICK_M * f.normals, colors=colours, radii=3e-4
            )
            s.log("/world/features/normals", arrows, static=True)
            return
        s.log(
            "/world/features/points",
            rr.Points2D(_xy(f.points), colors=curvature_rgba(f.curvature)),
            static=True,
        )
        normals = rr.Arrows2D(origins=_xy(f.points), vectors=_xy(NORMAL_TICK_M * f.normals), radii=THIN)
        s.log("/world/features/normals", normals, static=True)

    def log_object_poses(self, time_s: NDArray[np.float64], poses: NDArray[np.float64]) -> None:
        """The spatial objects' world poses ``poses`` (T, n, 7) at ``time_s`` (T,) s, one
        ``Transform3D`` column per object."""
        if not isinstance(self.scene, SpatialScene):
            raise InvalidArgumentError("log_object_poses takes a spatial scene's (T, n, 7) poses")
        t = np.asarray(time_s, dtype=np.float64)
        p = np.asarray(poses, dtype=np.float64)
        n = len(self.scene.objects)
        if t.ndim != 1 or p.shape != (len(t), n, 7) or not (np.isfinite(t).all() and np.isfinite(p).all()):
            raise InvalidArgumentError(
                f"need finite time_s (T,) and poses (T, {n}, 7); got {t.shape} and {p.shape}"
            )
        times = [rr.TimeColumn(TIMELINE, duration=t)]
        for j, obj in enumerate(self.scene.objects):
            columns = rr.Transform3D.columns(translation=p[:, j, :3], quaternion=_xyzw(p[:, j, 3:]))
            self.stream.send_columns(f"/world/objects/{obj.name}", times, columns)


def record_scene(
    scene: Scene | SpatialScene,
    path: str | Path,
    *,
    features: SurfaceFeatures | SpatialFeatures | None = None,
    application_id: str = "mjassist",
) -> Path:
    """Write ``scene`` (and its ``features``) to the ``.rrd`` file ``path``; returns the path."""
    with SceneRecording(path, scene, application_id=application_id) as rec:
        rec.log_scene(features)
    return rec.path
