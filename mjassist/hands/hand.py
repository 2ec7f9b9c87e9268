"""The gripper's dimensions and actuators, read from a compiled ``MjModel``.

``Hand.from_model(model)`` reads what every stage needs to know about the planar gripper from the
model itself (geom and actuator names fixed by ``models/planar_gripper/gripper.xml``): the
fingertip radius, the palm box, the finger rods, the aperture range, the servos' ranges and the
actuator order. ``shipped_hand()`` is the shipped gripper's, for defaults where no scene exists;
every stage that has a scene uses ``scene.hand``.

Lengths are in m, in the TCP frame (x along the closing axis, z toward the palm).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from mjassist.arrays import FloatArray
from mjassist.errors import InvalidArgumentError, SceneError
from mjassist.hands.gripper import ACTUATORS, FINGERTIP_GEOMS
from mjassist.resources import PLANAR_SCENE, model_file

PALM_GEOM = "palm"
FINGER_ROD_GEOMS = ("finger_left_rod", "finger_right_rod")
_POS_TOL_M = 1e-9  # a fingertip centred on its finger body, the palm centred over the TCP


@dataclass(frozen=True)
class Hand:
    """The planar gripper's description; plain floats and tuples, so hands compare and hash.

    ``fingertip_radius_m``: both fingertip spheres' radius. ``palm_half_extents_m``: the palm
    box's half sizes (x, y, z); ``palm_offset_m``: its centre's height above the TCP.
    ``finger_rod_radius_m`` / ``finger_rod_length_m``: each finger rod's capsule radius and how
    far its top end lies above the fingertip centre (None if the model draws no rods).
    ``aperture_range_m``: the ``aperture`` servo's ctrlrange (fingertip-centre distance);
    ``velocity_range_mps``: the range both the ``vx`` and ``vz`` servos accept; ``theta_range_rad``
    the ``theta`` servo's. ``aperture_kp_n_per_m`` and ``aperture_force_limit_n``: the aperture
    servo's stiffness and force limit. ``actuator_names`` (vx, vz, theta, aperture) with their
    ``actuator_ids`` and ``ctrl_ranges`` (low, high) in that order; ``nu`` the model's actuator
    count; ``fingertip_geom_ids`` (left, right). Equality (and the hash) compares the description,
    not where it sits in one model: the ids and ``nu`` are left out.
    """

    fingertip_radius_m: float
    palm_half_extents_m: tuple[float, float, float]
    palm_offset_m: float
    finger_rod_radius_m: float | None
    finger_rod_length_m: float | None
    aperture_range_m: tuple[float, float]
    velocity_range_mps: tuple[float, float]
    theta_range_rad: tuple[float, float]
    aperture_kp_n_per_m: float
    aperture_force_limit_n: float
    actuator_names: tuple[str, ...]
    actuator_ids: tuple[int, ...] = field(compare=False)
    ctrl_ranges: tuple[tuple[float, float], ...]
    nu: int = field(compare=False)
    fingertip_geom_ids: tuple[int, int] = field(compare=False)

    def __post_init__(self) -> None:
        def positive(name: str, value: float) -> None:
            if not (math.isfinite(value) and value > 0.0):
                raise InvalidArgumentError(f"{name} must be a finite number > 0; got {value!r}")

        positive("fingertip_radius_m", self.fingertip_radius_m)
        if len(self.palm_half_extents_m) != 3:
            raise InvalidArgumentError(
                f"palm_half_extents_m must be 3 half sizes; got {self.palm_half_extents_m}"
            )
        for v in self.palm_half_extents_m:
            positive("palm_half_extents_m", v)
        if not math.isfinite(self.palm_offset_m) or self.palm_bottom_m <= self.fingertip_radius_m:
            raise InvalidArgumentError(
                f"the palm's underside ({self.palm_bottom_m!r} m above the TCP) must lie above the "
                f"fingertips (radius {self.fingertip_radius_m} m)"
            )
        if (self.finger_rod_radius_m is None) != (self.finger_rod_length_m is None):
            raise InvalidArgumentError(
                "finger_rod_radius_m and finger_rod_length_m are both given or both None"
            )
        if self.finger_rod_radius_m is not None and self.finger_rod_length_m is not None:
            positive("finger_rod_radius_m", self.finger_rod_radius_m)
            positive("finger_rod_length_m", self.finger_rod_length_m)
        lo, hi = self.aperture_range_m
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
            raise InvalidArgumentError(
                f"aperture_range_m must be 0 < low < high, finite; got {self.aperture_range_m}"
            )
        lo, hi = self.velocity_range_mps
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < 0.0 < hi):
            raise InvalidArgumentError(
                f"velocity_range_mps must be low < 0 < high, finite; got {self.velocity_range_mps}"
            )
        lo, hi = self.theta_range_rad
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InvalidArgumentError(
                f"theta_range_rad must be low < high, finite; got {self.theta_range_rad}"
            )
        positive("aperture_kp_n_per_m", self.aperture_kp_n_per_m)
        positive("aperture_force_limit_n", self.aperture_force_limit_n)
        n = len(self.actuator_names)
        if self.actuator_names != ACTUATORS or len(self.actuator_ids) != n or len(self.ctrl_ranges) != n:
            raise InvalidArgumentError(
                f"actuator_names must be {ACTUATORS} with one id and one (low, high) range each; got "
                f"{self.actuator_names}, ids {self.actuator_ids}, ranges {self.ctrl_ranges}"
            )
        if len(set(self.actuator_ids)) != n or not all(0 <= i < self.nu for i in self.actuator_ids):
            raise InvalidArgumentError(
                f"actuator_ids must be distinct ids in [0, nu={self.nu}); got {self.actuator_ids}"
            )
        if len(self.fingertip_geom_ids) != 2:
            raise InvalidArgumentError(
                f"fingertip_geom_ids must be (left, right); got {self.fingertip_geom_ids}"
            )

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> Hand:
        """The hand of a compiled model holding the planar gripper (``gripper.xml``'s names).

        Raises SceneError naming the missing geom or actuator, or the value that breaks the
        gripper's interface (fingertips of unequal radius, a palm that is not a box above the TCP)."""

        def need(kind: mujoco.mjtObj, name: str) -> int:
            i = mujoco.mj_name2id(model, kind, name)
            if i < 0:
                raise SceneError(f"model has no gripper {kind.name[6:].lower()} named {name!r}")
            return int(i)

        tips = [need(mujoco.mjtObj.mjOBJ_GEOM, n) for n in FINGERTIP_GEOMS]
        for i, name in zip(tips, FINGERTIP_GEOMS, strict=True):
            if model.geom_type[i] != mujoco.mjtGeom.mjGEOM_SPHERE:
                raise SceneError(f"gripper geom {name!r} must be a sphere; it is {_geom_type(model, i)}")
            if np.abs(model.geom_pos[i]).max() > _POS_TOL_M:
                raise SceneError(
                    f"gripper geom {name!r} must be centred on its finger body (the fingertip centre); "
                    f"it sits at {model.geom_pos[i].tolist()}"
                )
        radius = float(model.geom_size[tips[0], 0])
        if float(model.geom_size[tips[1], 0]) != radius:
            raise SceneError(
                f"the fingertips must have one radius; {FINGERTIP_GEOMS[0]!r} has {radius} m, "
                f"{FINGERTIP_GEOMS[1]!r} {float(model.geom_size[tips[1], 0])} m"
            )
        palm = need(mujoco.mjtObj.mjOBJ_GEOM, PALM_GEOM)
        if model.geom_bodyid[palm] != need(mujoco.mjtObj.mjOBJ_BODY, "gripper"):
            raise SceneError(f"gripper geom {PALM_GEOM!r} must belong to the body 'gripper' (the TCP frame)")
        if model.geom_type[palm] != mujoco.mjtGeom.mjGEOM_BOX:
            raise SceneError(f"gripper geom {PALM_GEOM!r} must be a box; it is {_geom_type(model, palm)}")
        pos, quat = model.geom_pos[palm], model.geom_quat[palm]
        if (
            abs(pos[0]) > _POS_TOL_M
            or abs(pos[1]) > _POS_TOL_M
            or np.abs(quat - [1, 0, 0, 0]).max() > _POS_TOL_M
        ):
            raise SceneError(
                f"gripper geom {PALM_GEOM!r} must be an unrotated box centred above the TCP; it sits at "
                f"{pos.tolist()} with quat {quat.tolist()}"
            )
        rod_radius, rod_length = _finger_rods(model, [int(model.geom_bodyid[i]) for i in tips])
        acts = [need(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in ACTUATORS]
        ranges = tuple(
            (float(model.actuator_ctrlrange[a, 0]), float(model.actuator_ctrlrange[a, 1])) for a in acts
        )
        for a, name in zip(acts, ACTUATORS, strict=True):
            if not model.actuator_ctrllimited[a]:
                raise SceneError(f"gripper actuator {name!r} needs a ctrlrange")
        aperture = acts[3]
        if not model.actuator_forcelimited[aperture]:
            raise SceneError("gripper actuator 'aperture' needs a forcerange (it sets the full grip)")
        (vx_lo, vx_hi), (vz_lo, vz_hi) = ranges[0], ranges[1]
        half = model.geom_size[palm]
        try:
            return cls(
                fingertip_radius_m=radius,
                palm_half_extents_m=(float(half[0]), float(half[1]), float(half[2])),
                palm_offset_m=float(pos[2]),
                finger_rod_radius_m=rod_radius,
                finger_rod_length_m=rod_length,
                aperture_range_m=ranges[3],
                velocity_range_mps=(max(vx_lo, vz_lo), min(vx_hi, vz_hi)),
                theta_range_rad=ranges[2],
                aperture_kp_n_per_m=float(model.actuator_gainprm[aperture, 0]),
                aperture_force_limit_n=float(model.actuator_forcerange[aperture, 1]),
                actuator_names=ACTUATORS,
                actuator_ids=tuple(acts),
                ctrl_ranges=ranges,
                nu=int(model.nu),
                fingertip_geom_ids=(tips[0], tips[1]),
            )
        except InvalidArgumentError as err:
            raise SceneError(f"the model's gripper is not usable: {err}") from err

    @property
    def min_aperture_m(self) -> float:
        """The smallest fingertip-centre distance the aperture servo is commanded to, m."""
        return self.aperture_range_m[0]

    @property
    def max_aperture_m(self) -> float:
        """The widest fingertip-centre distance the aperture servo opens to, m."""
        return self.aperture_range_m[1]

    @property
    def palm_bottom_m(self) -> float:
        """Height of the palm's underside above the TCP, m: what the fingers can wrap."""
        return self.palm_offset_m - self.palm_half_extents_m[2]

    @property
    def palm_top_m(self) -> float:
        """Height of the palm's top face above the TCP, m."""
        return self.palm_bottom_m + 2.0 * self.palm_half_extents_m[2]

    @property
    def palm_corners_m(self) -> FloatArray:
        """(4, 2) the palm's corners (x, z) in the TCP frame: bottom left, bottom right, top left,
        top right."""
        w, z0, z1 = self.palm_half_extents_m[0], self.palm_bottom_m, self.palm_top_m
        return np.array([[-w, z0], [w, z0], [-w, z1], [w, z1]])

    @property
    def reach_m(self) -> float:
        """Distance (m) from the TCP to the farthest point of the hand's collision geometry in the
        x-z plane, with the fingers at ``max_aperture_m``: bounds how far any point of the hand
        moves when it turns by one radian."""
        half = 0.5 * self.max_aperture_m
        far = [float(np.hypot(*c)) for c in self.palm_corners_m] + [half + self.fingertip_radius_m]
        if self.finger_rod_radius_m is not None and self.finger_rod_length_m is not None:
            r = self.finger_rod_radius_m
            far.append(float(np.hypot(half + r, self.finger_rod_length_m + r)))
        return max(far)

    @property
    def max_speed_mps(self) -> float:
        """The top speed (m/s) both velocity servos reach in either direction."""
        return min(-self.velocity_range_mps[0], self.velocity_range_mps[1])

    @property
    def full_grip_offset_m(self) -> float:
        """Aperture error (m) at which the aperture servo pushes with its full force:
        commanding ``width - full_grip_offset_m`` grips an object of that width with full force."""
        return self.aperture_force_limit_n / self.aperture_kp_n_per_m

    def clip_aperture(self, aperture_m: float) -> float:
        """``aperture_m`` clipped to the aperture servo's range, m."""
        return float(np.clip(aperture_m, self.aperture_range_m[0], self.aperture_range_m[1]))

    def ctrl(self, vx_mps: float, vz_mps: float, theta_rad: float, aperture_m: float) -> FloatArray:
        """(nu,) an ``MjData.ctrl`` vector with the four targets at their actuators' ids (any
        other actuator of the model at 0)."""
        out = np.zeros(self.nu)
        out[list(self.actuator_ids)] = [vx_mps, vz_mps, theta_rad, aperture_m]
        return out


def _geom_type(model: mujoco.MjModel, i: int) -> str:
    return mujoco.mjtGeom(int(model.geom_type[i])).name[7:].lower()


def _finger_rods(model: mujoco.MjModel, finger_bodies: list[int]) -> tuple[float | None, float | None]:
    """(radius, top above the fingertip centre) of the finger rod capsules, m, or (None, None);
    each rod must be on its fingertip's body (``finger_bodies``, left and right)."""
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in FINGER_ROD_GEOMS]
    if all(i < 0 for i in ids):
        return None, None
    if any(i < 0 for i in ids):
        missing = [n for n, i in zip(FINGER_ROD_GEOMS, ids, strict=True) if i < 0]
        raise SceneError(f"model has one finger rod but no gripper geom named {missing[0]!r}")
    tops = []
    for i, name, body in zip(ids, FINGER_ROD_GEOMS, finger_bodies, strict=True):
        if model.geom_bodyid[i] != body:
            raise SceneError(f"gripper geom {name!r} must belong to its fingertip's body")
        if model.geom_type[i] != mujoco.mjtGeom.mjGEOM_CAPSULE:
            raise SceneError(f"gripper geom {name!r} must be a capsule; it is {_geom_type(model, i)}")
        axis = np.zeros(9)
        mujoco.mju_quat2Mat(axis, model.geom_quat[i])
        ends = (
            model.geom_pos[i][None, :] + np.array([1.0, -1.0])[:, None] * model.geom_size[i, 1] * axis[2::3]
        )
        tops.append(float(ends[:, 2].max()))
    radii = {float(model.geom_size[i, 0]) for i in ids}
    if len(radii) != 1 or tops[0] != tops[1]:
        raise SceneError(
            f"the finger rods {FINGER_ROD_GEOMS} must be alike; radii {sorted(radii)}, tops {tops}"
        )
    return radii.pop(), tops[0]


@functools.cache
def shipped_hand() -> Hand:
    """The shipped planar gripper's ``Hand``, read from the shipped ``scene.xml`` compiled once
    (so its ids are those of every scene built on it): for defaults where no scene exists.
    Stages with a scene use ``scene.hand``."""
    return Hand.from_model(mujoco.MjModel.from_xml_path(str(model_file(PLANAR_SCENE))))
