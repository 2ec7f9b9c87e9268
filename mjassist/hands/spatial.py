"""The free-floating spatial gripper: named access inside any compiled model, and its description.

The interface is fixed by ``models/spatial_gripper/gripper.xml``: a mocap body ``gripper_target``
welded (``gripper_weld``) to the free body ``gripper`` (free joint ``gripper_free``) whose origin
is the TCP, finger slides ``finger_left`` / ``finger_right`` holding half the aperture each (the
pads' inner-face distance), pads ``pad_left`` / ``pad_right``, the ``palm``, the site ``tcp`` and
the position actuator ``aperture``. ``SpatialGripperIndex`` reads and commands the gripper in an
``MjData``; ``SpatialHand`` is its description (sizes, ranges, gains) read from the ``MjModel``.

Poses are ``(7,) = (x, y, z, qw, qx, qy, qz)`` in the world (m, unit quaternion); lengths are in m
in the TCP frame (x along the closing axis, z toward the palm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray, IntArray
from mjassist.errors import InvalidArgumentError, SceneError

TARGET_BODY = "gripper_target"
GRIPPER_BODIES = ("gripper", "finger_left", "finger_right")
FREE_JOINT = "gripper_free"
FINGER_JOINTS = ("finger_left", "finger_right")
PAD_GEOMS = ("pad_left", "pad_right")
PALM_GEOM = "palm"
TCP_SITE = "tcp"
WELD = "gripper_weld"
APERTURE_ACTUATOR = "aperture"
# Constants of the command law, kept in the model beside the weld they are tuned to.
MAX_SPEED = "spatial_gripper/max_speed_mps"
MAX_ANGULAR_SPEED = "spatial_gripper/max_angular_speed_radps"
LEAD_MARGIN = "spatial_gripper/lead_margin_m"
LEAD_PER_SPEED = "spatial_gripper/lead_per_speed_s"
MAX_LEAD_ANGLE = "spatial_gripper/max_lead_rad"
POS_TOL_M = 1e-9  # geoms centred where the interface says, up to MJCF decimals


def need(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    """The id of the named element of the spatial gripper; SceneError naming it if missing."""
    i = int(mujoco.mj_name2id(model, kind, name))
    if i < 0:
        raise SceneError(f"model has no spatial gripper {kind.name[6:].lower()} named {name!r}")
    return i


def _numeric(model: mujoco.MjModel, name: str) -> float:
    """A positive scalar ``<custom><numeric>`` of the model."""
    i = need(model, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    value = float(model.numeric_data[model.numeric_adr[i]])
    if model.numeric_size[i] != 1 or not (math.isfinite(value) and value > 0.0):
        raise SceneError(f"custom numeric {name!r} must be one finite number > 0; got {value!r}")
    return value


def _canonical(q: FloatArray) -> FloatArray:
    """Unit quaternion with w >= 0 (q and -q are one rotation)."""
    return (q if q[0] >= 0.0 else -q) / np.linalg.norm(q)


@dataclass(frozen=True, eq=False)
class SpatialGripperIndex:
    """Addresses of the spatial gripper's joints, mocap target, actuator, site, bodies and geoms in
    one model, with the command law's constants (read from the model's custom numerics)."""

    free_qpos_adr: int  # qpos[adr : adr + 7] = TCP pose (x, y, z, qw, qx, qy, qz)
    free_dof_adr: int  # qvel[adr : adr + 6] = (linear world velocity, angular body velocity)
    finger_qpos_adr: IntArray  # (2,) finger_left, finger_right: half apertures, m
    finger_dof_adr: IntArray  # (2,)
    mocap_id: int
    aperture_actuator: int
    aperture_range_m: tuple[float, float]  # the aperture actuator's ctrlrange
    tcp_site: int
    weld_id: int
    body_ids: IntArray  # (3,) gripper, finger_left, finger_right
    geom_ids: IntArray  # every geom on the gripper's bodies
    pad_geom_ids: IntArray  # (2,) pad_left, pad_right
    max_speed_mps: float
    max_angular_speed_radps: float
    lead_margin_m: float  # the target's lead on the TCP is at most
    lead_per_speed_s: float  # lead_margin_m + lead_per_speed_s * |v| (m)
    max_lead_rad: float

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> SpatialGripperIndex:
        """The gripper's addresses in ``model``; ``SceneError`` names whatever is missing or wired
        differently from ``models/spatial_gripper/gripper.xml``."""
        obj = mujoco.mjtObj
        bodies = np.array([need(model, obj.mjOBJ_BODY, n) for n in GRIPPER_BODIES])
        target = need(model, obj.mjOBJ_BODY, TARGET_BODY)
        mocap = int(model.body_mocapid[target])
        if mocap < 0:
            raise SceneError(f"spatial gripper body {TARGET_BODY!r} must be a mocap body")
        free = need(model, obj.mjOBJ_JOINT, FREE_JOINT)
        if model.jnt_type[free] != mujoco.mjtJoint.mjJNT_FREE or model.jnt_bodyid[free] != bodies[0]:
            raise SceneError(f"joint {FREE_JOINT!r} must be a free joint of the body 'gripper'")
        if model.body_parentid[bodies[0]] != 0:
            raise SceneError("the body 'gripper' must be a child of the world (its qpos is the TCP pose)")
        fingers = [need(model, obj.mjOBJ_JOINT, n) for n in FINGER_JOINTS]
        for j, name, body in zip(fingers, FINGER_JOINTS, bodies[1:], strict=True):
            if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_SLIDE or model.jnt_bodyid[j] != body:
                raise SceneError(f"joint {name!r} must be a slide of the body {name!r}")
        tcp = need(model, obj.mjOBJ_SITE, TCP_SITE)
        if (
            model.site_bodyid[tcp] != bodies[0]
            or np.abs(model.site_pos[tcp]).max() > POS_TOL_M
            or np.abs(model.site_quat[tcp] - [1.0, 0.0, 0.0, 0.0]).max() > POS_TOL_M
        ):
            raise SceneError(f"site {TCP_SITE!r} must sit unrotated at the origin of the body 'gripper'")
        weld = need(model, obj.mjOBJ_EQUALITY, WELD)
        if model.eq_type[weld] != mujoco.mjtEq.mjEQ_WELD or {
            int(model.eq_obj1id[weld]),
            int(model.eq_obj2id[weld]),
        } != {target, int(bodies[0])}:
            raise SceneError(f"equality {WELD!r} must weld {TARGET_BODY!r} to 'gripper'")
        act = need(model, obj.mjOBJ_ACTUATOR, APERTURE_ACTUATOR)
        if not model.actuator_ctrllimited[act]:
            raise SceneError(f"spatial gripper actuator {APERTURE_ACTUATOR!r} needs a ctrlrange")
        lo, hi = (float(v) for v in model.actuator_ctrlrange[act])
        return cls(
            free_qpos_adr=int(model.jnt_qposadr[free]),
            free_dof_adr=int(model.jnt_dofadr[free]),
            finger_qpos_adr=np.array([model.jnt_qposadr[j] for j in fingers]),
            finger_dof_adr=np.array([model.jnt_dofadr[j] for j in fingers]),
            mocap_id=mocap,
            aperture_actuator=act,
            aperture_range_m=(lo, hi),
            tcp_site=tcp,
            weld_id=weld,
            body_ids=bodies,
            geom_ids=np.flatnonzero(np.isin(model.geom_bodyid, bodies)),
            pad_geom_ids=np.array([need(model, obj.mjOBJ_GEOM, n) for n in PAD_GEOMS]),
            max_speed_mps=_numeric(model, MAX_SPEED),
            max_angular_speed_radps=_numeric(model, MAX_ANGULAR_SPEED),
            lead_margin_m=_numeric(model, LEAD_MARGIN),
            lead_per_speed_s=_numeric(model, LEAD_PER_SPEED),
            max_lead_rad=_numeric(model, MAX_LEAD_ANGLE),
        )

    def max_lead_m(self, speed_mps: float) -> float:
        """How far (m) the mocap target may lead the TCP when commanded at ``speed_mps``."""
        return self.lead_margin_m + self.lead_per_speed_s * speed_mps

    def tcp_pose(self, data: mujoco.MjData) -> FloatArray:
        """(7,) TCP pose (x, y, z, qw, qx, qy, qz) in the world (m; canonical unit quaternion,
        w >= 0): the free joint's qpos, copied."""
        pose = data.qpos[self.free_qpos_adr : self.free_qpos_adr + 7].copy()
        pose[3:] = _canonical(pose[3:])
        return pose

    def target_pose(self, data: mujoco.MjData) -> FloatArray:
        """(7,) the mocap target's pose, the TCP pose the weld pulls toward (m, unit quaternion)."""
        return np.concatenate([data.mocap_pos[self.mocap_id], _canonical(data.mocap_quat[self.mocap_id])])

    def aperture(self, data: mujoco.MjData) -> float:
        """Distance between the pads' inner faces, m."""
        return float(data.qpos[self.finger_qpos_adr].sum())

    def set_pose(self, data: mujoco.MjData, pose: ArrayLike, aperture_m: float) -> None:
        """Place the gripper at rest at ``pose`` (7,) with the fingers at ``aperture_m`` (m): the
        free joint, the mocap target and the aperture ctrl agree. Call ``mj_forward`` after."""
        p = _finite(pose, "pose", 7)
        q = _unit(p[3:], "pose's quaternion")
        a = float(np.clip(_finite(aperture_m, "aperture_m", ()), *self.aperture_range_m))
        data.qpos[self.free_qpos_adr : self.free_qpos_adr + 7] = np.concatenate([p[:3], q])
        data.qvel[self.free_dof_adr : self.free_dof_adr + 6] = 0.0
        data.qpos[self.finger_qpos_adr] = a / 2.0
        data.qvel[self.finger_dof_adr] = 0.0
        data.mocap_pos[self.mocap_id] = p[:3]
        data.mocap_quat[self.mocap_id] = q
        data.ctrl[self.aperture_actuator] = a

    def command(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        *,
        velocity_world_mps: ArrayLike,
        quat_target: ArrayLike,
        aperture_m: float,
        dt_s: float,
    ) -> bool:
        """Set the targets for the next control step of ``dt_s`` s (call it, then step the physics
        for ``dt_s``). Returns True: a free-floating hand reaches every pose (the arm's
        ``JacoIndex.command`` may not).

        Position by velocity: the mocap target moves by ``velocity_world_mps`` (3,) m/s (scaled
        down to ``max_speed_mps`` if faster) times ``dt_s``. Orientation by target: the mocap
        quaternion turns toward ``quat_target`` (4,) at up to ``max_angular_speed_radps``.
        Anti-windup: the target never leads the TCP by more than ``max_lead_m(speed)`` (the
        weld's lag at that speed plus a margin) and ``max_lead_rad``, so a blocked hand (pressed
        on the table) presses with a bounded force instead of one that grows while the command
        lasts (for the shipped weld, measured: 5 N idle, 12 N pushed at 0.1 m/s, 23 N at
        0.25 m/s); and the part of the lead that points against the commanded velocity is
        dropped, so a reversed command takes effect at once instead of first winding the target
        back.
        ``aperture_m`` (m, clipped to the actuator's range) is the pads' target inner-face distance.
        """
        if data.mocap_pos.shape[0] != model.nmocap or data.qpos.shape[0] != model.nq:
            raise InvalidArgumentError("data does not belong to model (nq or nmocap differ)")
        v, q_goal, a, dt, speed = command_inputs(
            velocity_world_mps, quat_target, aperture_m, dt_s, self.max_speed_mps
        )
        tcp = data.qpos[self.free_qpos_adr : self.free_qpos_adr + 7]
        lead = data.mocap_pos[self.mocap_id] - tcp[:3]
        if speed > 0.0:
            backward = float(lead @ v) / float(v @ v)
            if backward < 0.0:
                lead -= backward * v
        lead += v * dt
        distance, limit = float(np.linalg.norm(lead)), self.max_lead_m(min(speed, self.max_speed_mps))
        if distance > limit:
            lead *= limit / distance
        data.mocap_pos[self.mocap_id] = tcp[:3] + lead

        q_now = data.mocap_quat[self.mocap_id].copy()
        step = self.max_angular_speed_radps * dt
        q_new = turn_toward(q_now, q_goal, step)
        q_new = turn_toward(np.array(tcp[3:]), q_new, self.max_lead_rad)
        data.mocap_quat[self.mocap_id] = _canonical(q_new)
        data.ctrl[self.aperture_actuator] = float(np.clip(a, *self.aperture_range_m))
        return True


def command_inputs(
    velocity_world_mps: ArrayLike,
    quat_target: ArrayLike,
    aperture_m: float,
    dt_s: float,
    max_speed_mps: float,
) -> tuple[FloatArray, FloatArray, float, float, float]:
    """A command law's inputs checked: the velocity (3,) capped at ``max_speed_mps``, the unit
    goal quaternion (4,), the aperture, dt (> 0) and the speed asked for (before the cap)."""
    v = _finite(velocity_world_mps, "velocity_world_mps", 3)
    q_goal = _unit(quat_target, "quat_target")
    a = float(_finite(aperture_m, "aperture_m", ()))
    dt = float(_finite(dt_s, "dt_s", ()))
    if dt <= 0.0:
        raise InvalidArgumentError(f"dt_s must be > 0 s; got {dt_s!r}")
    speed = float(np.linalg.norm(v))
    if speed > max_speed_mps:
        v = v * (max_speed_mps / speed)
    return v, q_goal, a, dt, speed


def turn_toward(q_from: FloatArray, q_to: FloatArray, max_angle_rad: float) -> FloatArray:
    """(4,) ``q_to``, or the rotation ``max_angle_rad`` of the short way from ``q_from`` toward
    it if that is farther: a slerp of single quaternions with MuJoCo's own quaternion functions
    (called every control step; the vectorised ``se3`` helpers cost ~1 ms a call here)."""
    if float(q_from @ q_to) < 0.0:
        q_to = -q_to  # the same rotation, on the short way's side
    turn = np.zeros(3)
    mujoco.mju_subQuat(turn, q_to, q_from)  # q_from * exp(turn) = q_to
    angle = math.sqrt(float(turn @ turn))  # np.linalg.norm's formula, without its overhead
    if angle <= max_angle_rad:
        return np.asarray(q_to, dtype=np.float64)
    out = np.array(q_from, dtype=np.float64)
    mujoco.mju_quatIntegrate(out, turn, max_angle_rad / angle)
    return out


def _finite(value: ArrayLike, name: str, shape: int | tuple[()]) -> FloatArray:
    arr = np.asarray(value, dtype=float)
    want = (shape,) if isinstance(shape, int) else shape
    if arr.shape != want or not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{name} must be finite with shape {want}; got {value!r}")
    return arr


def _unit(value: ArrayLike, name: str) -> FloatArray:
    q = _finite(value, name, 4)
    if np.linalg.norm(q) < 1e-9:
        raise InvalidArgumentError(f"{name} must be a non-zero quaternion (qw, qx, qy, qz); got {value!r}")
    return _canonical(q)
