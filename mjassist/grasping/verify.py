"""Physics verification of grasp candidates: execute each one in a copy of the scene.

Procedure (a fresh ``MjData`` per candidate; the ``Scene`` is never touched):

1. Sweep: the open hand is checked kinematically at the pre-grasp pose and every 5 mm along the
   approach; penetration beyond tolerance there is COLLISION_ON_APPROACH, without simulating.
2. Approach: teleport to the pre-grasp pose, open, and follow a trapezoidal-velocity path in along
   the approach axis (vx/vz servos: feed-forward plus a P loop; theta and aperture held by their
   position servos). COLLISION_ON_APPROACH if a gripper geom penetrates anything beyond tolerance,
   any object moves, the hand is pushed off its path, or it does not reach the grasp pose.
3. Close: aperture target ``aperture_m - hand.full_grip_offset_m`` (0.05 m for the shipped
   gripper: the full 10 N grip at the predicted width), or the servo's minimum, until the fingers
   stop. NO_CONTACT unless both fingertips touch one object.
4. Lift: the same profile straight up by ``lift_m``, then a short hold. VERIFIED if that object rose
   by ``min_rise_fraction * lift_m`` with both fingertips still on it, else SLIPPED.

Non-finite state or any MuJoCo warning at any point is UNSTABLE. The servos' ranges and the
fingertips come from ``scene.hand``.
"""

from __future__ import annotations

import logging
import math
import numbers
from collections.abc import Iterator, Sequence

import mujoco
import numpy as np

from mjassist.arrays import FloatArray
from mjassist.errors import InvalidArgumentError, InvalidTypeError, SimulationError
from mjassist.geometry import plane, se2
from mjassist.geometry.space import SE2
from mjassist.grasping import grasps
from mjassist.grasping.grasps import GraspCandidate, Outcome, Verification
from mjassist.scene.physics import check_health
from mjassist.scene.scene import Scene

log = logging.getLogger(__name__)

CONTROL_STEPS = 2  # physics steps per control update: 4 ms, a 250 Hz controller
TRACK_GAIN_PER_S = 40.0  # P gain on the path error; K * 4 ms = 0.16 keeps the sampled loop well damped
ACCEL_MPS2 = 15.0  # path acceleration ~1.5 g: short strokes; a held object feels <= 2.5 g (a harsh lift)
PATH_TOL_M = 2e-3  # free motion tracks within 0.2 mm; 2 mm off the path means something blocks it
ANGLE_TOL_RAD = math.radians(3.0)  # theta (a 1 N m servo) knocked off target by a hit
APERTURE_TOL_M = 2e-3  # the open fingers pushed apart or together by a hit
REACH_TOL_M = 1e-3  # the TCP must end this close to the grasp pose before closing
REACH_EXTRA_S = 0.04  # time allowed after the path ends to come within REACH_TOL_M
MOVED_TOL_M = 3e-3  # settled props creep < 0.1 mm in a run; more means the hand pushed one
MOVED_TOL_RAD = math.radians(3.0)
CLOSE_MIN_S, CLOSE_MAX_S = 0.02, 0.16  # the 8 mm opening margin closes in ~40 ms, free air in ~0.15 s
FINGERS_STOPPED_MPS = 5e-3  # aperture rate below this for 3 updates in a row: the fingers stopped
VERIFY_HOLD_S = 0.02  # after the lift, so an object that is still slipping shows it
HEALTH_EVERY = 8  # updates between health checks (each costs ~10 us); every verdict checks too


def _number(name: str, value: object, low: float, high: float, *, low_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidTypeError(f"{name} must be a real number; got {value!r} of type {type(value).__name__}")
    v = float(value)
    if not (math.isfinite(v) and (v > low if low_open else v >= low) and v <= high):
        raise InvalidArgumentError(
            f"{name} must be in {'(' if low_open else '['}{low}, {high}]; got {value!r}"
        )
    return v


def trapezoid(
    t: float, distance: float, speed: float, accel: float = ACCEL_MPS2
) -> tuple[float, float, float]:
    """Trapezoidal velocity over ``distance`` m at cruise ``speed`` m/s with ramps of ``accel``
    m/s^2: (position m, velocity m/s, total duration s) at time ``t`` s."""
    if distance <= 0.0:
        return 0.0, 0.0, 0.0
    v = min(speed, math.sqrt(accel * distance))  # short strokes never reach full speed
    ta = v / accel
    total = distance / v + ta
    if t >= total:
        return distance, 0.0, total
    if t < ta:
        return 0.5 * accel * t * t, accel * t, total
    if t > total - ta:
        return distance - 0.5 * accel * (total - t) ** 2, accel * (total - t), total
    return 0.5 * v * ta + v * (t - ta), v, total


class _Run:
    """One candidate's execution on a private ``MjData``."""

    def __init__(self, scene: Scene, tol: float, speed: float) -> None:
        self.scene, self.model, self.data = scene, scene.model, scene.new_data()
        self.g, self.hand, self.tol, self.speed = scene.gripper, scene.hand, tol, speed
        self.vx, self.vz, _, self.aperture_act = self.hand.actuator_ids
        self.tips = list(self.hand.fingertip_geom_ids)
        self.u_lo, self.u_hi = self.hand.velocity_range_mps
        self.is_gripper = np.zeros(self.model.ngeom, bool)
        self.is_gripper[self.g.geom_ids] = True
        self.bodies = np.array([o.body_id for o in scene.objects], dtype=np.int64)
        self.dt = self.model.opt.timestep * CONTROL_STEPS
        # The velocity servos are first order with time constant moving mass / kv (0.4 / 100 = 4 ms).
        mass = self.model.body_subtreemass[self.g.body_ids[0]]
        self.lag_s = float(mass / self.model.actuator_gainprm[self.vx, 0])
        self.start = self.object_poses()
        self.updates = 0

    def object_poses(self) -> FloatArray:
        """(n, 3) objects' (x, z, theta), as of the last step's kinematics."""
        return plane.planar_pose(self.data.xpos[self.bodies], self.data.xmat[self.bodies]).reshape(-1, 3)

    def advance(self, ref: FloatArray, vel: FloatArray) -> None:
        """One control update toward the TCP (x, z) reference ``ref`` m moving at ``vel`` m/s."""
        tcp = self.data.qpos[self.g.qpos_adr[:2]]
        u = np.clip(vel + TRACK_GAIN_PER_S * (ref - tcp), self.u_lo, self.u_hi)
        self.data.ctrl[[self.vx, self.vz]] = u
        mujoco.mj_step(self.model, self.data, nstep=CONTROL_STEPS)
        self.updates += 1
        if self.updates % HEALTH_EVERY == 0:
            check_health(self.model, self.data)

    def follow(
        self, start: FloatArray, direction: FloatArray, distance: float, extra_s: float
    ) -> Iterator[tuple[bool, float, float]]:
        """Drive the TCP from ``start`` along unit ``direction``; after each update yield
        (path finished, reference distance along it m, TCP distance from the reference m)."""
        total = trapezoid(0.0, distance, self.speed)[2]
        for k in range(math.ceil((total + extra_s) / self.dt)):
            t = k * self.dt
            s = trapezoid(t, distance, self.speed)[0]
            # Feed forward the velocity mid-update plus the servo lag ahead: tracking within 0.2 mm.
            v = trapezoid(t + 0.5 * self.dt + self.lag_s, distance, self.speed)[1]
            self.advance(start + s * direction, v * direction)
            s = trapezoid(t + self.dt, distance, self.speed)[0]
            tcp = self.data.qpos[self.g.qpos_adr[:2]]
            yield t + self.dt >= total, s, float(np.linalg.norm(tcp - start - s * direction))

    def contacts(self) -> tuple[float, set[int], set[int]]:
        """Deepest gripper penetration (m) and the objects the left and right fingertips touch."""
        d, n = self.data, self.data.ncon
        g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
        mine = self.is_gripper[g1] != self.is_gripper[g2]
        depth = float(max(0.0, -d.contact.dist[:n][mine].min())) if mine.any() else 0.0
        left, right = (self.scene.geom_object[np.concatenate([g2[g1 == t], g1[g2 == t]])] for t in self.tips)
        return depth, {int(o) for o in left if o >= 0}, {int(o) for o in right if o >= 0}

    def approach(self, cand: GraspCandidate, distance: float) -> str | None:
        """Move in from the pre-grasp pose: why it counts as a collision, or None."""
        pre = cand.pregrasp_pose(distance)
        for done, s, off in self.follow(
            SE2.translation(pre), grasps.approach_axis(SE2.angle(cand.pose)), distance, REACH_EXTRA_S
        ):
            depth = self.contacts()[0]
            moved = self.object_poses() - self.start
            shift, turn = np.hypot(moved[:, 0], moved[:, 1]), np.abs(se2.angle_difference(moved[:, 2], 0.0))
            gone = np.flatnonzero((shift > MOVED_TOL_M) | (turn > MOVED_TOL_RAD))
            pose, aperture = self.g.tcp_pose(self.data), self.g.aperture(self.data)
            at = f"{1e3 * s:.1f} of {1e3 * distance:.1f} mm in"
            if depth > self.tol:
                return f"a gripper geom penetrated {1e3 * depth:.2f} mm at {at}"
            if gone.size:
                i = int(gone[0])
                return f"object {i} moved {1e3 * shift[i]:.1f} mm, {np.degrees(turn[i]):.1f} deg at {at}"
            if off > PATH_TOL_M:
                return f"the TCP was pushed {1e3 * off:.1f} mm off its path at {at}"
            turned, opened = SE2.angle(pose) - SE2.angle(cand.pose), aperture - cand.open_aperture_m
            if abs(turned) > ANGLE_TOL_RAD or abs(opened) > APERTURE_TOL_M:
                knock = f"theta {np.degrees(turned):+.1f} deg, aperture {1e3 * opened:+.1f} mm"
                return f"the hand was knocked off target ({knock}) at {at}"
            if done and np.linalg.norm(SE2.translation(pose) - SE2.translation(cand.pose)) < REACH_TOL_M:
                return None
        short = float(
            np.linalg.norm(SE2.translation(self.g.tcp_pose(self.data)) - SE2.translation(cand.pose))
        )
        return f"the TCP stopped {1e3 * short:.1f} mm short of the grasp pose"

    def close(self, cand: GraspCandidate) -> str:
        """Close on the spot until the fingers stop (or CLOSE_MAX_S); says how far and how long."""
        full_grip = max(self.hand.min_aperture_m, cand.aperture_m - self.hand.full_grip_offset_m)
        self.data.ctrl[self.aperture_act] = full_grip
        quiet, k = 0, 0
        while k * self.dt < CLOSE_MAX_S and not (quiet >= 3 and k * self.dt >= CLOSE_MIN_S):
            self.advance(SE2.translation(cand.pose), np.zeros(2))
            k += 1
            rate = float(self.data.qvel[self.g.dof_adr[3:]].sum())  # d(aperture)/dt, m/s
            quiet = quiet + 1 if abs(rate) < FINGERS_STOPPED_MPS else 0
        return f"closed to {1e3 * self.g.aperture(self.data):.1f} mm in {1e3 * k * self.dt:.0f} ms"


def _execute(
    scene: Scene, cand: GraspCandidate, opts: tuple[float, ...], checker: grasps.CollisionChecker
) -> Verification:
    distance, lift, speed, fraction = opts
    pre = cand.pregrasp_pose(distance)
    hit = checker.first_collision(cand.pose, cand.open_aperture_m, distance)
    if hit is not None:
        s, depth = hit
        where = "the pre-grasp pose" if s == 0.0 else f"{1e3 * s:.1f} mm along the approach"
        text = f"the open hand penetrates {1e3 * depth:.2f} mm at {where} (not simulated)"
        return Verification(Outcome.COLLISION_ON_APPROACH, -1, 0.0, text)
    run = _Run(scene, checker.tolerance_m, speed)
    scene.gripper.set_pose(run.data, pre, cand.open_aperture_m)
    mujoco.mj_forward(run.model, run.data)
    held = -1
    try:
        reason = run.approach(cand, distance)
        check_health(run.model, run.data)  # a diverged run is UNSTABLE, not a collision
        if reason is not None:
            return Verification(Outcome.COLLISION_ON_APPROACH, -1, 0.0, reason)
        closed = run.close(cand)
        check_health(run.model, run.data)
        _, left, right = run.contacts()
        if not left & right:
            text = f"{closed}; left tip on objects {sorted(left)}, right tip on {sorted(right)}"
            return Verification(Outcome.NO_CONTACT, -1, 0.0, text)
        held = cand.object_id if cand.object_id in left & right else min(left & right)
        z0 = float(run.data.xpos[run.bodies[held], 2])
        for _ in run.follow(SE2.translation(cand.pose), np.array([0.0, 1.0]), lift, VERIFY_HOLD_S):
            pass
        check_health(run.model, run.data)
        rise = float(run.data.xpos[run.bodies[held], 2]) - z0
        _, left, right = run.contacts()
        hand = float(scene.gripper.tcp_pose(run.data)[1] - cand.pose[1])
        text = f"{closed}; object {held} rose {1e3 * rise:.1f} of {1e3 * lift:.1f} mm (hand {1e3 * hand:.1f})"
        on = held in left & right
        outcome = Outcome.VERIFIED if on and rise >= fraction * lift else Outcome.SLIPPED
        return Verification(
            outcome, held, rise, text if on else f"{text}; tips now on {sorted(left)}, {sorted(right)}"
        )
    except SimulationError as err:
        return Verification(Outcome.UNSTABLE, held, 0.0, str(err))


def _options(scene: object, *values: object) -> tuple[tuple[float, ...], grasps.CollisionChecker]:
    """Checked (distance, lift, speed, fraction) and a collision checker at the checked tolerance."""
    if not isinstance(scene, Scene):
        raise InvalidTypeError(f"scene must be an mjassist Scene; got {type(scene).__name__}")
    distance, lift, speed, fraction, tol = values
    top = scene.hand.max_speed_mps  # what the velocity servos allow
    opts = (
        _number("pregrasp_distance_m", distance, 0.0, 0.15),
        _number("lift_m", lift, 0.0, 0.2, low_open=True),
        _number("speed_mps", top if speed is None else speed, 0.0, top, low_open=True),
        _number("min_rise_fraction", fraction, 0.0, 1.0, low_open=True),
    )
    tol = _number("penetration_tolerance_m", tol, 0.0, 0.1, low_open=True)
    return opts, grasps.CollisionChecker(scene, tolerance_m=tol)


def verify_grasp(
    scene: Scene,
    candidate: GraspCandidate,
    *,
    pregrasp_distance_m: float = 0.03,
    lift_m: float = 0.05,
    speed_mps: float | None = None,
    min_rise_fraction: float = 0.8,
    penetration_tolerance_m: float = grasps.PENETRATION_TOLERANCE_M,
) -> Verification:
    """Execute ``candidate`` in a copy of ``scene`` (see the module docstring) and say how it went.

    Distances in m; ``speed_mps`` the peak hand speed on approach and lift, at most (and by
    default) the hand's top servo speed (``scene.hand.max_speed_mps``, 0.5 for the shipped gripper);
    ``penetration_tolerance_m`` the deepest gripper contact that does not count as a collision.
    """
    if not isinstance(candidate, GraspCandidate):
        raise InvalidTypeError(f"candidate must be a GraspCandidate; got {type(candidate).__name__}")
    opts, checker = _options(
        scene, pregrasp_distance_m, lift_m, speed_mps, min_rise_fraction, penetration_tolerance_m
    )
    return _execute(scene, candidate, opts, checker)


def verify_grasps(
    scene: Scene,
    candidates: Sequence[GraspCandidate],
    *,
    pregrasp_distance_m: float = 0.03,
    lift_m: float = 0.05,
    speed_mps: float | None = None,
    min_rise_fraction: float = 0.8,
    penetration_tolerance_m: float = grasps.PENETRATION_TOLERANCE_M,
) -> tuple[GraspCandidate, ...]:
    """Copies of ``candidates``, in order, with ``.verification`` set; options as ``verify_grasp``.

    Each runs from the settled state, so a result does not depend on order or batching.
    """
    opts, checker = _options(
        scene, pregrasp_distance_m, lift_m, speed_mps, min_rise_fraction, penetration_tolerance_m
    )
    if isinstance(candidates, GraspCandidate) or not isinstance(candidates, Sequence):
        raise InvalidTypeError(
            f"candidates must be a sequence of GraspCandidate; got {type(candidates).__name__}"
        )
    for i, c in enumerate(candidates):
        if not isinstance(c, GraspCandidate):
            raise InvalidTypeError(f"candidates[{i}] must be a GraspCandidate; got {type(c).__name__}")
    out = []
    for i, c in enumerate(candidates):
        v = _execute(scene, c, opts, checker)
        log.debug("grasp %d at %s: %s (%s)", i, np.round(c.pose, 4).tolist(), v.outcome.value, v.detail)
        out.append(c.with_verification(v))
    n_ok = sum(1 for c in out if c.verification is not None and c.verification.ok)
    log.info("verified %d of %d grasp candidates in %s", n_ok, len(out), scene.source)
    return tuple(out)
