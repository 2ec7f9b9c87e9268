"""The one demonstrated 3D grasp the spatial contact model learns from: a top-down pinch on a box.

A demonstration is recorded in physics (``record_spatial_demo``): a single box settles on the
table, the open spatial gripper is brought down over it from above, closes with the full grip and
lifts it ``DEMO_LIFT_M`` to prove the hold. Every motion goes through the gripper's command law
(``SpatialGripperIndex.command``), as any controller's would. What is kept is the box (size, its
settled pose and its pose at the grasp), the TCP pose and aperture, and the two pads' poses at
the grasp, also in the box's frame, so the grasp can be re-attached to the box wherever a rebuilt
scene settles it. The planar sibling is ``demo``.

The shipped spatial demonstrations live beside the planar ones as
``models/demos/<name>_spatial.npz`` (``tools/record_spatial_demo.py``).
"""

from __future__ import annotations

import dataclasses
import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, get_args

import mujoco
import numpy as np

from mjassist.arrays import FloatArray
from mjassist.checks import brief as _brief
from mjassist.checks import finite_array
from mjassist.checks import real as _real
from mjassist.datafile import data_path, load_npz, save_npz
from mjassist.errors import DataFileError, InvalidArgumentError, InvalidTypeError, SimulationError
from mjassist.geometry import se3
from mjassist.resources import models_dir
from mjassist.scene.objects import PALETTE
from mjassist.scene.physics import check_health
from mjassist.scene.spatial_objects import (
    OBJECT_CONDIM,
    OBJECT_DENSITY_KG_M3,
    OBJECT_FREE_DAMPING,
    OBJECT_FRICTION,
    OBJECT_SOLIMP,
)
from mjassist.scene.spatial_scene import SpatialScene

log = logging.getLogger(__name__)

SPATIAL_DEMO_KIND = "mjassist-spatial-demonstration"
SPATIAL_DEMO_VERSION = 1
DEMO_DIR = "demos"
# Spatial demonstrations share models/demos with the planar ones; the suffix tells them apart.
SPATIAL_SUFFIX = "_spatial"

# The hands a spatial demonstration can be made with: the folder of its MJCF under models/.
SpatialHandName = Literal["spatial_gripper"]
HAND_NAMES: tuple[str, ...] = get_args(SpatialHandName)

# 4 cm across the closing axis (x), 6 x 6 cm otherwise (58 g of light wood): the pads' 2 x 2 cm
# faces sit 2 cm from every edge of the gripped faces, so the features around them (1 cm cut-off)
# stay clear of the edges, where normals are less accurate, and of the top face.
DEMO_BOX_HALF_SIZE_M = (0.02, 0.03, 0.03)
BOX_HALF_SIZE_RANGE_M = ((0.008, 0.045), (0.008, 0.06), (0.008, 0.06))  # x fits the open hand
DEMO_GRASP_HEIGHT = 0.5  # the pads' centres at this fraction of the box's height above the table
GRASP_HEIGHT_RANGE = (0.2, 0.9)
DEMO_LIFT_M = 0.05
MAX_LIFT_M = 1.0
MIN_LIFT_FRACTION = 0.9  # the box must rise with the hand by at least this much of DEMO_LIFT_M
APPROACH_SPEED_MPS = 0.1  # the keypad's speed
CONTROL_DT_S = 0.01  # control step: 5 physics steps of 2 ms
START_CLEARANCE_M = 0.03  # the pads' lower edges start this far above the box's top
OPEN_MARGIN_M = 0.01  # each open pad this far off the box's side
CLOSE_TIME_S = 0.5  # the pads close and the grip force builds up (the servo's 91 rad/s)
HOLD_TIME_S = 0.3  # held in the air after the lift, before the lift is measured
# "The TCP has arrived": its target is there and it is within this of it, slower than 1 mm/s
# (the weld sags 0.3 mm under the held box).
REACH_TOL_M = 1e-3
# A demonstration's poses agree with each other (pads = box o pads-in-box, their face distance
# the aperture) up to this: they are computed from one another.
CONSISTENCY_TOLERANCE_M = 1e-6
# The fingers are kept symmetric by a soft joint equality: under the grip the TCP sits off the
# pads' midpoint by the asymmetry (measured 0.07 mm at most); more than this is a broken recording.
ASYMMETRY_TOLERANCE_M = 1e-3


def finite_poses(name: str, value: object, shape: tuple[int | None, ...]) -> FloatArray:
    """``value`` as a finite float64 array (a copy) whose shape fits ``shape`` (None: any
    length); if its last dimension is 7 (poses), the quaternions must be unit and come back
    canonical (w >= 0)."""
    arr = finite_array(name, value, shape, copy=True)
    if shape[-1:] == (7,) and arr.size:
        norm = np.linalg.norm(arr[..., 3:], axis=-1)
        if np.abs(norm - 1.0).max() > 1e-6:
            bad = norm.ravel()[:4].tolist()
            raise InvalidArgumentError(f"{name} quaternions must be unit; got norms {bad}")
        arr = np.concatenate([arr[..., :3], se3.quat_normalize(arr[..., 3:])], -1)
    return arr


@dataclass(frozen=True)
class SpatialDemonstration:
    """A recorded 3D pinch; poses are (7,) = (x, y, z, qw, qx, qy, qz) in the world (m).

    ``box_half_size_m`` (3,) the box's half sizes; ``box_settled_pose`` (7,) where it rested
    before the hand came; ``box_pose`` (7,) where it was at the grasp (the closed pads may shift
    it by a fraction of a mm). ``tcp_pose`` (7,) and ``aperture_m`` (the pads' inner-face
    distance) at the grasp. ``pad_poses`` (2, 7) the left and right pads' *contact-face
    centres* at the grasp: each pad's inner-face centre (the finger body's origin), with the
    hand's orientation (x along the closing axis, left to right; z toward the palm); so the left
    pad's face looks along +x, the right one's along -x. ``pad_poses_in_box`` (2, 7) the same in
    the box's frame at the grasp. ``lift_m`` how far the box rose with the hand when the hold
    was tested. ``hand`` names the gripper that demonstrated (``HAND_NAMES``);
    ``pad_half_size_m`` (3,) its pads' half sizes (x across the pad, y and z over its face), so
    a model learnt from the demonstration measures distances to the pads that made it.
    """

    name: str
    hand: SpatialHandName
    pad_half_size_m: FloatArray
    box_half_size_m: FloatArray
    box_settled_pose: FloatArray
    box_pose: FloatArray
    tcp_pose: FloatArray
    aperture_m: float
    pad_poses: FloatArray
    pad_poses_in_box: FloatArray
    lift_m: float

    def __post_init__(self) -> None:
        for key in ("name", "hand"):
            value = getattr(self, key)
            if not isinstance(value, str):
                raise InvalidTypeError(f"{key} must be a non-empty str; got {_brief(value)}")
        if not self.name:
            raise InvalidArgumentError("name must be a non-empty str; got ''")
        if self.hand not in HAND_NAMES:
            raise InvalidArgumentError(f"hand must be one of {list(HAND_NAMES)}; got {self.hand!r}")
        for key, shape in (
            ("pad_half_size_m", (3,)),
            ("box_half_size_m", (3,)),
            ("box_settled_pose", (7,)),
            ("box_pose", (7,)),
            ("tcp_pose", (7,)),
            ("pad_poses", (2, 7)),
            ("pad_poses_in_box", (2, 7)),
        ):
            object.__setattr__(self, key, finite_poses(key, getattr(self, key), shape))
        if np.any(self.pad_half_size_m <= 0.0):
            raise InvalidArgumentError(f"pad_half_size_m must be > 0; got {self.pad_half_size_m.tolist()}")
        for axis, (v, (lo, hi)) in enumerate(zip(self.box_half_size_m, BOX_HALF_SIZE_RANGE_M, strict=True)):
            if not lo <= v <= hi:
                raise InvalidArgumentError(
                    f"box_half_size_m[{axis}] must be in [{lo}, {hi}] m; got {self.box_half_size_m.tolist()}"
                )
        object.__setattr__(self, "aperture_m", _real("aperture_m", self.aperture_m, 0.0, 0.2, unit="m"))
        object.__setattr__(self, "lift_m", _real("lift_m", self.lift_m, 0.0, MAX_LIFT_M, unit="m"))
        tol = CONSISTENCY_TOLERANCE_M
        on_box = se3.compose(self.box_pose, self.pad_poses_in_box)
        if np.abs(on_box[:, :3] - self.pad_poses[:, :3]).max() > tol or np.any(
            se3.quat_angle(on_box[:, 3:], self.pad_poses[:, 3:]) > tol
        ):
            raise InvalidArgumentError("pad_poses must be box_pose o pad_poses_in_box; they differ")
        if np.any(se3.quat_angle(self.pad_poses[:, 3:], self.tcp_pose[3:]) > tol):
            raise InvalidArgumentError("pad_poses must have the TCP's orientation (the pads do not turn)")
        # The right pad's face lies on the TCP's x axis, aperture_m beyond the left one's.
        gap = se3.between(self.pad_poses[0], self.pad_poses[1])[:3]
        if np.abs(gap - [self.aperture_m, 0.0, 0.0]).max() > tol:
            raise InvalidArgumentError(
                f"the right pad must sit aperture_m = {self.aperture_m} m along the TCP's x from the "
                f"left one; it sits at {gap.tolist()} in the left pad's frame"
            )
        middle = 0.5 * (self.pad_poses[0, :3] + self.pad_poses[1, :3])
        if np.linalg.norm(middle - self.tcp_pose[:3]) > ASYMMETRY_TOLERANCE_M:
            raise InvalidArgumentError(
                f"the TCP {self.tcp_pose[:3].tolist()} must lie midway between the pads {middle.tolist()}"
            )

    def pad_poses_on(self, box_pose: FloatArray) -> FloatArray:
        """(2, 7) the demonstrated pad poses re-attached to a box at world ``box_pose`` (7,)."""
        return se3.compose(finite_poses("box_pose", box_pose, (7,)), self.pad_poses_in_box)

    def scene(self) -> SpatialScene:
        """The demonstration's scene rebuilt: the box alone on the table, settled."""
        return box_scene(self.box_half_size_m, self.box_settled_pose, source=f"demo:{self.name}")

    def save(self, path: str | Path) -> Path:
        return save_npz(
            path,
            SPATIAL_DEMO_KIND,
            SPATIAL_DEMO_VERSION,
            {
                "name": self.name,
                "hand": self.hand,
                "pad_half_size_m": self.pad_half_size_m,
                "box_half_size_m": self.box_half_size_m,
                "box_settled_pose": self.box_settled_pose,
                "box_pose": self.box_pose,
                "tcp_pose": self.tcp_pose,
                "aperture_m": self.aperture_m,
                "pad_poses": self.pad_poses,
                "pad_poses_in_box": self.pad_poses_in_box,
                "lift_m": self.lift_m,
                "mujoco_version": mujoco.__version__,
            },
        )

    @classmethod
    def load(cls, path: str | Path) -> SpatialDemonstration:
        """A demonstration written by ``save``; DataFileError naming the file and the problem if
        it is missing, corrupt, of another kind, or holds values ``SpatialDemonstration`` refuses."""
        path = data_path(path)
        shapes: dict[str, tuple[int | None, ...]] = {
            "name": (),
            "hand": (),
            "pad_half_size_m": (3,),
            "box_half_size_m": (3,),
            "box_settled_pose": (7,),
            "box_pose": (7,),
            "tcp_pose": (7,),
            "aperture_m": (),
            "pad_poses": (2, 7),
            "pad_poses_in_box": (2, 7),
            "lift_m": (),
        }
        a = load_npz(path, SPATIAL_DEMO_KIND, SPATIAL_DEMO_VERSION, shapes, text=("name", "hand"))
        try:
            return cls(
                name=str(a["name"]),
                hand=str(a["hand"]),  # type: ignore[arg-type]  # checked by __post_init__
                pad_half_size_m=a["pad_half_size_m"],
                box_half_size_m=a["box_half_size_m"],
                box_settled_pose=a["box_settled_pose"],
                box_pose=a["box_pose"],
                tcp_pose=a["tcp_pose"],
                aperture_m=float(a["aperture_m"]),
                pad_poses=a["pad_poses"],
                pad_poses_in_box=a["pad_poses_in_box"],
                lift_m=float(a["lift_m"]),
            )
        except (InvalidArgumentError, InvalidTypeError) as err:
            raise DataFileError(f"{path}: invalid spatial demonstration: {err}") from err


def spatial_demo_path(name: str) -> Path:
    """Where the shipped spatial demonstration ``name`` lives (whether or not it exists)."""
    return models_dir() / DEMO_DIR / f"{name}{SPATIAL_SUFFIX}.npz"


def available_spatial_demos() -> list[str]:
    """Names of the shipped spatial demonstrations (``models/demos/<name>_spatial.npz``)."""
    folder = models_dir() / DEMO_DIR
    if not folder.is_dir():
        return []
    return sorted(p.stem[: -len(SPATIAL_SUFFIX)] for p in folder.glob(f"*{SPATIAL_SUFFIX}.npz"))


def load_spatial_demo(name: str = "pinch") -> SpatialDemonstration:
    """A shipped spatial demonstration by name (``available_spatial_demos()`` lists them)."""
    names = available_spatial_demos()
    if name not in names:
        raise InvalidArgumentError(f"no shipped spatial demonstration {_brief(name)}; available: {names}")
    return SpatialDemonstration.load(spatial_demo_path(name))


def box_scene(half_size_m: FloatArray, pose: FloatArray, *, source: str) -> SpatialScene:
    """A spatial scene of one free box of ``half_size_m`` (3,) starting at world ``pose`` (7,),
    settled: built through ``SpatialScene.from_mjcf`` (a temporary file), the box made of the
    procedural props' material so it behaves as theirs do."""

    def nums(values: object) -> str:  # repr of a float round-trips: the file holds every bit
        return " ".join(repr(float(v)) for v in np.asarray(values, float).ravel())

    p = np.asarray(pose, float)
    xml = (
        '<mujoco model="demo_box"><worldbody>'
        f'<body name="box" pos="{nums(p[:3])}" quat="{nums(p[3:])}">'
        f'<joint name="box_free" type="free" damping="{nums(OBJECT_FREE_DAMPING)}"/>'
        f'<geom name="box" type="box" size="{nums(half_size_m)}" rgba="{nums(PALETTE[0])}" '
        f'density="{nums(OBJECT_DENSITY_KG_M3)}" condim="{OBJECT_CONDIM}" '
        f'friction="{nums(OBJECT_FRICTION)}" solimp="{nums(OBJECT_SOLIMP)}"/>'
        "</body></worldbody></mujoco>"
    )
    with tempfile.TemporaryDirectory(prefix="mjassist-demo-") as folder:
        file = Path(folder) / "demo_box.xml"
        file.write_text(xml)
        scene = SpatialScene.from_mjcf(file)
    return dataclasses.replace(scene, source=source)


class _Rig:
    """One scene's model and data stepped through the gripper's command law."""

    def __init__(self, scene: SpatialScene) -> None:
        self.scene, self.model, self.data = scene, scene.model, scene.new_data()
        self.grip = scene.floating
        self.n_sub = round(CONTROL_DT_S / self.model.opt.timestep)
        self.quat = np.array([1.0, 0.0, 0.0, 0.0])  # top-down: fingers along -z, closing along x

    def step(self, velocity: FloatArray, aperture_m: float) -> None:
        self.grip.command(
            self.model,
            self.data,
            velocity_world_mps=velocity,
            quat_target=self.quat,
            aperture_m=aperture_m,
            dt_s=CONTROL_DT_S,
        )
        for _ in range(self.n_sub):
            mujoco.mj_step(self.model, self.data)
        check_health(self.model, self.data)

    def move_to_z(self, z_m: float, aperture_m: float, max_time_s: float) -> None:
        """Drive the TCP straight up or down to height ``z_m`` at most at ``APPROACH_SPEED_MPS``:
        the target is moved until it is there, then the TCP catches up (the weld's lag)."""
        tcp_z = float(self.grip.tcp_pose(self.data)[2])
        for _ in range(round(max_time_s / CONTROL_DT_S)):
            target_z = float(self.data.mocap_pos[self.grip.mocap_id, 2])
            vz = float(np.clip((z_m - target_z) / CONTROL_DT_S, -APPROACH_SPEED_MPS, APPROACH_SPEED_MPS))
            self.step(np.array([0.0, 0.0, vz]), aperture_m)
            tcp_z = float(self.grip.tcp_pose(self.data)[2])
            speed = float(np.linalg.norm(self.data.qvel[self.grip.free_dof_adr : self.grip.free_dof_adr + 3]))
            target_z = float(self.data.mocap_pos[self.grip.mocap_id, 2])
            if abs(target_z - z_m) < 1e-6 and abs(tcp_z - z_m) < REACH_TOL_M and speed < 1e-3:
                return
        raise SimulationError(
            f"the hand did not reach z = {z_m:.4f} m in {max_time_s} s (it is at {tcp_z:.4f} m)"
        )

    def hold(self, seconds: float, aperture_m: float) -> None:
        for _ in range(round(seconds / CONTROL_DT_S)):
            self.step(np.zeros(3), aperture_m)

    def pads_touching(self, geom_ids: tuple[int, ...]) -> list[bool]:
        """Whether each pad (left, right) touches any of ``geom_ids``."""
        pairs = {(int(c.geom1), int(c.geom2)) for c in self.data.contact[: self.data.ncon]}
        return [
            any((int(p), g) in pairs or (g, int(p)) in pairs for g in geom_ids)
            for p in self.grip.pad_geom_ids
        ]


def record_spatial_demo(
    *,
    box_half_size_m: tuple[float, float, float] = DEMO_BOX_HALF_SIZE_M,
    grasp_height: float = DEMO_GRASP_HEIGHT,
    name: str = "pinch",
) -> SpatialDemonstration:
    """Record a top-down pinch in physics: a box of ``box_half_size_m`` (3,) m settles on the
    table at the origin; the open hand (each pad ``OPEN_MARGIN_M`` off the box's x faces) starts
    with its pads ``START_CLEARANCE_M`` above the box and comes down at 0.1 m/s until the pads'
    centres are at ``grasp_height`` of the box's height, closes with the full grip (10 N a pad),
    lifts ``DEMO_LIFT_M`` at 0.1 m/s and holds ``HOLD_TIME_S``.

    Raises SimulationError if the pads do not both touch the box or it does not rise with them."""
    if not (isinstance(box_half_size_m, tuple | list | np.ndarray) and len(box_half_size_m) == 3):
        raise InvalidTypeError(
            f"box_half_size_m must be 3 half sizes (x, y, z) m; got {_brief(box_half_size_m)}"
        )
    half = np.array(
        [
            _real(f"box_half_size_m[{i}]", v, lo, hi, unit="m")
            for i, (v, (lo, hi)) in enumerate(zip(box_half_size_m, BOX_HALF_SIZE_RANGE_M, strict=True))
        ]
    )
    grasp_height = _real("grasp_height", grasp_height, *GRASP_HEIGHT_RANGE, unit="of the box height")
    if not isinstance(name, str) or not name:
        raise InvalidArgumentError(f"name must be a non-empty str; got {_brief(name)}")
    scene = box_scene(half, np.array([0.0, 0.0, half[2], 1.0, 0.0, 0.0, 0.0]), source=f"demo:{name}")
    hand, rig = scene.hand, _Rig(scene)
    box = scene.objects[0]
    settled = scene.object_poses(rig.data)[0]
    bottom = float(settled[2] - half[2])
    target_z = bottom + 2.0 * half[2] * grasp_height
    pad_hz = hand.pad_half_size_m[2]
    if target_z - pad_hz < scene.table_top_z_m + 0.002:
        raise InvalidArgumentError(
            f"grasp_height {grasp_height} puts the pads' lower edges on the table (pads are "
            f"{2 * pad_hz * 100:.0f} cm tall, the box {2 * half[2] * 100:.1f} cm); raise it"
        )
    width = 2.0 * float(half[0])
    open_aperture = width + 2.0 * OPEN_MARGIN_M
    if open_aperture > hand.max_aperture_m:
        raise InvalidArgumentError(
            f"a box {width * 100:.1f} cm across does not fit the open hand ({hand.max_aperture_m} m)"
        )
    start = np.array([settled[0], settled[1], bottom + 2.0 * half[2] + START_CLEARANCE_M + pad_hz])
    rig.grip.set_pose(rig.data, np.concatenate([start, rig.quat]), open_aperture)
    mujoco.mj_forward(rig.model, rig.data)

    travel = float(start[2] - target_z)
    rig.move_to_z(target_z, open_aperture, travel / APPROACH_SPEED_MPS + 1.0)
    grip_aperture = width - hand.full_grip_offset_m  # commanded past the box: full force
    rig.hold(CLOSE_TIME_S, grip_aperture)
    touching = rig.pads_touching(box.geom_ids)
    if not all(touching):
        raise SimulationError(f"the closed pads do not both touch the box (left, right: {touching})")

    d = rig.data
    tcp, aperture = rig.grip.tcp_pose(d), rig.grip.aperture(d)
    fingers = rig.grip.body_ids[1:]
    pads = np.concatenate([d.xpos[fingers], se3.quat_normalize(d.xquat[fingers])], axis=1)
    box_pose = scene.object_poses(d)[0]
    box_pose[3:] = se3.quat_normalize(box_pose[3:])

    rig.move_to_z(float(tcp[2]) + DEMO_LIFT_M, grip_aperture, DEMO_LIFT_M / APPROACH_SPEED_MPS + 1.0)
    rig.hold(HOLD_TIME_S, grip_aperture)
    lift = float(scene.object_poses(d)[0][2] - box_pose[2])
    touching = rig.pads_touching(box.geom_ids)
    if not (all(touching) and lift >= MIN_LIFT_FRACTION * DEMO_LIFT_M):
        raise SimulationError(
            f"the demonstrated pinch did not hold: the box rose {lift * 1e3:.1f} mm of "
            f"{DEMO_LIFT_M * 1e3:.0f} mm (pads touching: {touching})"
        )
    log.info("recorded spatial %s: aperture %.4f m, lift %.1f mm", name, aperture, lift * 1e3)
    settled[3:] = se3.quat_normalize(settled[3:])
    return SpatialDemonstration(
        name=name,
        hand="spatial_gripper",
        pad_half_size_m=np.array(hand.pad_half_size_m),
        box_half_size_m=half,
        box_settled_pose=settled,
        box_pose=box_pose,
        tcp_pose=tcp,
        aperture_m=aperture,
        pad_poses=pads,
        pad_poses_in_box=se3.between(box_pose, pads),
        lift_m=lift,
    )
