"""Baseline policies for the ``planar_grasp`` tasks: uniform random actions and a scripted
policy that heads for a candidate (used by the tests and ``tools/run_task.py``)."""

from __future__ import annotations

from typing import Any

import numpy as np
from dm_control.rl import control
from dm_env import specs

from mjassist.arrays import FloatArray
from mjassist.experiment.operators import Observation, ScriptedOperator
from mjassist.experiment.phases import TASK_PHASES, Phase, PhaseMachine
from mjassist.grasping.grasps import OPENING_MARGIN_M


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
    action (the assistant turns, opens and closes; the task grips, lifts and holds). In ``manual``
    the policy also turns to the grasp and opens, and where the operator stops it closes and
    steps the tasks' own ``PhaseMachine`` (``TASK_PHASES``: grip, lift, hold) on the observed
    TCP: ``phases``."""

    def __init__(self, env: control.Environment) -> None:
        self.env, self.spec, self.dt = env, env.action_spec(), env.control_timestep()
        self.manual = self.spec.shape == (4,)
        self.operator = ScriptedOperator(continuous=True)
        self.phases = PhaseMachine(self.dt, TASK_PHASES)
        self._target = np.zeros(3)
        self._aperture, self._t = 0.0, 0.0

    def __call__(self, time_step: Any) -> FloatArray:
        obs = time_step.observation
        if time_step.first():
            k = int(np.argmax(obs["target_candidate"])) if "target_candidate" in obs else 0
            self._target = obs["candidate_poses"][k].copy()
            self._aperture = float(obs["candidate_apertures"][k]) + 2.0 * OPENING_MARGIN_M
            self.operator.reset(self._target)
            self.phases = PhaseMachine(self.dt, TASK_PHASES)
            self._t = 0.0
        self._t += self.dt
        tcp = obs["tcp_pose"]
        keys = self.operator.act(Observation(self._t, tcp, float(obs["aperture"])))
        velocity = self.operator.velocity if self.operator.velocity is not None else keys.velocity
        if not self.manual:
            return np.clip(velocity, self.spec.minimum, self.spec.maximum)
        phases, aperture = self.phases, self._aperture
        if phases.phase is Phase.REACH and keys.close:
            phases.close(tcp)
        elif phases.phase is not Phase.REACH:
            phases.advance(tcp)
        if phases.phase is not Phase.REACH:
            velocity, aperture = phases.velocity(tcp), self.env.physics.hand.min_aperture_m
        action = np.array([velocity[0], velocity[1], self._target[2], aperture])
        return np.clip(action, self.spec.minimum, self.spec.maximum)
