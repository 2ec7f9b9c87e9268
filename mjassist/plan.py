"""Everything the assistant needs for one reach, planned at once: the trajectory bank to every
candidate grasp and the LTV-LQR gain table the whole bank shares."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mjassist.assist import Assistant, Mode
from mjassist.grasps import GraspCandidate
from mjassist.lqr import PAPER_SCHEDULE, CostSchedule, GainTable, solve_gains
from mjassist.scene import Scene
from mjassist.trajectory import CONTROL_DT_S, REACH_SPEED_M_S, Rejection, TrajectoryBank, plan_trajectories


@dataclass(frozen=True)
class AssistancePlan:
    """``bank`` of reach trajectories, their shared ``gains``, and the candidates left out
    (``rejections``: no collision-free trajectory)."""

    bank: TrajectoryBank
    gains: GainTable
    rejections: tuple[Rejection, ...]

    def assistant(self, mode: Mode | str = Mode.GREEDY, **options: Any) -> Assistant:
        """An ``Assistant`` on this plan (options as ``Assistant``)."""
        return Assistant(self.bank, mode, gains=self.gains, **options)


def plan_assistance(
    scene: Scene,
    grasps: Sequence[GraspCandidate],
    *,
    schedule: CostSchedule = PAPER_SCHEDULE,
    start_pose: np.ndarray | None = None,
    start_aperture_m: float | None = None,
    speed_m_s: float = REACH_SPEED_M_S,
    dt_s: float = CONTROL_DT_S,
) -> AssistancePlan:
    """Trajectories from the gripper's pose (default: the scene's settled state) to every grasp
    and the gains for ``schedule`` (the paper's by default), for the longest of them."""
    bank, rejections = plan_trajectories(
        scene,
        grasps,
        start_pose=start_pose,
        start_aperture_m=start_aperture_m,
        speed_m_s=speed_m_s,
        dt_s=dt_s,
    )
    gains = solve_gains(schedule, dt_s, bank.states.shape[1])
    return AssistancePlan(bank, gains, rejections)
