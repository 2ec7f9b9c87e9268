"""Physics verification of spatial grasp candidates: execute each one in a copy of the scene.

Procedure (a fresh ``MjData`` per candidate; the ``SpatialScene`` is never touched):

1. Sweep: the open hand is placed kinematically at the pre-grasp pose, the grasp pose and every
   5 mm between; penetration beyond tolerance is COLLISION_ON_APPROACH, without simulating (a
   hand teleported into an object would fling it).
2. Approach: teleport the open hand to the pre-grasp pose ``pregrasp_m`` back along the
   approach axis and drive it in on a trapezoidal speed profile through the gripper's command
   law (``SpatialGripperIndex.command``: velocity for position, the candidate's quaternion as
   the orientation target). COLLISION_ON_APPROACH if a gripper geom penetrates anything beyond
   tolerance, any object moves, the hand is held back or pushed off its path, turned or has its
   fingers pushed, or it does not reach the grasp pose.
3. Close: aperture target ``aperture_m - hand.full_grip_offset_m`` (the full grip force at the
   predicted width), or the servo's minimum, until the fingers stop. NO_CONTACT unless both
   pads touch one object.
4. Lift: the same profile straight up (world +z) by ``lift_m``. SLIPPED unless that object rose
   by ``min_rise_fraction * lift_m`` with both pads still on it.
5. Hold ``hold_s`` in place. DROPPED if by then the object has left a pad, sunk more than
   ``HOLD_SINK_TOL_M`` in the hand or fallen below ``min_rise_fraction * lift_m``; else VERIFIED.

Non-finite state or any MuJoCo warning at any point is UNSTABLE. The planar sibling is
``grasping.verify``; outcomes and the result are its ``Outcome`` and ``Verification``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from mjassist.arrays import FloatArray
from mjassist.checks import real
from mjassist.errors import InvalidArgumentError, InvalidTypeError, SimulationError
from mjassist.geometry import se3
from mjassist.grasping.grasps import PENETRATION_TOLERANCE_M, SWEEP_STEP_M, Outcome, Verification
from mjassist.grasping.spatial_grasps import SpatialGraspCandidate
from mjassist.grasping.verify import trapezoid
from mjassist.scene.physics import check_health
from mjassist.scene.spatial_scene import SpatialScene

log = logging.getLogger(__name__)

CONTROL_DT_S = 0.01  # the command law's control step (as its tests drive it): 5 physics steps of 2 ms
SPEED_MPS = 0.1  # approach and lift: the keypad's speed, at which the command law is measured
ACCEL_MPS2 = 1.0  # ramps of 0.1 s: the weld then lags its target by ~a / k = 0.2 mm beyond v * 0.04 s
# Free motion leads the TCP by the weld's lag (lead_per_speed_s * v) plus at most 0.8 mm
# (measured: the target's v * dt jump each update); the command law clamps the lead 3 mm past
# that lag, so 2 mm past it means the hand is held back or pushed.
LAG_TOL_M = 2e-3
ANGLE_TOL_RAD = math.radians(3.0)  # the hand turned off its target by a hit (free: < 0.01 deg)
APERTURE_TOL_M = 2e-3  # the open fingers pushed apart or together by a hit
REACH_TOL_M = 1e-3  # the TCP must end this close to the grasp pose before closing
REACH_EXTRA_S = 0.1  # after the path ends, time to come within REACH_TOL_M (measured: at once)
MOVED_TOL_M = 3e-3  # settled props stay put (|qvel| < 1e-3 when settled); 3 mm means a push
MOVED_TOL_RAD = math.radians(3.0)
CLOSE_MIN_S, CLOSE_MAX_S = 0.03, 0.4  # measured: on a box stopped after 70 ms, on air after 130 ms
FINGERS_STOPPED_MPS = 5e-3  # aperture rate below this for 3 updates in a row: the fingers stopped
SETTLE_AFTER_LIFT_S = 0.05  # after the lift path, so an object that is still slipping shows it
HOLD_SINK_TOL_M = 5e-3  # a good hold sinks < 0.1 mm in 1 s (noslip); 5 mm means it is being lost
HEALTH_EVERY = 10  # updates between health checks (0.1 s); every verdict checks as well
_STOPPED_UPDATES = 3  # quiet updates in a row (30 ms) before the fingers count as stopped


@dataclass(frozen=True)
class _Options:
    pregrasp_m: float
    lift_m: float
    hold_s: float
    speed_mps: float
    min_rise_fraction: float
    tolerance_m: float


class _Run:
    """One candidate's execution on a private ``MjData``."""

    def __init__(self, scene: SpatialScene, cand: SpatialGraspCandidate, opts: _Options) -> None:
        self.scene, self.cand, self.opts = scene, cand, opts
        self.model, self.data, self.g = scene.model, scene.new_data(), scene.floating
        self.n_sub = max(1, round(CONTROL_DT_S / self.model.opt.timestep))
        self.dt = self.n_sub * self.model.opt.timestep
        self.is_gripper = np.zeros(self.model.ngeom, bool)
        self.is_gripper[self.g.geom_ids] = True
        self.pads = [int(p) for p in self.g.pad_geom_ids]
        self.bodies = np.array([o.body_id for o in scene.objects], dtype=np.int64)
        self.quat = cand.pose[3:]
        self.aperture_cmd = cand.open_aperture_m
        self.start = self.object_poses()
        self.updates = 0

    # --- sensing ---------------------------------------------------------------------------------

    def object_poses(self) -> FloatArray:
        """(n, 7) the objects' poses, as of the last step's kinematics (copies)."""
        return np.concatenate([self.data.xpos[self.bodies], self.data.xquat[self.bodies]], 1).reshape(-1, 7)

    def contacts(self) -> tuple[float, set[int], set[int]]:
        """Deepest gripper penetration into anything (m) and the objects each pad touches."""
        d, n = self.data, self.data.ncon
        g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
        mine = self.is_gripper[g1] != self.is_gripper[g2]
        depth = float(max(0.0, -d.contact.dist[:n][mine].min())) if mine.any() else 0.0
        left, right = (self.scene.geom_object[np.concatenate([g2[g1 == p], g1[g2 == p]])] for p in self.pads)
        return depth, {int(o) for o in left if o >= 0}, {int(o) for o in right if o >= 0}

    def tcp(self) -> FloatArray:
        """(7,) the TCP pose now (a copy)."""
        return self.g.tcp_pose(self.data)

    # --- acting ----------------------------------------------------------------------------------

    def advance(self, velocity: FloatArray) -> None:
        """One control update: the command law toward ``velocity`` (3,) m/s, then the physics."""
        self.g.command(
            self.model,
            self.data,
            velocity_world_mps=velocity,
            quat_target=self.quat,
            aperture_m=self.aperture_cmd,
            dt_s=self.dt,
        )
        mujoco.mj_step(self.model, self.data, nstep=self.n_sub)
        self.updates += 1
        if self.updates % HEALTH_EVERY == 0:
            check_health(self.model, self.data)

    def path_steps(
        self, direction: FloatArray, distance: float, extra_s: float
    ) -> list[tuple[FloatArray, float]]:
        """The per-update commands of a trapezoidal stroke of ``distance`` m along unit
        ``direction`` (3,), then ``extra_s`` s at rest: (velocity (3,) m/s, distance done m).

        The velocity of each update is the profile's mean over it, so the mocap target lands on
        the profile exactly at every update's end."""
        total = trapezoid(0.0, distance, self.opts.speed_mps, ACCEL_MPS2)[2]
        out = []
        for k in range(math.ceil((total + extra_s) / self.dt - 1e-9)):
            s0 = trapezoid(k * self.dt, distance, self.opts.speed_mps, ACCEL_MPS2)[0]
            s1 = trapezoid((k + 1) * self.dt, distance, self.opts.speed_mps, ACCEL_MPS2)[0]
            out.append(((s1 - s0) / self.dt * direction, s1))
        return out

    def approach(self) -> str | None:
        """Drive in from the pre-grasp pose: why it counts as a collision, or None."""
        cand, distance = self.cand, self.opts.pregrasp_m
        goal = cand.pose[:3]
        for velocity, s in self.path_steps(cand.approach_axis, distance, REACH_EXTRA_S):
            self.advance(velocity)
            pose = self.tcp()
            at = f"{1e3 * s:.1f} of {1e3 * distance:.1f} mm in"
            depth = self.contacts()[0]
            if depth > self.opts.tolerance_m:
                return f"a gripper geom penetrated {1e3 * depth:.2f} mm at {at}"
            now = self.object_poses()
            shift = np.linalg.norm(now[:, :3] - self.start[:, :3], axis=1)
            # 2 acos |<q, q0>|: plain numpy (this runs every update), accurate enough at degrees.
            dots = np.abs(np.sum(now[:, 3:] * self.start[:, 3:], axis=1))
            turn = 2.0 * np.arccos(np.minimum(dots, 1.0))
            gone = np.flatnonzero((shift > MOVED_TOL_M) | (turn > MOVED_TOL_RAD))
            if gone.size:
                i = int(gone[0])
                return f"object {i} moved {1e3 * shift[i]:.1f} mm, {np.degrees(turn[i]):.1f} deg at {at}"
            # The weld trails its target by lead_per_speed_s * v in free motion; beyond that (and
            # the lead limit's margin clamps at 3 mm) something holds the hand back or pushes it.
            lead = float(np.linalg.norm(self.data.mocap_pos[self.g.mocap_id] - pose[:3]))
            off = lead - self.g.lead_per_speed_s * float(np.linalg.norm(velocity))
            if off > LAG_TOL_M:
                return f"the hand was held back or pushed {1e3 * off:.1f} mm off its path at {at}"
            turned = float(se3.quat_angle(pose[3:], self.quat))
            opened = self.g.aperture(self.data) - cand.open_aperture_m
            if turned > ANGLE_TOL_RAD or abs(opened) > APERTURE_TOL_M:
                knock = f"turned {np.degrees(turned):.1f} deg, aperture {1e3 * opened:+.1f} mm"
                return f"the hand was knocked off target ({knock}) at {at}"
            if s >= distance and np.linalg.norm(pose[:3] - goal) < REACH_TOL_M:
                return None
        short = float(np.linalg.norm(self.tcp()[:3] - goal))
        return f"the TCP stopped {1e3 * short:.1f} mm short of the grasp pose"

    def close(self) -> str:
        """Close in place until the fingers stop (or CLOSE_MAX_S); says to what and how long."""
        hand = self.scene.hand
        self.aperture_cmd = max(hand.min_aperture_m, self.cand.aperture_m - hand.full_grip_offset_m)
        quiet, k, zero = 0, 0, np.zeros(3)
        while k * self.dt < CLOSE_MAX_S and not (quiet >= _STOPPED_UPDATES and k * self.dt >= CLOSE_MIN_S):
            self.advance(zero)
            k += 1
            rate = float(self.data.qvel[self.g.finger_dof_adr].sum())  # d(aperture)/dt, m/s
            quiet = quiet + 1 if abs(rate) < FINGERS_STOPPED_MPS else 0
        return f"closed to {1e3 * self.g.aperture(self.data):.1f} mm in {1e3 * k * self.dt:.0f} ms"

    def height_in_hand(self, body: int) -> float:
        """The object's height above the TCP along world z, m (it sinks as it slips out)."""
        return float(self.data.xpos[body, 2] - self.data.qpos[self.g.free_qpos_adr + 2])


def _sweep(scene: SpatialScene, cand: SpatialGraspCandidate, opts: _Options) -> str | None:
    """Kinematic check of the open hand along the approach: why it collides, or None. The grasp
    pose and the pre-grasp pose, where collisions are likeliest, are checked first."""
    model, data, g = scene.model, scene.new_data(), scene.floating
    is_gripper = np.zeros(model.ngeom, bool)
    is_gripper[g.geom_ids] = True
    n = max(2, math.ceil(opts.pregrasp_m / SWEEP_STEP_M) + 1)
    travelled = np.linspace(0.0, opts.pregrasp_m, n)
    for s in (travelled[-1], travelled[0], *travelled[1:-1]):
        g.set_pose(data, cand.pregrasp_pose(opts.pregrasp_m - float(s)), cand.open_aperture_m)
        mujoco.mj_fwdPosition(model, data)
        c = data.contact[: data.ncon]
        mine = is_gripper[c.geom1] != is_gripper[c.geom2]
        depth = float(max(0.0, -c.dist[mine].min())) if mine.any() else 0.0
        if depth > opts.tolerance_m:
            where = "the pre-grasp pose" if s == 0.0 else f"{1e3 * s:.1f} mm along the approach"
            return f"the open hand penetrates {1e3 * depth:.2f} mm at {where} (not simulated)"
    return None


def _execute(scene: SpatialScene, cand: SpatialGraspCandidate, opts: _Options) -> Verification:
    hit = _sweep(scene, cand, opts)
    if hit is not None:
        return Verification(Outcome.COLLISION_ON_APPROACH, -1, 0.0, hit)
    run = _Run(scene, cand, opts)
    scene.floating.set_pose(run.data, cand.pregrasp_pose(opts.pregrasp_m), cand.open_aperture_m)
    mujoco.mj_forward(run.model, run.data)
    held, zero = -1, np.zeros(3)
    try:
        reason = run.approach()
        check_health(run.model, run.data)  # a diverged run is UNSTABLE, not a collision
        if reason is not None:
            return Verification(Outcome.COLLISION_ON_APPROACH, -1, 0.0, reason)
        closed = run.close()
        check_health(run.model, run.data)
        _, left, right = run.contacts()
        if not left & right:
            text = f"{closed}; left pad on objects {sorted(left)}, right pad on {sorted(right)}"
            return Verification(Outcome.NO_CONTACT, -1, 0.0, text)
        held = cand.object_id if cand.object_id in left & right else min(left & right)
        body = int(run.bodies[held])
        z0 = float(run.data.xpos[body, 2])
        for velocity, _ in run.path_steps(np.array([0.0, 0.0, 1.0]), opts.lift_m, SETTLE_AFTER_LIFT_S):
            run.advance(velocity)
        check_health(run.model, run.data)
        rise = float(run.data.xpos[body, 2]) - z0
        _, left, right = run.contacts()
        lift = opts.lift_m
        hand = float(run.tcp()[2] - cand.pose[2])  # a hand too weak for the load stalls (lead limit)
        text = f"{closed}; object {held} rose {1e3 * rise:.1f} of {1e3 * lift:.1f} mm (hand {1e3 * hand:.1f})"
        threshold = opts.min_rise_fraction * lift
        if held not in left & right or rise < threshold:
            pads = "" if held in left & right else f"; pads now on {sorted(left)}, {sorted(right)}"
            if hand < threshold:
                pads += "; the hand stalled under the load"
            return Verification(Outcome.SLIPPED, held, rise, text + pads)
        in_hand = run.height_in_hand(body)
        for _ in range(round(opts.hold_s / run.dt)):
            run.advance(zero)
        check_health(run.model, run.data)
        end = float(run.data.xpos[body, 2]) - z0
        sink = in_hand - run.height_in_hand(body)
        _, left, right = run.contacts()
        hand = float(run.tcp()[2] - cand.pose[2])
        text += (
            f", {1e3 * end:.1f} mm after {opts.hold_s:g} s held (hand {1e3 * hand:.1f}; "
            f"sank {1e3 * sink:.2f} mm in the hand)"
        )
        if held not in left & right or end < threshold or sink > HOLD_SINK_TOL_M:
            pads = "" if held in left & right else f"; pads now on {sorted(left)}, {sorted(right)}"
            return Verification(Outcome.DROPPED, held, end, text + pads)
        return Verification(Outcome.VERIFIED, held, end, text)
    except SimulationError as err:
        return Verification(Outcome.UNSTABLE, held, 0.0, str(err))


def _options(
    scene: object,
    pregrasp_m: object,
    lift_m: object,
    hold_s: object,
    speed_mps: object,
    min_rise_fraction: object,
    penetration_tolerance_m: object,
) -> _Options:
    if not isinstance(scene, SpatialScene):
        raise InvalidTypeError(f"scene must be an mjassist SpatialScene; got {type(scene).__name__}")
    return _Options(
        pregrasp_m=real("pregrasp_m", pregrasp_m, 0.0, 0.15),
        lift_m=real("lift_m", lift_m, 0.0, 0.2, lo_open=True),
        hold_s=real("hold_s", hold_s, 0.0, 10.0),
        speed_mps=real("speed_mps", speed_mps, 0.0, scene.hand.max_speed_mps, lo_open=True),
        min_rise_fraction=real("min_rise_fraction", min_rise_fraction, 0.0, 1.0, lo_open=True),
        tolerance_m=real("penetration_tolerance_m", penetration_tolerance_m, 0.0, 0.1, lo_open=True),
    )


def _check_candidate(scene: SpatialScene, candidate: object, name: str) -> SpatialGraspCandidate:
    if not isinstance(candidate, SpatialGraspCandidate):
        raise InvalidTypeError(f"{name} must be a SpatialGraspCandidate; got {type(candidate).__name__}")
    if candidate.hand != scene.hand:
        raise InvalidArgumentError(
            f"{name} was made for another gripper than the scene's ({candidate.hand} != {scene.hand}); "
            "generate candidates with the scene's hand"
        )
    return candidate


def verify_spatial_grasp(
    scene: SpatialScene,
    candidate: SpatialGraspCandidate,
    *,
    lift_m: float = 0.05,
    hold_s: float = 1.0,
    pregrasp_m: float = 0.05,
    speed_mps: float = SPEED_MPS,
    min_rise_fraction: float = 0.8,
    penetration_tolerance_m: float = PENETRATION_TOLERANCE_M,
) -> Verification:
    """Execute ``candidate`` in a copy of ``scene`` (see the module docstring) and say how it went.

    Distances in m, times in s; ``speed_mps`` the cruise speed of the approach and the lift (at
    most the command law's ``scene.hand.max_speed_mps``); ``penetration_tolerance_m`` the deepest
    gripper contact on the approach that does not count as a collision; ``min_rise_fraction``
    the part of ``lift_m`` the held object must rise by (after the lift and after the hold).
    ``Verification.lift_m`` is how far the held object stood above its height at the close when
    the run ended. Time: about 1150 physics steps and 230 command-law updates when it gets to
    the hold; a collision found by the sweep costs a few ms.
    """
    opts = _options(scene, pregrasp_m, lift_m, hold_s, speed_mps, min_rise_fraction, penetration_tolerance_m)
    return _execute(scene, _check_candidate(scene, candidate, "candidate"), opts)


def verify_spatial_grasps(
    scene: SpatialScene,
    candidates: Sequence[SpatialGraspCandidate],
    *,
    lift_m: float = 0.05,
    hold_s: float = 1.0,
    pregrasp_m: float = 0.05,
    speed_mps: float = SPEED_MPS,
    min_rise_fraction: float = 0.8,
    penetration_tolerance_m: float = PENETRATION_TOLERANCE_M,
) -> list[SpatialGraspCandidate]:
    """Copies of ``candidates``, in order, with ``.verification`` set; options as
    ``verify_spatial_grasp``. Each runs from the settled state, so a result does not depend on
    order or batching."""
    opts = _options(scene, pregrasp_m, lift_m, hold_s, speed_mps, min_rise_fraction, penetration_tolerance_m)
    if isinstance(candidates, SpatialGraspCandidate) or not isinstance(candidates, Sequence):
        raise InvalidTypeError(
            f"candidates must be a sequence of SpatialGraspCandidate; got {type(candidates).__name__}"
        )
    checked = [_check_candidate(scene, c, f"candidates[{i}]") for i, c in enumerate(candidates)]
    out = []
    for i, c in enumerate(checked):
        v = _execute(scene, c, opts)
        log.debug("grasp %d at %s: %s (%s)", i, np.round(c.pose, 4).tolist(), v.outcome.value, v.detail)
        out.append(c.with_verification(v))
    n_ok = sum(1 for c in out if c.verification is not None and c.verification.ok)
    log.info("verified %d of %d spatial grasp candidates in %s", n_ok, len(out), scene.source)
    return out
