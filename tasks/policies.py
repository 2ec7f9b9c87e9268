"""Baseline policies for the ``planar_grasp`` tasks: uniform random actions and a scripted
policy that heads for a candidate (used by the tests and ``tools/run_task.py``)."""

from __future__ import annotations

from typing import Any

import numpy as np
from dm_control.rl import control
from dm_env import specs
from numpy.typing import NDArray

from mjassist.experiment.operators import Observation, ScriptedOperator
from mjassist.experiment.trial import LIFT_SPEED_M_S, SETTLE_GRIP_S
from mjassist.grasping.grasps import MIN_APERTURE_M, OPENING_MARGIN_M

FloatArray = NDArray[np.float64]


class RandomPolicy:
    """Uniform random actions within the action spec, from ``seed``."""

    def __init__(self, action_spec: specs.BoundedArray, seed: int | None = None) -> None:
        self.spec, self.rng = action_spec, np.random.RandomState(seed)

    def __call__(self, time_step: Any) -> FloatArray:
        return self.rng.uniform(self.spec.minimum, self.spec.maximum, size=self.spec.shape)


class ScriptedPolicy:
    """Heads for one candidate from what the observation shows: the intended grasp if there is
    one (``grasp_target``), else the best-ranked candidate; above it along its approach axis, then
    onto it (``ScriptedOperator``, continuous, 0.1 m/s). In the assisted tasks that velocity is the
    action (the assistant turns, opens and closes); in ``manual`` the policy also turns to the
    grasp, opens, closes where the operator stops and lifts after ``SETTLE_GRIP_S``."""

    def __init__(self, env: control.Environment) -> None:
        self.spec, self.dt = env.action_spec(), env.control_timestep()
        self.manual = self.spec.shape == (4,)
        self.operator = ScriptedOperator(continuous=True)
        self._target = np.zeros(3)
        self._aperture, self._closed_s, self._t = 0.0, -1.0, 0.0

    def __call__(self, time_step: Any) -> FloatArray:
        obs = time_step.observation
        if time_step.first():
            k = int(np.argmax(obs["target_candidate"])) if "target_candidate" in obs else 0
            self._target = obs["candidate_poses"][k].copy()
            self._aperture = float(obs["candidate_apertures"][k]) + 2.0 * OPENING_MARGIN_M
            self.operator.reset(self._target)
            self._closed_s, self._t = -1.0, 0.0
        self._t += self.dt
        keys = self.operator.act(Observation(self._t, obs["tcp_pose"], float(obs["aperture"])))
        velocity = self.operator.velocity if self.operator.velocity is not None else keys.velocity
        if not self.manual:
            return np.clip(velocity, self.spec.minimum, self.spec.maximum)
        if keys.close and self._closed_s < 0.0:
            self._closed_s = 0.0
        aperture = self._aperture
        if self._closed_s >= 0.0:
            velocity = np.array([0.0, LIFT_SPEED_M_S if self._closed_s >= SETTLE_GRIP_S else 0.0])
            aperture = MIN_APERTURE_M
            self._closed_s += self.dt
        action = np.array([velocity[0], velocity[1], self._target[2], aperture])
        return np.clip(action, self.spec.minimum, self.spec.maximum)
