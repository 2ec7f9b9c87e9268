"""Scenes: the gripper, the floor, the range scanner's viewpoints and planar props, settled.

``Scene.generate(seed, n_objects)`` builds procedural clutter with ``mujoco.MjSpec``;
``Scene.from_mjcf(path)`` takes a user's file of planar-constrained bodies. Both end settled in
physics and hold the compiled model, the settled joint state and per-object metadata.
"""

from __future__ import annotations

import logging
import numbers
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, TypeVar

import mujoco
import numpy as np
from numpy.typing import NDArray

from mjassist.errors import InvalidArgumentError, InvalidTypeError, SceneError, SceneFileError
from mjassist.geometry import plane
from mjassist.hands.gripper import GripperIndex
from mjassist.hands.hand import Hand
from mjassist.resources import PLANAR_SCENE, model_file
from mjassist.scene.checks import check_finite_model, check_overlaps, not_settled_message
from mjassist.scene.clutter import Placer, place_props
from mjassist.scene.objects import ObjectInfo, PropSpec, add_prop, sample_prop
from mjassist.scene.outline import object_infos
from mjassist.scene.physics import NotSettledError, settle_into_home_key
from mjassist.scene.user_scene import check_in_plane, load_user_objects, one_line

log = logging.getLogger(__name__)

MAX_OBJECTS = 12  # a 0.6 m wide floor takes about 12 props of up to 7 cm, counting stacks
GENERATE_ATTEMPTS = 12
MAX_ABS_X_M = 0.40  # a settled prop farther out than this has left the scanned workspace
PARK_X_M = 5.0  # props wait here, far outside the workspace, until they are placed


def base_spec(path: str | Path | None = None) -> mujoco.MjSpec:
    """A fresh spec of the base scene: the shipped ``scene.xml`` (gripper, floor, lights, camera,
    scanner sites), or the file at ``path`` that provides the same (e.g. a variant of the gripper)."""
    file = model_file(PLANAR_SCENE) if path is None else Path(path)
    if not file.is_file():
        raise InvalidArgumentError(f"base scene file {str(file)!r} does not exist")
    return mujoco.MjSpec.from_file(str(file))


def check_seed(seed: object) -> int:
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise InvalidTypeError(f"seed must be an integer; got {seed!r} of type {type(seed).__name__}")
    if int(seed) < 0:
        raise InvalidArgumentError(f"seed must be >= 0; got {seed}")
    return int(seed)


def check_count(n_objects: object) -> int:
    if isinstance(n_objects, bool) or not isinstance(n_objects, numbers.Integral):
        raise InvalidTypeError(f"n_objects must be an integer; got {n_objects!r}")
    if not 1 <= int(n_objects) <= MAX_OBJECTS:
        raise InvalidArgumentError(f"n_objects must be between 1 and {MAX_OBJECTS}; got {n_objects}")
    return int(n_objects)


T = TypeVar("T")


def first_settled_draw(seed: int, n_objects: int, draw: Callable[[np.random.Generator], T]) -> T:
    """``draw(rng)`` with the seed's generator until one draw succeeds (either world's clutter).

    Rejection sampling: a draw whose props do not come to rest (a disc perched on a disc, a prop
    creeping down a slope), leave the workspace or interpenetrate raises SceneError and is
    replaced by the next draw of the same generator, so the result still depends on the seed
    alone. SceneError after ``GENERATE_ATTEMPTS`` draws."""
    rng = np.random.default_rng(seed)
    for attempt in range(1, GENERATE_ATTEMPTS + 1):
        try:
            return draw(rng)
        except SceneError as err:
            log.debug("seed %d attempt %d rejected: %s", seed, attempt, err)
            last = err
    raise SceneError(
        f"seed {seed}: no arrangement of {n_objects} objects came to rest in {GENERATE_ATTEMPTS} "
        f"draws (last: {last}); use fewer objects"
    )


@dataclass(frozen=True, eq=False)
class Scene:
    """A settled scene. ``qpos``/``qvel`` are the settled state, (nq,) and (nv,).

    ``geom_object``: (ngeom,) object id of each geom, -1 for the floor, gripper and world.
    ``spec`` is the spec the model was compiled from (its ``home`` key holds the settled state);
    copy it before changing it. ``hand`` describes the model's gripper (dimensions, actuators);
    every stage that needs the gripper's size reads it from here.
    """

    world: ClassVar[str] = "planar"

    model: mujoco.MjModel
    spec: mujoco.MjSpec
    qpos: NDArray[np.float64]
    qvel: NDArray[np.float64]
    ctrl: NDArray[np.float64]
    objects: tuple[ObjectInfo, ...]
    geom_object: NDArray[np.int64]
    gripper: GripperIndex
    hand: Hand
    seed: int | None
    source: str
    settle_time_s: float

    @classmethod
    def generate(
        cls,
        seed: int,
        n_objects: int = 8,
        *,
        max_settle_time_s: float = 5.0,
        base_scene: str | Path | None = None,
    ) -> Scene:
        """Procedural clutter from ``seed``: the same seed gives the same scene, bit for bit.

        ``base_scene``: an MJCF file to build on instead of the shipped ``scene.xml`` (see
        ``base_spec``)."""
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
    ) -> Scene:
        props = [sample_prop(rng, i) for i in range(n_objects)]
        spec, model, data, names, placer = _build(props, base_scene)
        place_props(rng, placer, props)
        scene = cls._finish(model, spec, data, names, seed, f"generated(seed={seed})", max_settle_time_s)
        strays = [o.name for o in scene.objects if abs(o.pose[0]) > MAX_ABS_X_M]
        if strays:
            raise SceneError(f"objects {strays} rolled out of the workspace (|x| > {MAX_ABS_X_M} m)")
        return scene

    @classmethod
    def from_props(
        cls,
        props: list[PropSpec],
        placements: list[tuple[float, float]],
        *,
        source: str = "props",
        max_settle_time_s: float = 5.0,
        base_scene: str | Path | None = None,
    ) -> Scene:
        """A scene of given props, each dropped in turn at its (x m, theta rad) placement onto
        the floor or what lies below it, then settled (e.g. the demonstration's single box);
        ``base_scene`` as in ``generate``."""
        if len(props) != len(placements) or not 1 <= len(props) <= MAX_OBJECTS:
            raise InvalidArgumentError(
                f"need 1 to {MAX_OBJECTS} props and one (x, theta) placement each; "
                f"got {len(props)} props and {len(placements)} placements"
            )
        spec, model, data, names, placer = _build(props, base_scene)
        for i, (x, theta) in enumerate(placements):
            if not (np.isfinite(x) and np.isfinite(theta) and abs(x) <= MAX_ABS_X_M):
                raise InvalidArgumentError(
                    f"placement {i} must be finite with |x| <= {MAX_ABS_X_M} m; got ({x}, {theta})"
                )
            if placer.drop(i, float(x), float(theta)) is None:
                raise SceneError(f"prop {i} overlaps another at its placement ({x}, {theta})")
            placer.placed.append(i)
        return cls._finish(model, spec, data, names, None, source, max_settle_time_s)

    @classmethod
    def from_mjcf(
        cls, path: str | Path, *, max_settle_time_s: float = 10.0, base_scene: str | Path | None = None
    ) -> Scene:
        """A scene from a user's MJCF file of planar-constrained bodies (see ``user_scene``),
        merged into ``base_scene`` (default the shipped ``scene.xml``, see ``base_spec``).

        Raises SceneFileError if the file breaks the contract: missing, unparsable, a NaN or inf
        anywhere, not planar, objects overlapping (each other or the gripper at its home pose) in
        the file or once settled, or objects that do not come to rest.
        """
        path = Path(path)
        spec, names = load_user_objects(path, base_spec(base_scene))
        try:
            model = spec.compile()
        except ValueError as err:  # MuJoCo reports compile errors as ValueError
            raise SceneFileError(
                f"{path}: the objects do not compile with the gripper scene: {one_line(err)}"
            ) from err
        check_finite_model(model, path)  # before any mj_forward: a NaN pose crashes it
        check_in_plane(model, names, path)
        data = mujoco.MjData(model)
        _reset_home(model, data)
        gripper = GripperIndex.from_model(model)
        home = _home_label(gripper, data)
        check_overlaps(model, data, names, frozenset(gripper.body_ids.tolist()), home, path, settled=False)
        try:
            scene = cls._finish(model, spec, data, names, None, str(path), max_settle_time_s)
        except NotSettledError as err:
            raise SceneFileError(not_settled_message(model, err, names, path, max_settle_time_s)) from err
        bodies = frozenset(gripper.body_ids.tolist())
        check_overlaps(model, scene.new_data(), names, bodies, home, path, settled=True)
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
    ) -> Scene:
        gripper, hand = GripperIndex.from_model(model), Hand.from_model(model)
        t, body_ids, geom_object = settle_into_home_key(model, spec, data, names, source, max_settle_time_s)
        objects = object_infos(model, data, names, body_ids, geom_object)
        return cls(
            model=model,
            spec=spec,
            qpos=data.qpos.copy(),
            qvel=data.qvel.copy(),
            ctrl=data.ctrl.copy(),
            objects=objects,
            geom_object=geom_object,
            gripper=gripper,
            hand=hand,
            seed=seed,
            source=source,
            settle_time_s=t,
        )

    def new_data(self) -> mujoco.MjData:
        """A fresh ``MjData`` at the settled state, forward-computed."""
        data = mujoco.MjData(self.model)
        data.qpos[:] = self.qpos
        data.qvel[:] = self.qvel
        data.ctrl[:] = self.ctrl
        mujoco.mj_forward(self.model, data)
        return data

    def object_poses(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """(n, 3) current world poses (x, z, theta) of the objects' bodies."""
        ids = [o.body_id for o in self.objects]  # one gather: trials record this every step
        return plane.planar_pose(data.xpos[ids], data.xmat[ids]).reshape(-1, 3)

    def summary(self) -> str:
        kinds: dict[str, int] = {}
        for o in self.objects:
            kinds[o.shape.value] = kinds.get(o.shape.value, 0) + 1
        parts = ", ".join(f"{v} {k}" for k, v in sorted(kinds.items()))
        return f"{self.source}: {len(self.objects)} objects ({parts}), settled in {self.settle_time_s:.2f} s"


def _build(
    props: list[PropSpec], base_scene: str | Path | None = None
) -> tuple[mujoco.MjSpec, mujoco.MjModel, mujoco.MjData, list[str], Placer]:
    """Compile the base scene (``base_spec(base_scene)``) with ``props`` added, every prop parked
    apart far from the workspace, and a Placer ready to drop them one by one."""
    spec = base_spec(base_scene)
    names = [f"object_{i}" for i in range(len(props))]
    for prop, name in zip(props, names, strict=True):
        add_prop(spec, prop, name)
    model = spec.compile()
    data = mujoco.MjData(model)
    _reset_home(model, data)
    qpos_adr = np.array([[model.joint(f"{n}_{s}").qposadr[0] for s in ("x", "z", "theta")] for n in names])
    geoms = [np.flatnonzero(model.geom_bodyid == model.body(n).id) for n in names]
    for i in range(len(props)):
        data.qpos[qpos_adr[i]] = [PARK_X_M + 0.5 * i, 1.0, 0.0]
    return spec, model, data, names, Placer(model, data, qpos_adr, geoms, model.geom("floor").id)


def _home_label(gripper: GripperIndex, data: mujoco.MjData) -> str:
    x, z, _ = gripper.tcp_pose(data)
    return f"TCP at x = {x:.2f}, z = {z:.2f} m, open"


def _reset_home(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Reset to the ``home`` keyframe: the gripper waits above the scene, open.

    MuJoCo pads a keyframe shorter than the model with ``qpos0``, so props keep the poses
    their bodies were given (procedural props are then placed; a user's stay where they are).
    """
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
