"""The spatial gripper's description (sizes, ranges, gains), read from a compiled ``MjModel``.

``SpatialHand.from_model(model)`` reads what the stages need to know about the gripper of
``models/spatial_gripper/gripper.xml`` from the model itself; ``shipped_spatial_hand()`` is the
shipped gripper's, for defaults where no scene exists (stages with a scene use ``scene.hand``).
Lengths are in m in the TCP frame (x along the closing axis, z toward the palm). The named
access to the gripper in an ``MjData`` is ``spatial.SpatialGripperIndex``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from mjassist.errors import InvalidArgumentError, SceneError
from mjassist.hands.spatial import (
    APERTURE_ACTUATOR,
    PAD_GEOMS,
    PALM_GEOM,
    POS_TOL_M,
    SpatialGripperIndex,
    need,
)
from mjassist.resources import SPATIAL_SCENE, model_file


@dataclass(frozen=True)
class SpatialHand:
    """The spatial gripper's description; plain floats and tuples, so hands compare and hash.

    ``pad_half_size_m``: each pad box's half sizes (x across the pad, y and z over its face).
    ``palm_half_extents_m``: the palm box's half sizes; ``palm_offset_m`` its centre's height
    above the TCP. ``aperture_range_m``: the ``aperture`` actuator's ctrlrange (inner-face
    distance); ``aperture_kp_n_per_m`` / ``aperture_force_limit_n`` its stiffness and force
    limit (the full grip force of each pad). ``max_speed_mps`` / ``max_angular_speed_radps``: the
    command law's top speeds. ``reach_m``: the farthest point of the hand's collision geometry
    from the TCP with the fingers fully open. ``aperture_actuator_id``, ``pad_geom_ids`` and ``nu``
    say where it sits in one model and are left out of equality.
    """

    pad_half_size_m: tuple[float, float, float]
    palm_half_extents_m: tuple[float, float, float]
    palm_offset_m: float
    aperture_range_m: tuple[float, float]
    aperture_kp_n_per_m: float
    aperture_force_limit_n: float
    max_speed_mps: float
    max_angular_speed_radps: float
    reach_m: float
    aperture_actuator_id: int = field(compare=False)
    pad_geom_ids: tuple[int, int] = field(compare=False)
    nu: int = field(compare=False)

    def __post_init__(self) -> None:
        def positive(name: str, value: float) -> None:
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise InvalidArgumentError(f"{name} must be a finite number > 0; got {value!r}")

        for name in ("pad_half_size_m", "palm_half_extents_m"):
            sizes = getattr(self, name)
            if len(sizes) != 3:
                raise InvalidArgumentError(f"{name} must be 3 half sizes (x, y, z); got {sizes}")
            for v in sizes:
                positive(name, v)
        if not math.isfinite(self.palm_offset_m) or self.palm_bottom_m <= self.pad_half_size_m[2]:
            raise InvalidArgumentError(
                f"the palm's underside ({self.palm_bottom_m!r} m above the TCP) must lie above the "
                f"pads' top ({self.pad_half_size_m[2]} m)"
            )
        lo, hi = self.aperture_range_m
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
            raise InvalidArgumentError(
                f"aperture_range_m must be 0 <= low < high, finite; got {self.aperture_range_m}"
            )
        for name in (
            "aperture_kp_n_per_m",
            "aperture_force_limit_n",
            "max_speed_mps",
            "max_angular_speed_radps",
            "reach_m",
        ):
            positive(name, getattr(self, name))
        if self.reach_m < 0.5 * hi:
            raise InvalidArgumentError(
                f"reach_m ({self.reach_m} m) cannot be less than half the widest aperture ({hi} m)"
            )
        if len(self.pad_geom_ids) != 2 or not 0 <= self.aperture_actuator_id < self.nu:
            raise InvalidArgumentError(
                f"pad_geom_ids must be (left, right) and aperture_actuator_id in [0, nu={self.nu}); "
                f"got {self.pad_geom_ids}, {self.aperture_actuator_id}"
            )

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> SpatialHand:
        """The description of the spatial gripper in ``model`` (``SceneError`` if it is missing or
        its geometry breaks the interface: unrotated box pads with their inner face at the finger
        body's origin, an unrotated box palm centred above the TCP)."""
        index = SpatialGripperIndex.from_model(model)
        pads = [int(g) for g in index.pad_geom_ids]
        for g, name, sign in zip(pads, PAD_GEOMS, (-1.0, 1.0), strict=True):
            half = model.geom_size[g]
            if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
                raise SceneError(f"spatial gripper geom {name!r} must be a box (a flat pad)")
            if model.geom_bodyid[g] != index.body_ids[1 if sign < 0 else 2] or (
                np.abs(model.geom_pos[g] - [sign * half[0], 0.0, 0.0]).max() > POS_TOL_M
                or np.abs(model.geom_quat[g] - [1.0, 0.0, 0.0, 0.0]).max() > POS_TOL_M
            ):
                raise SceneError(
                    f"spatial gripper geom {name!r} must be an unrotated box on its finger with its "
                    f"inner face at the finger's origin; it sits at {model.geom_pos[g].tolist()}"
                )
        if np.any(model.geom_size[pads[0]] != model.geom_size[pads[1]]):
            raise SceneError(f"the pads {PAD_GEOMS} must be alike; sizes {model.geom_size[pads].tolist()}")
        palm = need(model, mujoco.mjtObj.mjOBJ_GEOM, PALM_GEOM)
        pos = model.geom_pos[palm]
        if (
            model.geom_bodyid[palm] != index.body_ids[0]
            or model.geom_type[palm] != mujoco.mjtGeom.mjGEOM_BOX
            or abs(pos[0]) > POS_TOL_M
            or abs(pos[1]) > POS_TOL_M
            or np.abs(model.geom_quat[palm] - [1.0, 0.0, 0.0, 0.0]).max() > POS_TOL_M
        ):
            raise SceneError(
                f"spatial gripper geom {PALM_GEOM!r} must be an unrotated box of the body 'gripper' "
                f"centred above the TCP; it sits at {pos.tolist()}"
            )
        act = index.aperture_actuator
        if not model.actuator_forcelimited[act]:
            raise SceneError(f"actuator {APERTURE_ACTUATOR!r} needs a forcerange (it sets the full grip)")
        pad, half = model.geom_size[pads[0]], model.geom_size[palm]
        try:
            return cls(
                pad_half_size_m=(float(pad[0]), float(pad[1]), float(pad[2])),
                palm_half_extents_m=(float(half[0]), float(half[1]), float(half[2])),
                palm_offset_m=float(pos[2]),
                aperture_range_m=index.aperture_range_m,
                aperture_kp_n_per_m=float(model.actuator_gainprm[act, 0]),
                aperture_force_limit_n=float(model.actuator_forcerange[act, 1]),
                max_speed_mps=index.max_speed_mps,
                max_angular_speed_radps=index.max_angular_speed_radps,
                reach_m=_reach(model, index),
                aperture_actuator_id=act,
                pad_geom_ids=(pads[0], pads[1]),
                nu=int(model.nu),
            )
        except InvalidArgumentError as err:
            raise SceneError(f"the model's spatial gripper is not usable: {err}") from err

    @property
    def min_aperture_m(self) -> float:
        """The smallest inner-face distance the aperture actuator is commanded to, m."""
        return self.aperture_range_m[0]

    @property
    def max_aperture_m(self) -> float:
        """The widest inner-face distance the fingers open to: the widest object that fits, m."""
        return self.aperture_range_m[1]

    @property
    def palm_bottom_m(self) -> float:
        """Height of the palm's underside above the TCP, m."""
        return self.palm_offset_m - self.palm_half_extents_m[2]

    @property
    def finger_length_m(self) -> float:
        """How far the fingers reach below the palm's underside (to the pads' lower edge), m."""
        return self.palm_bottom_m + self.pad_half_size_m[2]

    @property
    def full_grip_offset_m(self) -> float:
        """Aperture error (m) at which each pad presses with the full force: commanding
        ``width - full_grip_offset_m`` grips an object of that width with full force."""
        return self.aperture_force_limit_n / self.aperture_kp_n_per_m

    def clip_aperture(self, aperture_m: float) -> float:
        """``aperture_m`` clipped to the aperture actuator's range, m."""
        return float(np.clip(aperture_m, self.aperture_range_m[0], self.aperture_range_m[1]))


def _reach(model: mujoco.MjModel, index: SpatialGripperIndex) -> float:
    """Distance (m) from the TCP to the farthest point of the gripper's colliding geoms with the
    fingers fully open: box corners exactly, other shapes by their bounding spheres."""
    data = mujoco.MjData(model)
    index.set_pose(data, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], index.aperture_range_m[1])
    mujoco.mj_kinematics(model, data)
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    far = 0.0
    for g in index.geom_ids:
        if model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0:
            continue  # visual only
        centre, R = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            corners = centre + (signs * model.geom_size[g]) @ R.T
            far = max(far, float(np.linalg.norm(corners, axis=1).max()))
        else:
            far = max(far, float(np.linalg.norm(centre) + model.geom_rbound[g]))
    return far


@functools.cache
def shipped_spatial_hand() -> SpatialHand:
    """The shipped spatial gripper's ``SpatialHand``, read from the shipped ``scene.xml`` compiled
    once: for defaults where no scene exists. Stages with a scene use its hand."""
    return SpatialHand.from_model(mujoco.MjModel.from_xml_path(str(model_file(SPATIAL_SCENE))))
