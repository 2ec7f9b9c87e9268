"""The one demonstrated grasp the contact model learns from: a pinch on a rectangular block.

A demonstration is recorded in physics (``record_pinch``): a single box is dropped on the floor,
the open gripper comes down over it, closes, and lifts it a little to prove the hold; what is
kept is the box and the two fingertip (link) poses at the moment of the grasp, the links also in
the box's frame so the grasp can be re-attached to the box wherever a rebuilt scene settles it.
The shipped demonstrations live in ``models/demos/<name>.npz`` (``tools/record_demo.py``).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from mjassist.arrays import FloatArray
from mjassist.checks import brief as _brief
from mjassist.checks import finite_array
from mjassist.checks import real as _real
from mjassist.datafile import data_path, load_npz, save_npz
from mjassist.errors import DataFileError, InvalidArgumentError, InvalidTypeError, SimulationError
from mjassist.geometry import se2
from mjassist.geometry.space import SE2
from mjassist.grasping.grasps import fingertip_centres
from mjassist.hands.hand import shipped_hand
from mjassist.resources import models_dir
from mjassist.scene.objects import PALETTE, PropSpec, ShapeKind, box_outline
from mjassist.scene.physics import check_health
from mjassist.scene.scene import MAX_ABS_X_M, Scene

log = logging.getLogger(__name__)


DEMO_KIND = "mjassist-demonstration"
DEMO_VERSION = 1
DEMO_DIR = "demos"

DEMO_BOX_HALF_SIZE_M = (0.025, 0.035)  # 5 cm wide, 7 cm tall: a block between the fingers
BOX_HALF_WIDTH_RANGE_M = (0.008, 0.045)  # blocks the open hand fits around
BOX_HALF_HEIGHT_RANGE_M = (0.008, 0.06)
GRASP_HEIGHT_RANGE = (0.2, 0.9)
MAX_LIFT_M = 1.0
# A demonstration's poses agree with each other (links = box o links-in-box, their distance the
# aperture, their midpoint the TCP) up to this: they are computed from one another.
CONSISTENCY_TOLERANCE_M = 1e-6
DEMO_GRASP_HEIGHT = 0.6  # the pinch's height as a fraction of the box's height from the floor
APPROACH_SPEED_M_S = 0.2
DEMO_LIFT_M = 0.03


def _real_array(name: str, value: object, shape: tuple[int, ...]) -> FloatArray:
    """``value`` as a finite float64 array of ``shape`` (the same object if it already is one)."""
    return finite_array(name, value, shape)


@dataclass(frozen=True)
class Demonstration:
    """A recorded pinch. ``box_half_size_m`` (2,) half width and half height; ``box_pose`` (3,)
    and ``tcp_pose`` (3,) world (x, z, theta) at the grasp; ``aperture_m`` fingertip-centre
    distance there; ``link_poses`` (2, 3) left and right fingertip poses in the world (centre,
    theta of the hand); ``link_poses_in_box`` (2, 3) the same in the box's frame; ``lift_m`` how
    far the box rose with the hand when the hold was tested. Demonstrations are made with the
    shipped gripper (``shipped_hand()``), whose aperture range ``aperture_m`` must lie in."""

    name: str
    box_half_size_m: FloatArray
    box_pose: FloatArray
    tcp_pose: FloatArray
    aperture_m: float
    link_poses: FloatArray
    link_poses_in_box: FloatArray
    lift_m: float

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise InvalidTypeError(f"name must be a non-empty str; got {_brief(self.name)}")
        if not self.name:
            raise InvalidArgumentError("name must be a non-empty str; got ''")
        for key, shape in (
            ("box_half_size_m", (2,)),
            ("box_pose", (3,)),
            ("tcp_pose", (3,)),
            ("link_poses", (2, 3)),
            ("link_poses_in_box", (2, 3)),
        ):
            object.__setattr__(self, key, _real_array(key, getattr(self, key), shape))
        w, h = (float(v) for v in self.box_half_size_m)
        (w_lo, w_hi), (h_lo, h_hi) = BOX_HALF_WIDTH_RANGE_M, BOX_HALF_HEIGHT_RANGE_M
        if not (w_lo <= w <= w_hi and h_lo <= h <= h_hi):
            raise InvalidArgumentError(
                f"box_half_size_m must be in [{w_lo}, {w_hi}] x [{h_lo}, {h_hi}] m; got {[w, h]}"
            )
        if abs(float(self.box_pose[0])) > MAX_ABS_X_M:
            raise InvalidArgumentError(f"box_pose x must be within +-{MAX_ABS_X_M} m; got {self.box_pose[0]}")
        _real("aperture_m", self.aperture_m, *shipped_hand().aperture_range_m, unit="m")
        _real("lift_m", self.lift_m, 0.0, MAX_LIFT_M, unit="m")
        tol = CONSISTENCY_TOLERANCE_M
        on_box = se2.compose(self.box_pose, self.link_poses_in_box)
        if np.abs(SE2.translation(on_box) - SE2.translation(self.link_poses)).max() > tol:
            raise InvalidArgumentError(
                "link_poses must be box_pose o link_poses_in_box; they differ by "
                f"{np.abs(SE2.translation(on_box) - SE2.translation(self.link_poses)).max():.3g} m"
            )
        gap = float(np.hypot(*(self.link_poses[1, :2] - self.link_poses[0, :2])))
        if abs(gap - float(self.aperture_m)) > tol:
            raise InvalidArgumentError(
                f"the links are {gap:.6g} m apart but aperture_m is {self.aperture_m}; they must agree"
            )
        middle = 0.5 * (self.link_poses[0, :2] + self.link_poses[1, :2])
        if np.abs(middle - SE2.translation(self.tcp_pose)).max() > tol:
            raise InvalidArgumentError(
                f"the TCP {SE2.translation(self.tcp_pose)} must lie midway between the links {middle}"
            )

    def box_prop(self) -> PropSpec:
        w, h = (float(v) for v in self.box_half_size_m)
        return PropSpec(ShapeKind.BOX, np.array([w, h]), box_outline(w, h), PALETTE[0].copy())

    def scene(self) -> Scene:
        """The demonstration's scene rebuilt: the box alone on the floor, settled."""
        return Scene.from_props(
            [self.box_prop()],
            [(float(SE2.translation(self.box_pose)[0]), float(SE2.angle(self.box_pose)))],
            source=f"demo:{self.name}",
        )

    def link_poses_on(self, box_pose: FloatArray) -> FloatArray:
        """(2, 3) the demonstrated link poses re-attached to a box at world ``box_pose`` (3,)."""
        return se2.compose(np.asarray(box_pose, float), self.link_poses_in_box)

    def save(self, path: str | Path) -> Path:
        return save_npz(
            path,
            DEMO_KIND,
            DEMO_VERSION,
            {
                "name": self.name,
                "box_half_size_m": self.box_half_size_m,
                "box_pose": self.box_pose,
                "tcp_pose": self.tcp_pose,
                "aperture_m": self.aperture_m,
                "link_poses": self.link_poses,
                "link_poses_in_box": self.link_poses_in_box,
                "lift_m": self.lift_m,
                "mujoco_version": mujoco.__version__,
            },
        )

    @classmethod
    def load(cls, path: str | Path) -> Demonstration:
        """A demonstration written by ``save``; DataFileError naming the file and the problem if
        it is missing, corrupt, of another kind, or holds values ``Demonstration`` would refuse."""
        path = data_path(path)
        shapes = {
            "name": (),
            "box_half_size_m": (2,),
            "box_pose": (3,),
            "tcp_pose": (3,),
            "aperture_m": (),
            "link_poses": (2, 3),
            "link_poses_in_box": (2, 3),
            "lift_m": (),
        }
        a = load_npz(path, DEMO_KIND, DEMO_VERSION, shapes, text=("name",))
        try:
            return cls(
                name=str(a["name"]),
                box_half_size_m=a["box_half_size_m"],
                box_pose=a["box_pose"],
                tcp_pose=a["tcp_pose"],
                aperture_m=float(a["aperture_m"]),
                link_poses=a["link_poses"],
                link_poses_in_box=a["link_poses_in_box"],
                lift_m=float(a["lift_m"]),
            )
        except (InvalidArgumentError, InvalidTypeError) as err:
            raise DataFileError(f"{path}: invalid demonstration: {err}") from err


def available_demos() -> list[str]:
    """Names of the shipped planar demonstrations (the spatial world's, ``<name>_spatial.npz``,
    are ``spatial_demo.available_spatial_demos()``'s)."""
    folder = models_dir() / DEMO_DIR
    if not folder.is_dir():
        return []
    return sorted(p.stem for p in folder.glob("*.npz") if not p.stem.endswith("_spatial"))


def load_demo(name: str) -> Demonstration:
    """A shipped demonstration by name (``available_demos()`` lists them), e.g. ``"pinch"``."""
    names = available_demos()
    if name not in names:
        raise InvalidArgumentError(f"no shipped demonstration {_brief(name)}; available: {names}")
    return Demonstration.load(models_dir() / DEMO_DIR / f"{name}.npz")


def _step_until(
    model: mujoco.MjModel, data: mujoco.MjData, done: Callable[[], bool], max_time_s: float
) -> bool:
    t_end = data.time + max_time_s
    while data.time < t_end:
        mujoco.mj_step(model, data)
        if done():
            return True
    check_health(model, data)
    return False


def record_pinch(
    *,
    box_half_size_m: tuple[float, float] = DEMO_BOX_HALF_SIZE_M,
    grasp_height: float = DEMO_GRASP_HEIGHT,
    name: str = "pinch",
) -> Demonstration:
    """Record a top-down pinch in physics: drop a box at x = 0, bring the open hand down over it
    until the TCP is at ``grasp_height`` of the box's height, close, then lift ``DEMO_LIFT_M``.

    Raises SimulationError if the box does not rise with both fingertips on it."""
    if not (isinstance(box_half_size_m, tuple | list | np.ndarray) and len(box_half_size_m) == 2):
        raise InvalidTypeError(
            f"box_half_size_m must be (half width, half height) m; got {_brief(box_half_size_m)}"
        )
    w = _real("box half width", box_half_size_m[0], *BOX_HALF_WIDTH_RANGE_M, unit="m")
    h = _real("box half height", box_half_size_m[1], *BOX_HALF_HEIGHT_RANGE_M, unit="m")
    grasp_height = _real("grasp_height", grasp_height, *GRASP_HEIGHT_RANGE, unit="of the box height")
    if not isinstance(name, str):
        raise InvalidTypeError(f"name must be a non-empty str; got {_brief(name)}")
    if not name:
        raise InvalidArgumentError("name must be a non-empty str; got ''")
    prop = PropSpec(ShapeKind.BOX, np.array([w, h]), box_outline(w, h), PALETTE[0].copy())
    scene = Scene.from_props([prop], [(0.0, 0.0)], source=f"demo:{name}")
    model, data, grip, hand = scene.model, scene.new_data(), scene.gripper, scene.hand
    box = scene.objects[0]
    box_bottom = box.pose[1] - h
    target_z = box_bottom + 2.0 * h * grasp_height
    aperture_open = 2.0 * w + 2.0 * hand.fingertip_radius_m + 0.02
    grip.set_pose(data, np.array([box.pose[0], box_bottom + 2 * h + 0.03, 0.0]), aperture_open)
    mujoco.mj_forward(model, data)
    _, vz, _, ap = hand.actuator_ids
    data.ctrl[vz] = -APPROACH_SPEED_M_S
    if not _step_until(model, data, lambda: data.qpos[grip.qpos_adr[1]] <= target_z, 1.0):
        raise SimulationError("the hand did not come down to the demonstrated grasp height")
    data.ctrl[vz] = 0.0
    data.ctrl[ap] = hand.min_aperture_m
    tips = list(hand.fingertip_geom_ids)
    box_geoms = set(box.geom_ids)

    def touching() -> list[bool]:
        pairs = {(int(c.geom1), int(c.geom2)) for c in data.contact[: data.ncon]}
        return [any((t, g) in pairs or (g, t) in pairs for g in box_geoms) for t in tips]

    # Close, then let the grip settle: the fingers stop once they press the box.
    _step_until(model, data, lambda: False, 0.25)
    if not all(touching()):
        raise SimulationError(f"the closed fingertips do not both touch the box (touching: {touching()})")
    tcp = grip.tcp_pose(data)
    aperture = grip.aperture(data)
    box_pose = scene.object_poses(data)[0]
    link_poses = np.concatenate([fingertip_centres(tcp, aperture), np.full((2, 1), tcp[2])], -1)
    z_before = box_pose[1]
    data.ctrl[vz] = APPROACH_SPEED_M_S
    _step_until(model, data, lambda: data.qpos[grip.qpos_adr[1]] >= tcp[1] + DEMO_LIFT_M, 1.0)
    data.ctrl[vz] = 0.0
    _step_until(model, data, lambda: False, 0.1)
    lift = float(scene.object_poses(data)[0][1] - z_before)
    if not (all(touching()) and lift > 0.8 * DEMO_LIFT_M):
        raise SimulationError(f"the demonstrated pinch did not hold: box rose {lift * 1e3:.1f} mm")
    log.info("recorded %s: aperture %.4f m, lift %.1f mm", name, aperture, lift * 1e3)
    return Demonstration(
        name=name,
        box_half_size_m=np.array([w, h]),
        box_pose=box_pose,
        tcp_pose=tcp,
        aperture_m=aperture,
        link_poses=link_poses,
        link_poses_in_box=se2.between(box_pose, link_poses),
        lift_m=lift,
    )
