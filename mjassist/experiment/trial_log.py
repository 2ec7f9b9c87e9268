"""The record of one trial, step by step: what videos, rerun recordings and metrics read.

The trial runner fills one ``TrialLog`` per trial at the control rate; nothing downstream touches
the physics again except to replay ``qpos`` for rendering.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mjassist.arrays import FloatArray, IntArray
from mjassist.assistance.plan import AssistancePlan
from mjassist.perception.features import SurfaceFeatures
from mjassist.scene.scene import Scene

EVENT_KINDS = (
    "switch",
    "engage",
    "release",
    "close",
    "contact",
    "grasp",
    "success",
    "timeout",
    "no_candidates",
    # what a person at the viewer did (the teleop session): assistance toggled, the trial given up
    # (its detail the reason: restart, next_target, new_scene, quit)
    "assist_on",
    "assist_off",
    "abandoned",
    # an arm could not follow the commanded TCP target (out of reach, a joint limit, the table),
    # and again could
    "unreachable",
    "reachable",
    # pick-and-place (``pick_place``): the carry began (detail: the intended region), the object was
    # set down (the fingers opened over the place: the close key or the assistant's close), and
    # where it came to rest
    "carry",
    "set_down",
    "placed",
    "misplaced",
)
ABANDON_REASONS = ("restart", "next_target", "new_scene", "quit")


@dataclass(frozen=True)
class Event:
    """Something that happened at ``time_s``: ``kind`` one of ``EVENT_KINDS``, with a short detail
    (a ``switch``'s is ``"<from> -> <to>"``, the candidates' indices in the bank; an
    ``abandoned``'s one of ``ABANDON_REASONS``; ``assist_on``'s the mode turned on)."""

    time_s: float
    kind: str
    detail: str = ""


@dataclass(frozen=True, eq=False)
class TrialLog:
    """One trial at the control rate (n steps, m candidates in ``plan.bank``).

    Static: the ``scene``, its sensed ``features``, the ``plan`` (trajectories and gains), the
    arbitration ``mode`` (a ``Mode`` value), the ``operator``'s name, the ``target_object`` id, the
    ``intended`` candidate's index in the bank (-1 if it is not in it) and its ``intended_pose``
    (3,). Per step: ``time_s`` (n,) s from the start; ``qpos`` (n, nq) the full physics state (for
    replay); ``tcp_pose`` (n, 3); ``aperture_m`` (n,); ``key`` (n,) the keypad digit held (5 =
    none); ``user_velocity`` (n, 2) m/s; ``command`` (n, 4) actuator targets (vx, vz, theta,
    aperture); ``selected`` (n,) candidate, -1 for none; ``weight`` (n,) assistance weight;
    ``costs`` and ``belief`` (n, m); ``object_pose`` (n, k, 3) every object's pose (x, z, theta),
    by object id (empty (n, 0, 3) in logs made before it was recorded). ``events`` in time order.
    ``timeout_s`` the reach's time limit (NaN if unknown, as in the viewer's teleop).
    ``step_mode`` (n,) the mode that acted at each step (a teleop trial toggled with the
    assistance key runs in two; empty in logs made before it was recorded: ``modes`` fills it
    with ``mode``). ``step_phase`` (n,) the phase (a ``Phase`` value: reach, grip, lift, hold,
    done; in pick-and-place then carry, release, retreat, settle) each step ended in (empty in
    older logs: ``phases`` gives "" then). A pick-and-place trial's ``place_regions`` (r, 3):
    each region's centre (x, y) on the table and half size, m, and the ``intended_region`` (-1
    none); empty in grasp trials.
    """

    scene: Scene
    features: SurfaceFeatures
    plan: AssistancePlan
    mode: str
    operator: str
    target_object: int
    intended: int
    intended_pose: FloatArray
    dt_s: float
    time_s: FloatArray
    qpos: FloatArray
    tcp_pose: FloatArray
    aperture_m: FloatArray
    key: IntArray
    user_velocity: FloatArray
    command: FloatArray
    selected: IntArray
    weight: FloatArray
    costs: FloatArray
    belief: FloatArray
    events: tuple[Event, ...]
    object_pose: FloatArray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    timeout_s: float = math.nan
    step_mode: np.ndarray = field(default_factory=lambda: np.zeros(0, "<U9"))
    step_phase: np.ndarray = field(default_factory=lambda: np.zeros(0, "<U7"))
    place_regions: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    intended_region: int = -1

    @property
    def modes(self) -> np.ndarray:
        """(n,) the mode (a ``Mode`` value) that acted at each step."""
        if len(self.step_mode) == len(self.time_s):
            return self.step_mode
        return np.full(len(self.time_s), self.mode, "<U9")

    @property
    def phases(self) -> np.ndarray:
        """(n,) the phase each step ended in ("" where the log did not record it)."""
        if len(self.step_phase) == len(self.time_s):
            return self.step_phase
        return np.full(len(self.time_s), "", "<U7")

    @property
    def abandoned(self) -> bool:
        """Whether the person gave the trial up before its verdict (an ``abandoned`` event)."""
        return bool(self.events_of("abandoned"))

    def __len__(self) -> int:
        return len(self.time_s)

    def events_of(self, kind: str) -> tuple[Event, ...]:
        return tuple(e for e in self.events if e.kind == kind)
