"""Everything the assistant needs for one reach, planned at once: the trajectory bank to every
candidate grasp and the LTV-LQR gain table the whole bank shares."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mjassist.arrays import FloatArray
from mjassist.assistance.assist import Assistant, Mode
from mjassist.assistance.clearance import ClearanceGuard
from mjassist.assistance.lqr import PAPER_SCHEDULE, CostSchedule, GainTable, solve_gains
from mjassist.assistance.trajectory import (
    CONTROL_DT_S,
    REACH_SPEED_M_S,
    Rejection,
    TrajectoryBank,
    plan_trajectories,
)
from mjassist.checks import flag as _flag
from mjassist.geometry.space import SE2
from mjassist.grasping.contact_model import ContactModel
from mjassist.grasping.generate import DEFAULT_SAMPLES, generate_grasps
from mjassist.grasping.grasps import GraspCandidate, approach_axis
from mjassist.grasping.select import DEFAULT_MAX_CANDIDATES
from mjassist.perception.features import SurfaceFeatures, scan
from mjassist.scene.scene import Scene


@dataclass(frozen=True)
class AssistancePlan:
    """``bank`` of reach trajectories, their shared ``gains``, the candidates left out
    (``rejections``: no collision-free trajectory) and the ``clearance`` guard over the sensed
    points (None if the plan was made without them)."""

    bank: TrajectoryBank
    gains: GainTable
    rejections: tuple[Rejection, ...]
    clearance: ClearanceGuard | None = None

    def assistant(
        self, mode: Mode | str = Mode.GREEDY, *, clearance: bool = True, **options: Any
    ) -> Assistant:
        """An ``Assistant`` on this plan (options as ``Assistant``), with the plan's clearance
        guard unless ``clearance`` is False; with a ``schedule`` other than the plan's, its gains
        are solved for that schedule instead of shared."""
        schedule = options.get("schedule")
        gains = self.gains if schedule is None or schedule == self.gains.schedule else None
        guard = self.clearance if _flag("clearance", clearance) else None
        return Assistant(self.bank, mode, gains=gains, clearance=guard, **options)

    @property
    def objects(self) -> list[int]:
        """Ids of the objects with at least one planned grasp, ascending."""
        return sorted({g.object_id for g in self.bank.grasps} - {-1})

    def best_candidate_of(self, object_id: int) -> int:
        """Index in the bank of the best-ranked candidate on ``object_id`` (-1 if none)."""
        return next((k for k, g in enumerate(self.bank.grasps) if g.object_id == object_id), -1)


# Candidates on one object closer than this (m, rad) are one grasp to the user, who drives only
# the position: the keypad's directions are 45 degrees apart, so approaches closer than that
# cannot be told apart, and the system, not the user, sets the orientation.
MERGE_DISTANCE_M = 0.01
MERGE_ANGLE_RAD = np.pi / 4
# Along the better candidate's approach axis the offset may reach this far: grasps on one line at
# different depths are told apart only by where the hand stops, and a person's late release
# (0.2-0.3 s at 0.1 m/s) carries it 2-3 cm; the approach guide stops the hand at the kept one.
MERGE_DEPTH_M = 0.03


def merge_near_duplicates(
    grasps: Sequence[GraspCandidate],
    *,
    distance_m: float = MERGE_DISTANCE_M,
    angle_rad: float = MERGE_ANGLE_RAD,
    depth_m: float = MERGE_DEPTH_M,
) -> list[GraspCandidate]:
    """``grasps`` (best-ranked first) without those on the same object as a better-ranked
    candidate, within ``angle_rad`` of its orientation and, in its approach frame, within
    ``distance_m`` across its approach axis and ``depth_m`` along it (``depth_m`` >= ``distance_m``:
    every pair within ``distance_m`` merges). Near-duplicates would otherwise compete for the
    user's intent (the belief fights the hysteresis, the hand re-tilts between them)."""
    kept: list[GraspCandidate] = []
    for g in grasps:
        if not any(
            k.object_id == g.object_id
            and float(SE2.rotation_distance(k.pose, g.pose)) <= angle_rad
            and _within_line(k.pose, g.pose, distance_m, max(depth_m, distance_m))
            for k in kept
        ):
            kept.append(g)
    return kept


def _within_line(kept: FloatArray, pose: FloatArray, across_m: float, along_m: float) -> bool:
    """Whether ``pose`` lies within ``across_m`` of ``kept``'s approach line and ``along_m`` of it
    along the line (both (3,) poses)."""
    offset = SE2.translation(pose) - SE2.translation(kept)
    axis = approach_axis(SE2.angle(kept))
    along = float(offset @ axis)
    across = float(offset[0] * axis[1] - offset[1] * axis[0])
    return abs(across) <= across_m and abs(along) <= along_m


def plan_assistance(
    scene: Scene,
    grasps: Sequence[GraspCandidate],
    *,
    merge: bool = True,
    schedule: CostSchedule = PAPER_SCHEDULE,
    start_pose: np.ndarray | None = None,
    start_aperture_m: float | None = None,
    speed_m_s: float = REACH_SPEED_M_S,
    dt_s: float = CONTROL_DT_S,
    obstacles_xz: FloatArray | None = None,
) -> AssistancePlan:
    """Trajectories from the gripper's pose (default: the scene's settled state) to every grasp
    (near-duplicates merged into the best-ranked, ``merge_near_duplicates``, unless ``merge`` is
    False) and the gains for ``schedule`` (the paper's by default), for the longest of them; with
    ``obstacles_xz`` (n, 2), the sensed surface points, the clearance guard over them."""
    bank, rejections = plan_trajectories(
        scene,
        merge_near_duplicates(grasps) if merge else grasps,
        start_pose=start_pose,
        start_aperture_m=start_aperture_m,
        speed_m_s=speed_m_s,
        dt_s=dt_s,
    )
    gains = solve_gains(schedule, dt_s, bank.states.shape[1])
    guard = None if obstacles_xz is None else ClearanceGuard(obstacles_xz, bank.hand)
    return AssistancePlan(bank, gains, rejections, guard)


def sense_and_plan(
    scene: Scene,
    contact: ContactModel,
    *,
    seed: int,
    verify: bool = True,
    n_samples: int = DEFAULT_SAMPLES,
    max_candidates: int = DEFAULT_MAX_CANDIDATES,
    dt_s: float = CONTROL_DT_S,
) -> tuple[SurfaceFeatures, AssistancePlan]:
    """Scan ``scene``, generate grasps from ``contact`` (with ``verify``, keep only those that
    held in physics) and plan the assistance to them: what a trial and a task episode start from."""
    features = scan(scene)
    grasps = generate_grasps(
        scene, features, contact, seed=seed, n_samples=n_samples, max_candidates=max_candidates, verify=verify
    )
    usable = [g for g in grasps if not verify or (g.verification is not None and g.verification.ok)]
    return features, plan_assistance(scene, usable, dt_s=dt_s, obstacles_xz=features.points)
