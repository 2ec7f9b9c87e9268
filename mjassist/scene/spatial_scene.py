"""Spatial scenes: the free-floating gripper over a table of free-joint props, settled.

``SpatialScene.generate(seed, n_objects)`` builds procedural clutter with ``mujoco.MjSpec``;
``SpatialScene.from_mjcf(path)`` takes a user's file of free-joint bodies. Both end settled in
physics (the same rules as the planar world: a seed always gives the same scene, draws that do
not come to rest are replaced by the seed's next draw) and hold the compiled model, the settled
state and per-object metadata. The planar sibling is ``scene.Scene``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import mujoco
import numpy as np
from numpy.typing import NDArray

from mjassist.errors import InvalidArgumentError, SceneError, SceneFileError
from mjassist.hands.spatial import SpatialGripperIndex
from mjassist.hands.spatial_hand import SpatialHand
from mjassist.names import Robot
from mjassist.resources import SPATIAL_SCENE, model_file
from mjassist.scene.checks import MAX_PENETRATION_M, check_finite_model, deepest_contact
from mjassist.scene.physics import NotSettledError, settle_into_home_key
from mjassist.scene.scene import check_count, check_seed, first_settled_draw
from mjassist.scene.spatial_clutter import SpatialPlacer, place_spatial_props
from mjassist.scene.spatial_info import TABLE_GEOM, spatial_object_infos
from mjassist.scene.spatial_objects import (
    SpatialObjectInfo,
    SpatialPropSpec,
    add_spatial_prop,
    sample_spatial_prop,
)
from mjassist.scene.spatial_user import (
    check_spatial_overlaps,
    load_spatial_objects,
    spatial_not_settled_message,
)
from mjassist.scene.user_scene import one_line

if TYPE_CHECKING:
    from mjassist.hands.jaco import JacoIndex

log = logging.getLogger(__name__)

TABLE_HALF_X_M = 0.40  # a settled prop whose centre lies beyond the table top has fallen off
TABLE_HALF_Y_M = 0.30
PARK_X_M = 5.0  # props wait here, far from the table, until they are placed


def base_spatial_spec(path: str | Path | None = None) -> mujoco.MjSpec:
    """A fresh spec of the spatial base scene: the shipped ``spatial_gripper/scene.xml``
    (gripper, table, lights, cameras), or the file at ``path`` that provides the same."""
    file = model_file(SPATIAL_SCENE) if path is None else Path(path)
    if not file.is_file():
        raise InvalidArgumentError(f"base scene file {str(file)!r} does not exist")
    return mujoco.MjSpec.from_file(str(file))


@dataclass(frozen=True, eq=False)
class SpatialScene:
    """A settled spatial scene. ``qpos``/``qvel``/``ctrl`` (nq,), (nv,), (nu,) and the mocap
    target's ``mocap_pos`` (nmocap, 3) / ``mocap_quat`` (nmocap, 4) are the settled state.

    ``geom_object``: (ngeom,) object id of each geom, -1 for the table, floor, gripper and world.
    ``spec``: the spec the model was compiled from (its ``home`` key holds the settled state);
    copy it before changing it. ``hand`` describes the gripper; ``table_top_z_m`` is the
    support's height. ``robot`` carries the gripper: ``floating`` (``gripper`` a
    ``SpatialGripperIndex``) or ``jaco`` (a ``JacoIndex``, see ``arm_scene``), whose
    ``hand_scene`` is the same clutter with the floating gripper, where the grasp stages run.
    """

    world: ClassVar[str] = "spatial"

    model: mujoco.MjModel
    spec: mujoco.MjSpec
    qpos: NDArray[np.float64]
    qvel: NDArray[np.float64]
    ctrl: NDArray[np.float64]
    mocap_pos: NDArray[np.float64]
    mocap_quat: NDArray[np.float64]
    objects: tuple[SpatialObjectInfo, ...]
    geom_object: NDArray[np.int64]
    gripper: SpatialGripperIndex | JacoIndex
    hand: SpatialHand
    table_top_z_m: float
    seed: int | None
    source: str
    settle_time_s: float
    robot: Robot = Robot.FLOATING
    hand_scene: SpatialScene | None = None

    @classmethod
    def generate(
        cls,
        seed: int,
        n_objects: int = 8,
        *,
        max_settle_time_s: float = 5.0,
        base_scene: str | Path | None = None,
    ) -> SpatialScene:
        """Procedural clutter on the table from ``seed``: the same seed gives the same scene,
        bit for bit. ``base_scene``: an MJCF file to build on instead of the shipped one."""
        seed, n_objects = check_seed(seed), check_count(n_objects)
        return first_settled_draw(
            seed,
            n_objects,
            lambda rng: cls._generate_once(rng, seed, n_objects, max_settle_time_s, base_scene),
        )

    @classmethod
    def _generate_once(
        cls,
        rng: np.random.Generator,
        seed: int,
        n_objects: int,
        max_settle_time_s: float,
        base_scene: str | Path | None,
    ) -> SpatialScene:
        props = [sample_spatial_prop(rng, i) for i in range(n_objects)]
        spec, model, data, names, placer = _build(props, base_scene)
        place_spatial_props(rng, placer, props)
        scene = cls._finish(
            model, spec, data, names, seed, f"generated(seed={seed}, world=spatial)", max_settle_time_s
        )
        strays = [
            o.name
            for o in scene.objects
            if abs(o.pose[0]) > TABLE_HALF_X_M
            or abs(o.pose[1]) > TABLE_HALF_Y_M
            or o.pose[2] < scene.table_top_z_m
        ]
        if strays:
            raise SceneError(f"objects {strays} fell off the table")
        depth, pair = deepest_contact(model, scene.new_data(), [o.body_id for o in scene.objects])
        if depth > MAX_PENETRATION_M:
            raise SceneError(f"settled objects interpenetrate by {depth * 1e3:.2f} mm (geoms {pair})")
        return scene

    @classmethod
    def from_mjcf(
        cls, path: str | Path, *, max_settle_time_s: float = 10.0, base_scene: str | Path | None = None
    ) -> SpatialScene:
        """A scene from a user's MJCF file of free-joint bodies (see ``spatial_user``), merged
        into ``base_scene`` (default the shipped spatial scene, see ``base_spatial_spec``).

        Raises SceneFileError if the file breaks the contract: missing, unparsable, a NaN or inf
        anywhere, a body without exactly one free joint, objects overlapping (each other or the
        gripper at its home pose) in the file or once settled, or objects that do not come to rest.
        """
        path = Path(path)
        spec, names = load_spatial_objects(path, base_spatial_spec(base_scene))
        try:
            model = spec.compile()
        except ValueError as err:  # MuJoCo reports compile errors as ValueError
            raise SceneFileError(
                f"{path}: the objects do not compile with the gripper scene: {one_line(err)}"
            ) from err
        check_finite_model(model, path)  # before any mj_forward: a NaN pose crashes it
        data = mujoco.MjData(model)
        _reset_home(model, data)
        gripper = SpatialGripperIndex.from_model(model)
        check_spatial_overlaps(model, data, names, gripper, path, settled=False)
        try:
            scene = cls._finish(model, spec, data, names, None, str(path), max_settle_time_s)
        except NotSettledError as err:
            raise SceneFileError(
                spatial_not_settled_message(model, err, names, path, max_settle_time_s)
            ) from err
        check_spatial_overlaps(model, scene.new_data(), names, gripper, path, settled=True)
        return scene

    @classmethod
    def _finish(
        cls,
        model: mujoco.MjModel,
        spec: mujoco.MjSpec,
        data: mujoco.MjData,
        names: list[str],
        seed: int | None,
        source: str,
        max_settle_time_s: float,
    ) -> SpatialScene:
        gripper, hand = SpatialGripperIndex.from_model(model), SpatialHand.from_model(model)
        t, body_ids, geom_object = settle_into_home_key(model, spec, data, names, source, max_settle_time_s)
        table = model.geom(TABLE_GEOM)
        top = (
            float(table.pos[2] + table.size[2])
            if table.type[0] == mujoco.mjtGeom.mjGEOM_BOX
            else float(table.pos[2])
        )
        return cls(
            model=model,
            spec=spec,
            qpos=data.qpos.copy(),
            qvel=data.qvel.copy(),
            ctrl=data.ctrl.copy(),
            mocap_pos=data.mocap_pos.copy(),
            mocap_quat=data.mocap_quat.copy(),
            objects=spatial_object_infos(model, data, names, body_ids, geom_object),
            geom_object=geom_object,
            gripper=gripper,
            hand=hand,
            table_top_z_m=top,
            seed=seed,
            source=source,
            settle_time_s=t,
        )

    @property
    def grasp_scene(self) -> SpatialScene:
        """The scene the grasp stages run on: this one, or for an arm its free-floating twin."""
        return self if self.hand_scene is None else self.hand_scene

    @property
    def floating(self) -> SpatialGripperIndex:
        """The free-floating gripper's index; InvalidArgumentError on a scene with an arm."""
        if not isinstance(self.gripper, SpatialGripperIndex):
            raise InvalidArgumentError(
                f"this needs the free-floating gripper; the scene has the robot {self.robot.value!r}"
            )
        return self.gripper

    def with_robot(self, robot: Robot | str) -> SpatialScene:
        """This clutter with ``robot`` carrying the gripper ("floating" or "jaco")."""
        robot = Robot.parse(robot)
        if robot is self.robot:
            return self
        if robot is Robot.FLOATING:
            assert self.hand_scene is not None  # an arm's scene always has its floating twin
            return self.hand_scene
        from mjassist.scene.arm_scene import jaco_scene  # mink only when an arm is asked for

        return jaco_scene(self.grasp_scene)

    def new_data(self) -> mujoco.MjData:
        """A fresh ``MjData`` at the settled state, forward-computed."""
        data = mujoco.MjData(self.model)
        data.qpos[:] = self.qpos
        data.qvel[:] = self.qvel
        data.ctrl[:] = self.ctrl
        data.mocap_pos[:] = self.mocap_pos
        data.mocap_quat[:] = self.mocap_quat
        if self.robot is not Robot.FLOATING:
            self.gripper.sync(data)  # type: ignore[union-attr]  # an arm's index
        mujoco.mj_forward(self.model, data)
        return data

    def object_poses(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """(n, 7) current world poses (x, y, z, qw, qx, qy, qz) of the objects' bodies."""
        ids = [o.body_id for o in self.objects]
        return np.concatenate([data.xpos[ids], data.xquat[ids]], axis=1).reshape(-1, 7)

    def summary(self) -> str:
        kinds: dict[str, int] = {}
        for o in self.objects:
            kinds[o.shape.value] = kinds.get(o.shape.value, 0) + 1
        parts = ", ".join(f"{v} {k}" for k, v in sorted(kinds.items()))
        return f"{self.source}: {len(self.objects)} objects ({parts}), settled in {self.settle_time_s:.2f} s"


def _build(
    props: list[SpatialPropSpec], base_scene: str | Path | None = None
) -> tuple[mujoco.MjSpec, mujoco.MjModel, mujoco.MjData, list[str], SpatialPlacer]:
    """Compile the base scene with ``props`` added, every prop parked apart far from the table,
    and a placer ready to drop them one by one."""
    spec = base_spatial_spec(base_scene)
    names = [f"object_{i}" for i in range(len(props))]
    for prop, name in zip(props, names, strict=True):
        add_spatial_prop(spec, prop, name)
    model = spec.compile()
    data = mujoco.MjData(model)
    _reset_home(model, data)
    adr = [int(model.joint(f"{n}_free").qposadr[0]) for n in names]
    geoms = [np.flatnonzero(model.geom_bodyid == model.body(n).id) for n in names]
    for i, a in enumerate(adr):
        data.qpos[a : a + 7] = [PARK_X_M + 0.5 * i, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0]
    placer = SpatialPlacer(model, data, adr, geoms, [model.geom(TABLE_GEOM).id])
    return spec, model, data, names, placer


def _reset_home(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Reset to the ``home`` keyframe (the gripper waits above the table, open); MuJoCo pads a
    keyframe shorter than the model with ``qpos0``, so props keep their bodies' poses."""
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
