"""Bad input to the public API is refused where it enters, with the library's errors: a type that
is not one raises InvalidTypeError, a bad value InvalidArgumentError (both MjassistError), each
with a one-line message naming the bad value and what is valid; the object is usable afterwards.

Built on a small synthetic trajectory bank and synthetic contacts (no scene is generated)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from mjassist.assistance.assist import Assistant, Mode
from mjassist.assistance.command import Command, UserInput
from mjassist.assistance.intent import IntentEstimator, SelectionCost
from mjassist.assistance.lqr import (
    MAX_GAIN_STEPS,
    PAPER_SCHEDULE,
    CostSchedule,
    GainTable,
    closed_form_gain,
    riccati_continuous,
    riccati_discrete,
    solve_gains,
)
from mjassist.assistance.trajectory import CONTROL_DT_S, TrajectoryBank
from mjassist.errors import InvalidArgumentError, InvalidTypeError, MjassistError, NumericalError
from mjassist.experiment.operators import (
    GoalSwitchingOperator,
    KeyInput,
    LaggyPilot,
    NoisyPilot,
    Observation,
    ParticipantParams,
    ScriptedOperator,
    SimulatedParticipant,
    best_key,
)
from mjassist.geometry import se2
from mjassist.grasping.contact_model import ContactModel, LinkContacts
from mjassist.grasping.demo import Demonstration, load_demo, record_pinch
from mjassist.grasping.grasps import GraspCandidate, Method
from mjassist.grasping.kde import MAX_SAMPLES, PoseKDE, curvature_bandwidth
from mjassist.grasping.query import QueryDensity
from mjassist.hands.hand import shipped_hand
from mjassist.perception.features import SurfaceFeatures

START = np.array([0.0, 0.3, 0.0])
GOALS = np.array([[-0.15, 0.05, 0.3], [0.0, 0.04, 0.0], [0.15, 0.06, -0.4]])


def synthetic_bank(n_waypoints: int = 40) -> TrajectoryBank:
    """Three straight reaches from START to GOALS, of n, n - 5 and n - 10 waypoints (padded)."""
    m, t = len(GOALS), n_waypoints
    lengths = np.array([t, t - 5, t - 10])
    states = np.empty((m, t, 3))
    for k, n in enumerate(lengths):
        s = np.minimum(np.arange(t) / (n - 1), 1.0)[:, None]
        states[k] = START + s * (GOALS[k] - START)
    velocities = np.zeros((m, t, 2))
    velocities[:, :-1] = np.diff(states[..., :2], axis=1) / CONTROL_DT_S
    grasps = tuple(
        GraspCandidate(g, 0.05, np.zeros((2, 2)), 0.0, Method.KDE, object_id=k) for k, g in enumerate(GOALS)
    )
    return TrajectoryBank(
        states=states,
        velocities=velocities,
        apertures=np.full((m, t), 0.06),
        lengths=lengths,
        dt_s=CONTROL_DT_S,
        candidate_index=np.arange(m),
        grasps=grasps,
    )


def synthetic_link(n: int = 12, seed: int = 0) -> LinkContacts:
    """n contacts with links just outside the fingertip radius of flat features."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.0, 0.009, n)
    z = np.column_stack([0.008 + d, rng.uniform(-1e-4, 1e-4, n), np.full(n, np.pi)])
    w = np.exp(-1e4 * d**2)
    return LinkContacts(z, rng.normal(0.0, 1.0, n), w / w.sum(), d)


def synthetic_features(n: int = 50) -> SurfaceFeatures:
    """n features on the top face of a box: points along x, normals up."""
    x = np.linspace(-0.03, 0.03, n)
    return SurfaceFeatures(
        np.column_stack([x, np.full(n, 0.07)]),
        np.full(n, np.pi / 2),
        np.zeros(n),
        np.zeros(n, np.int64),
        np.zeros(n, np.int64),
    )


BANK = synthetic_bank()
LINK = synthetic_link()
FEATURES = synthetic_features()
CENTRES = np.array([[0.01, -0.004, 0.3], [-0.006, 0.008, 2.9], [0.002, 0.0, -3.0]])
WEIGHTS = np.array([0.5, 0.2, 0.3])
CURV = np.array([20.0, -5.0, 33.0])
PARAMS = ParticipantParams(0.25, 0.18, 0.001, 0.04, 0.05, 0.003, 0.07)
POSE = BANK.states[1, 3].copy()
OBS = Observation(0.0, START.copy(), 0.1)


def check_refused(call: Callable[[], object], error: type[MjassistError], match: str) -> str:
    """``call`` raises ``error`` (a library error) with a one-line message matching ``match``."""
    with pytest.raises(error, match=match) as info:
        call()
    message = str(info.value)
    assert isinstance(info.value, MjassistError)
    assert "\n" not in message and len(message) < 400, message
    return message


def _assistant(**kw: object) -> Assistant:
    return Assistant(BANK, "greedy", **kw)  # type: ignore[arg-type]


def _kde(**kw: object) -> PoseKDE:
    return PoseKDE(**({"centres": CENTRES, "weights": WEIGHTS} | kw))  # type: ignore[arg-type]


T, A = InvalidTypeError, InvalidArgumentError
CASES = [
    # Assistant: constructor options
    ("assistant-bank", lambda: Assistant(None, "greedy"), T, "bank must be a TrajectoryBank"),  # type: ignore[arg-type]
    ("assistant-mode-list", lambda: Assistant(BANK, ["bayes"]), A, "choose one of"),  # type: ignore[arg-type]
    ("assistant-pull-str", lambda: _assistant(pull="strong"), T, "pull must be a real number"),
    ("assistant-pull-nan", lambda: _assistant(pull=math.nan), A, r"pull must be in \[0.0, 100"),
    ("assistant-pull-huge", lambda: _assistant(pull=1e300), A, r"pull must be in \[0.0, 100"),
    ("assistant-pull-bool", lambda: _assistant(pull=True), T, "pull must be a real number"),
    ("assistant-pull-array", lambda: _assistant(pull=np.ones(2)), T, "pull must be a real number"),
    ("assistant-basin-0", lambda: _assistant(basin_m=0.0), A, "basin_m must be finite and > 0"),
    ("assistant-basin-none", lambda: _assistant(basin_m=None), T, "basin_m must be a real number"),
    ("assistant-settle-inf", lambda: _assistant(settle_s=math.inf), A, "settle_s must be finite"),
    (
        "assistant-margin-neg",
        lambda: _assistant(blend_margin=-0.1),
        A,
        "blend_margin must be finite and >= 0",
    ),
    ("assistant-option-typo", lambda: _assistant(betta=3.0), T, r"unknown Assistant option.*'betta'"),
    ("assistant-beta-str", lambda: _assistant(beta="x"), T, "beta must be a real number"),
    ("assistant-cap-2", lambda: _assistant(cap=2.0), A, r"cap must be in \[0.0, 1.0\]"),
    ("assistant-cost-type", lambda: _assistant(cost="corrected"), T, "cost must be a SelectionCost"),
    ("assistant-gains-type", lambda: _assistant(gains=[1.0, 1.2]), T, "gains must be a GainTable"),
    (
        "assistant-gains-dt",
        lambda: _assistant(gains=solve_gains(PAPER_SCHEDULE, 0.01, 40)),
        A,
        "control step",
    ),
    ("assistant-schedule-type", lambda: _assistant(schedule="paper"), T, "schedule must be a CostSchedule"),
    # Assistant: reset and step
    ("reset-aperture-nan", lambda: _assistant().reset(POSE, math.nan), A, "aperture_m must be finite"),
    ("reset-aperture-str", lambda: _assistant().reset(POSE, "wide"), T, "aperture_m must be a real number"),
    ("reset-pose-str", lambda: _assistant().reset("home", 0.1), T, r"pose must be 3 finite numbers"),
    ("reset-pose-strs", lambda: _assistant().reset(["0", "0.3", "0"], 0.1), T, "pose must be 3 finite"),
    ("reset-pose-ragged", lambda: _assistant().reset([0.0, [0.3], 0.0], 0.1), T, "pose must be 3 finite"),
    ("reset-pose-short", lambda: _assistant().reset([0.0, 0.3], 0.1), A, r"pose must be .*shape \(2,\)"),
    ("reset-pose-huge", lambda: _assistant().reset([1e300, 0.3, 0.0], 0.1), A, r"\|x\|, \|z\| <= 1000 m"),
    ("step-pose-none", lambda: _assistant().step(None, np.zeros(2)), T, "pose must be 3 finite numbers"),
    ("step-pose-complex", lambda: _assistant().step(POSE + 1j, np.zeros(2)), T, "pose must be 3 finite"),
    (
        "step-pose-nan",
        lambda: _assistant().step([0.0, math.nan, 0.0], np.zeros(2)),
        A,
        "pose must be 3 finite",
    ),
    ("step-user-str", lambda: _assistant().step(POSE, "up"), T, "user velocity must be 2 finite numbers"),
    ("step-user-inf", lambda: _assistant().step(POSE, [math.inf, 0.0]), A, "user velocity must be 2 finite"),
    ("step-user-huge", lambda: _assistant().step(POSE, [1e300, 0.0]), A, r"within \+-1000"),
    ("step-user-nested", lambda: _assistant().step(POSE, [[0.1, 0.0]]), A, "user velocity must be 2 finite"),
    # UserInput and Command
    ("userinput-rotate-str", lambda: UserInput(np.zeros(2), "ccw"), T, "rotate_rad_s must be a real number"),  # type: ignore[arg-type]
    ("userinput-rotate-nan", lambda: UserInput(np.zeros(2), math.nan), A, "rotate_rad_s must be finite"),
    ("userinput-close-str", lambda: UserInput(np.zeros(2), close="yes"), T, "close must be a bool"),  # type: ignore[arg-type]
    ("userinput-open-array", lambda: UserInput(np.zeros(2), open=np.ones(3)), T, "open must be a bool"),  # type: ignore[arg-type]
    ("userinput-velocity", lambda: UserInput(np.zeros(3)), A, "user velocity must be 2 finite numbers"),
    ("command-velocity", lambda: Command(np.array([math.nan, 0.0]), 0.0, 0.05, False), A, "velocity must be"),
    ("command-theta", lambda: Command(np.zeros(2), math.inf, 0.05, False), A, "theta_rad must be finite"),
    ("command-aperture", lambda: Command(np.zeros(2), 0.0, None, False), T, "aperture_m must be a real"),  # type: ignore[arg-type]
    ("command-closing", lambda: Command(np.zeros(2), 0.0, 0.05, "no"), T, "closing must be a bool"),  # type: ignore[arg-type]
    # IntentEstimator and SelectionCost
    ("intent-bank", lambda: IntentEstimator("bank"), T, "bank must be a TrajectoryBank"),  # type: ignore[arg-type]
    ("intent-mode", lambda: IntentEstimator(BANK, "psychic"), A, "choose one of"),
    ("intent-beta-neg", lambda: IntentEstimator(BANK, "bayes", beta=-1.0), A, "beta must be finite and >= 0"),
    ("intent-beta-inf", lambda: IntentEstimator(BANK, "bayes", beta=math.inf), A, "beta must be finite"),
    (
        "intent-hyst-none",
        lambda: IntentEstimator(BANK, "bayes", hysteresis=None),
        T,
        "hysteresis must be a real",
    ),  # type: ignore[arg-type]
    ("intent-cost", lambda: IntentEstimator(BANK, cost={"q_pos": 1.0}), T, "cost must be a SelectionCost"),  # type: ignore[arg-type]
    (
        "intent-update-pose",
        lambda: IntentEstimator(BANK).update("x", np.zeros(2)),
        T,
        "pose must be 3 finite",
    ),
    ("intent-update-vel", lambda: IntentEstimator(BANK).update(POSE, [0.0]), A, "user velocity must be 2"),
    (
        "intent-reset-pose",
        lambda: IntentEstimator(BANK).reset([math.nan, 0.0, 0.0]),
        A,
        "pose must be 3 finite",
    ),
    ("intent-select-float", lambda: IntentEstimator(BANK).select(1.5), T, "candidate must be an int index"),  # type: ignore[arg-type]
    (
        "intent-select-range",
        lambda: IntentEstimator(BANK).select(7),
        A,
        "candidate 7 is not in the bank of 3",
    ),
    ("cost-q-nan", lambda: SelectionCost(q_pos=math.nan), A, r"q_pos must be in \[0.0, 1000000.0\]"),
    ("cost-r-neg", lambda: SelectionCost(r_vel=-1.0), A, "r_vel must be in"),
    ("cost-theta-huge", lambda: SelectionCost(theta_weight=1e300), A, "theta_weight must be in"),
    ("cost-theta-str", lambda: SelectionCost(theta_weight="1"), T, "theta_weight must be a real number"),  # type: ignore[arg-type]
    ("cost-discount", lambda: SelectionCost(discount="yes"), T, "discount must be a bool"),  # type: ignore[arg-type]
    ("cost-decay-inf", lambda: SelectionCost(decay_per_s=math.inf), A, "decay_per_s must be finite"),
    # LQR
    ("schedule-str", lambda: CostSchedule(q_pos="1"), T, "q_pos must be a real number"),  # type: ignore[arg-type]
    ("schedule-bool", lambda: CostSchedule(r_vel=True), T, "r_vel must be a real number"),
    ("schedule-terminal", lambda: CostSchedule(terminal_pos=-1.0), A, "terminal_pos must be finite and >= 0"),
    ("schedule-terminal-str", lambda: CostSchedule(terminal_pos="0"), T, "terminal_pos must be a real"),  # type: ignore[arg-type]
    ("gains-schedule", lambda: solve_gains("paper", 0.04, 10), T, "schedule must be a CostSchedule"),  # type: ignore[arg-type]
    ("gains-dt-str", lambda: solve_gains(PAPER_SCHEDULE, "0.04", 10), T, "dt_s must be a real number"),  # type: ignore[arg-type]
    ("gains-dt-neg", lambda: solve_gains(PAPER_SCHEDULE, -0.04, 10), A, r"dt_s must be in \(0, 1\] s"),
    ("gains-steps-float", lambda: solve_gains(PAPER_SCHEDULE, 0.04, 10.5), T, "n_steps must be an int"),  # type: ignore[arg-type]
    ("gains-steps-str", lambda: solve_gains(PAPER_SCHEDULE, 0.04, "10"), T, "n_steps must be an int"),  # type: ignore[arg-type]
    ("gains-steps-neg", lambda: solve_gains(PAPER_SCHEDULE, 0.04, -3), A, "n_steps must be in"),
    ("gains-steps-huge", lambda: solve_gains(PAPER_SCHEDULE, 0.04, 10**12), A, f"at most|{MAX_GAIN_STEPS}"),
    ("discrete-steps-0", lambda: riccati_discrete(PAPER_SCHEDULE, 0.04, 0), A, r"n_steps must be in \[1, "),
    (
        "table-k",
        lambda: GainTable(np.array([1.0, math.nan]), 0.04, PAPER_SCHEDULE),
        A,
        "k_pos must be finite",
    ),
    ("table-empty", lambda: GainTable(np.zeros(0), 0.04, PAPER_SCHEDULE), A, r"k_pos must have shape \(N,\)"),
    ("table-schedule", lambda: GainTable(np.ones(3), 0.04, None), T, "schedule must be a CostSchedule"),  # type: ignore[arg-type]
    ("closed-form-tau", lambda: closed_form_gain(PAPER_SCHEDULE, "1 s"), T, "tau_s must be real"),
    (
        "closed-form-neg",
        lambda: closed_form_gain(PAPER_SCHEDULE, [-1.0]),
        A,
        r"tau_s must be times to go >= 0",
    ),
    (
        "continuous-empty",
        lambda: riccati_continuous(PAPER_SCHEDULE, []),
        A,
        "tau_s must be finite, increasing",
    ),
    (
        "continuous-inf",
        lambda: riccati_continuous(PAPER_SCHEDULE, [0.0, math.inf]),
        A,
        "tau_s must be finite",
    ),
    # PoseKDE and QueryDensity
    ("kde-sigma-p-tiny", lambda: _kde(sigma_p_m=5e-324), A, "sigma_p_m must be at least 1e-06 m"),
    ("kde-sigma-r-tiny", lambda: _kde(curvature=CURV, sigma_r=1e-200), A, "sigma_r must be at least 1e-06"),
    ("kde-sigma-r-huge", lambda: _kde(curvature=CURV, sigma_r=1e200), A, r"sigma_r must be in \(0.0, 1"),
    ("kde-sigma-r-int-huge", lambda: _kde(curvature=CURV, sigma_r=10**400), A, "sigma_r must be in"),
    ("kde-sigma-theta-bool", lambda: _kde(sigma_theta_rad=True), T, "sigma_theta_rad must be a real number"),
    (
        "kde-centres-ragged",
        lambda: _kde(centres=[[0.0, 0.0, 0.0], [1.0]]),
        T,
        "centres must be a float array",
    ),
    ("kde-centres-str", lambda: _kde(centres=[["0", "0", "0"]] * 3), T, "centres must be a float array"),
    ("kde-centres-huge", lambda: _kde(centres=CENTRES + np.array([1e200, 0.0, 0.0])), A, r"within \+-1000 m"),
    ("kde-curvature-huge", lambda: _kde(curvature=CURV * 1e300, sigma_r=1.0), A, r"within \+-1e\+06 1/m"),
    ("kde-weights-inf-sum", lambda: _kde(weights=[1e308, 1e308, 1e308]), A, "finite one"),
    ("kde-weights-bool", lambda: _kde(weights=[True, False, True]), T, "weights must be a float array"),
    ("kde-from-data-typo", lambda: PoseKDE.from_data(CENTRES, WEIGHTS, sigma_pm=0.01), T, "unknown PoseKDE"),
    ("kde-sample-huge", lambda: _kde().sample(np.random.default_rng(0), 10**12), A, "n must be at most"),
    ("kde-query-huge", lambda: _kde().log_density([[1e200, 0.0, 0.0]]), A, r"positions must be within"),
    ("kde-query-method", lambda: _kde().log_density(CENTRES, method=["dense"]), A, "method must be"),  # type: ignore[arg-type]
    ("bandwidth-huge", lambda: curvature_bandwidth([1e300, -1e300]), A, "curvature must be within"),
    ("bandwidth-str", lambda: curvature_bandwidth(["flat"]), T, "curvature must be a float array"),
    ("query-link", lambda: QueryDensity.build(None, FEATURES, np.random.default_rng(0)), T, "LinkContacts"),  # type: ignore[arg-type]
    ("query-features", lambda: QueryDensity.build(LINK, [], np.random.default_rng(0)), T, "SurfaceFeatures"),  # type: ignore[arg-type]
    ("query-rng", lambda: QueryDensity.build(LINK, FEATURES, 0), T, "numpy Generator"),  # type: ignore[arg-type]
    (
        "query-kernels-float",
        lambda: QueryDensity.build(LINK, FEATURES, np.random.default_rng(0), n_kernels=10.5),
        T,
        "n_kernels must be an int",
    ),
    (
        "query-sigma-r-nan",
        lambda: QueryDensity.build(LINK, FEATURES, np.random.default_rng(0), sigma_r=math.nan),
        A,
        "sigma_r must be in",
    ),
    (
        "query-sigma-p-tiny",
        lambda: QueryDensity.build(LINK, FEATURES, np.random.default_rng(0), sigma_p_m=1e-300),
        A,
        "sigma_p_m must be at least",
    ),
    ("query-direct", lambda: QueryDensity(_kde(), 20.0, math.nan), A, "mean_match must be a finite number"),
    # Contact model and demonstration constructors
    (
        "link-list-of-str",
        lambda: LinkContacts([["a"] * 3] * 3, [0] * 3, [1 / 3] * 3, [0] * 3),
        T,
        "real numbers",
    ),
    ("link-nan", lambda: LinkContacts(np.zeros((3, 3)), [math.nan] * 3, [1 / 3] * 3, [0] * 3), A, "finite"),
    (
        "link-distance",
        lambda: LinkContacts(np.zeros((3, 3)), [0] * 3, [1 / 3] * 3, [-1] * 3),
        A,
        "distance_m",
    ),
    (
        "model-cutoff",
        lambda: ContactModel((LINK, LINK), -0.01, 1e4, "pinch"),
        A,
        r"cutoff_m must be in \[0.002",
    ),
    ("model-links", lambda: ContactModel((LINK,), 0.01, 1e4, "pinch"), T, "a \\(left, right\\) pair"),  # type: ignore[arg-type]
    ("model-name", lambda: ContactModel((LINK, LINK), 0.01, 1e4, 7), T, "demo_name must be a str"),  # type: ignore[arg-type]
    ("model-far-link", lambda: ContactModel((LINK, LINK), 0.002, 1e4, "pinch"), A, "beyond the cut-off"),
    (
        "from-demo-cutoff",
        lambda: ContactModel.from_demo("pinch", cutoff_m="1cm"),
        T,
        "cutoff_m must be a real",
    ),  # type: ignore[arg-type]
    (
        "from-demo-lambda",
        lambda: ContactModel.from_demo("pinch", lambda_per_m2="x"),
        T,
        "lambda_per_m2 must be",
    ),  # type: ignore[arg-type]
    (
        "from-demo-features",
        lambda: ContactModel.from_demo("pinch", features=3),
        T,
        "features must be Surface",
    ),  # type: ignore[arg-type]
    ("record-size", lambda: record_pinch(box_half_size_m=(0.5, 0.02)), A, r"box half width must be in"),
    ("record-size-str", lambda: record_pinch(box_half_size_m="big"), T, "box_half_size_m must be"),  # type: ignore[arg-type]
    ("record-height", lambda: record_pinch(grasp_height=math.nan), A, "grasp_height must be in"),
    # se2
    ("se2-compose-str", lambda: se2.compose("origin", [0.0, 0.0, 0.0]), T, "T_a_b must be an array of real"),
    ("se2-compose-shape", lambda: se2.compose(np.zeros((4, 3)), np.zeros((5, 3))), A, "must broadcast"),
    ("se2-inverse-shape", lambda: se2.inverse(np.zeros(2)), A, r"T_a_b must have shape \(\.\.\., 3\)"),
    ("se2-points-shape", lambda: se2.transform_points(np.zeros(3), np.zeros(3)), A, r"p_b must have shape"),
    ("se2-points-bcast", lambda: se2.transform_points(np.zeros((4, 3)), np.zeros((5, 2))), A, "broadcast"),
    ("se2-wrap-str", lambda: se2.wrap_angle("pi"), T, "theta_rad must be an array of real numbers"),
    ("se2-rotation-complex", lambda: se2.rotation(1j), T, "theta_rad must be an array of real numbers"),
    ("se2-identity-shape", lambda: se2.identity((-1,)), T, "shape must be a tuple of non-negative ints"),
    ("se2-identity-int", lambda: se2.identity(3), T, "shape must be a tuple"),  # type: ignore[arg-type]
    # Operators
    ("key-0", lambda: KeyInput(0), A, r"key must be a keypad digit in \[1, 2, 3, 4, 6, 7, 8, 9, 5\]"),
    ("key-str", lambda: KeyInput("8"), A, "key must be a keypad digit"),  # type: ignore[arg-type]
    ("key-bool", lambda: KeyInput(True), A, "key must be a keypad digit"),
    ("key-turn", lambda: KeyInput(8, turn=2), A, r"turn must be -1, 0 or \+1"),
    ("key-close", lambda: KeyInput(8, close=1), T, "close must be a bool"),  # type: ignore[arg-type]
    ("observation-pose", lambda: Observation(0.0, [0.0, 0.3], 0.1), A, "tcp_pose must be 3 finite"),
    ("observation-time", lambda: Observation(math.nan, START, 0.1), A, "time_s must be finite"),
    ("observation-aperture", lambda: Observation(0.0, START, "open"), T, "aperture_m must be a real"),  # type: ignore[arg-type]
    (
        "params-noise",
        lambda: ParticipantParams(0.25, 0.18, -0.001, 0.04, 0.05, 0.003, 0.07),
        A,
        "noise_base_m",
    ),
    (
        "params-slip",
        lambda: ParticipantParams(0.25, 0.18, 0.001, 0.04, 1.5, 0.003, 0.07),
        A,
        r"slip_p must be",
    ),
    (
        "params-dwell",
        lambda: ParticipantParams(0.25, 0.0, 0.001, 0.04, 0.05, 0.003, 0.07),
        A,
        r"dwell_s must be",
    ),
    ("params-str", lambda: ParticipantParams("fast", 0.18, 0.001, 0.04, 0.05, 0.003, 0.07), T, "reaction_s"),  # type: ignore[arg-type]
    ("params-draw", lambda: ParticipantParams.draw(0), T, "rng must be a numpy Generator"),  # type: ignore[arg-type]
    ("participant-params", lambda: SimulatedParticipant(None, 0), T, "params must be ParticipantParams"),  # type: ignore[arg-type]
    ("participant-seed-neg", lambda: SimulatedParticipant(PARAMS, -1), A, "rng must be a numpy Generator"),
    ("participant-seed-str", lambda: SimulatedParticipant(PARAMS, "seed"), T, "or a seed"),  # type: ignore[arg-type]
    ("participant-manual", lambda: SimulatedParticipant(PARAMS, 0, manual="no"), T, "manual must be a bool"),  # type: ignore[arg-type]
    ("participant-act", lambda: SimulatedParticipant(PARAMS, 0).act(START), T, "act takes an Observation"),  # type: ignore[arg-type]
    (
        "participant-reset",
        lambda: SimulatedParticipant(PARAMS, 0).reset("goal"),
        T,
        "target must be 3 finite",
    ),
    ("scripted-stop", lambda: ScriptedOperator(stop_m=-1.0), A, r"stop_m must be in \(0.0, 1.0\] m"),
    ("scripted-continuous", lambda: ScriptedOperator(continuous="yes"), T, "continuous must be a bool"),  # type: ignore[arg-type]
    ("scripted-reset", lambda: ScriptedOperator().reset([0.0, math.inf, 0.0]), A, "target must be 3 finite"),
    ("noisy-p-str", lambda: NoisyPilot(ScriptedOperator(), 0, p="0.1"), T, "p \\(a probability\\)"),  # type: ignore[arg-type]
    (
        "noisy-p-2",
        lambda: NoisyPilot(ScriptedOperator(), 0, p=2.0),
        A,
        r"p \(a probability\) must be in \[0.0, 1.0\]",
    ),
    ("noisy-base", lambda: NoisyPilot("pilot", 0), T, "base must be an Operator"),  # type: ignore[arg-type]
    ("laggy-p-nan", lambda: LaggyPilot(ScriptedOperator(), 0, p=math.nan), A, "p \\(a probability\\)"),
    ("laggy-rng", lambda: LaggyPilot(ScriptedOperator(), None), T, "rng must be"),  # type: ignore[arg-type]
    ("switching-second", lambda: GoalSwitchingOperator(ScriptedOperator(), "b", 1.0), T, "second must be 3"),  # type: ignore[arg-type]
    ("switching-at", lambda: GoalSwitchingOperator(ScriptedOperator(), GOALS[0], -1.0), A, "switch_at_s"),
    ("best-key-nan", lambda: best_key(np.array([math.nan, 1.0])), A, "delta must be 2 finite numbers"),
]


@pytest.mark.parametrize(("call", "error", "match"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_raises_a_library_error_naming_it(
    call: Callable[[], object], error: type[MjassistError], match: str
) -> None:
    check_refused(call, error, match)


def test_reset_with_a_nan_aperture_is_refused_and_manual_mode_stays_finite() -> None:
    """The issue's case: reset(aperture_m=nan) was accepted and manual mode then commanded NaN."""
    assistant = Assistant(BANK, "manual")
    check_refused(lambda: assistant.reset(POSE, math.nan), InvalidArgumentError, "aperture_m")
    command, _ = assistant.step(POSE, np.zeros(2))
    assert np.all(np.isfinite(command.ctrl))
    assistant.reset(POSE, 5.0)  # finite but out of range: clipped to the actuator's range, as before
    command, _ = assistant.step(POSE, np.zeros(2))
    assert command.aperture_m <= 0.12


@pytest.mark.parametrize("mode", list(Mode))
def test_a_refused_step_leaves_the_assistant_usable(mode: Mode) -> None:
    assistant = Assistant(BANK, mode)
    assistant.reset(START, 0.1)
    reference = Assistant(BANK, mode)
    reference.reset(START, 0.1)
    pose = START.copy()
    for i, bad in enumerate([("x", np.zeros(2)), (START, [math.nan, 0.0]), ([1e9, 0.0, 0.0], np.zeros(2))]):
        with pytest.raises(MjassistError):
            assistant.step(*bad)  # type: ignore[arg-type]
        # The refused call changed nothing: the next valid step matches an untouched assistant's.
        u = BANK.velocities[1, i]
        got, got_info = assistant.step(pose, u)
        want, want_info = reference.step(pose, u)
        np.testing.assert_array_equal(got.ctrl, want.ctrl)
        assert got_info.selected == want_info.selected and got_info.events == want_info.events
        assert np.all(np.isfinite(got.ctrl))
        pose = np.array([*(pose[:2] + got.velocity * BANK.dt_s), got.theta_rad])


def test_valid_inputs_in_other_forms_are_still_accepted() -> None:
    """Lists, ints and numpy scalars where floats are documented work as before."""
    assistant = Assistant(BANK, "bayes", pull=1, basin_m=np.float64(0.03), beta=400)
    assistant.reset([0, 0.3, 0], 1)
    command, info = assistant.step(
        [0.0, 0.3, 0.0], UserInput([0.0, -0.1], rotate_rad_s=0, close=np.bool_(False))
    )
    assert np.all(np.isfinite(command.ctrl)) and info.mode is Mode.BAYES
    assert solve_gains(PAPER_SCHEDULE, 0.04, np.int64(20)).k_pos.shape == (20,)
    assert len(solve_gains(PAPER_SCHEDULE, 0.04, 0)) == 2  # an empty bank's table (T = 1 or 0)
    assert KeyInput(np.int64(8), np.int64(-1)).key == 8
    assert se2.compose([0, 0, 0], [[1, 2, 0]]).shape == (1, 3)
    kde = PoseKDE(CENTRES.tolist(), [1, 2, 3], sigma_p_m=np.float32(0.004))
    assert np.isfinite(kde.log_density(CENTRES)).all()
    assert kde.sample(np.random.default_rng(0), MAX_SAMPLES // 1000).poses.shape == (1000, 3)


def test_degenerate_kde_bandwidths_that_used_to_fail_later_are_refused_up_front() -> None:
    """A subnormal sigma_p_m passed the old (0, 1] check and raised ZeroDivisionError on first use."""
    check_refused(lambda: PoseKDE(CENTRES, WEIGHTS, sigma_p_m=1e-170), InvalidArgumentError, "sigma_p_m")
    narrow = PoseKDE(CENTRES, WEIGHTS, sigma_p_m=1e-6)  # the narrowest accepted: finite numbers
    assert np.all(np.isfinite(narrow.log_density(CENTRES)))


def test_a_huge_pose_or_velocity_cannot_snap_the_bayes_belief() -> None:
    """A finite but absurd input (a pose of 1e200 m, a velocity of 1e300 m/s) made every cost inf,
    their differences NaN, and the belief snap to candidate 0 at the cap: refused now, and the
    largest accepted pose and velocity give finite costs and belief."""
    assistant = Assistant(BANK, "bayes")
    assistant.reset(START, 0.1)
    check_refused(lambda: assistant.step([1e200, 0.0, 0.0], np.zeros(2)), InvalidArgumentError, "pose")
    check_refused(lambda: assistant.step(START, [1e300, 0.0]), InvalidArgumentError, "user velocity")
    command, info = assistant.step([1000.0, -1000.0, 0.0], [1000.0, 1000.0])
    assert np.all(np.isfinite(command.ctrl)) and np.all(np.isfinite(info.belief))
    assert np.all(np.isfinite(info.costs))


def test_numerical_failure_in_a_step_is_reported_not_passed_on(monkeypatch: pytest.MonkeyPatch) -> None:
    assistant = Assistant(BANK, "greedy")
    assistant.reset(POSE, 0.1)
    monkeypatch.setattr(assistant, "_theta", math.nan)
    with pytest.raises(NumericalError, match="non-finite command"):
        assistant._command(np.zeros(2))


def test_demonstration_constructor_checks_its_values() -> None:
    demo = load_demo("pinch")
    fields = {k: getattr(demo, k) for k in demo.__dataclass_fields__}
    for change, error, match in [
        ({"aperture_m": -0.05}, InvalidArgumentError, r"aperture_m must be in \[0.018, 0.12\] m"),
        ({"aperture_m": math.nan}, InvalidArgumentError, "aperture_m must be in"),
        ({"box_half_size_m": np.array([-0.02, 0.03])}, InvalidArgumentError, "box_half_size_m must be in"),
        ({"box_pose": np.array([5.0, 0.03, 0.0])}, InvalidArgumentError, "box_pose x must be within"),
        ({"tcp_pose": np.array([0.0, 0.5, 0.0])}, InvalidArgumentError, "midway between the links"),
        ({"link_poses": np.zeros((2, 3))}, InvalidArgumentError, "link_poses must be box_pose o"),
        ({"link_poses": np.full((2, 3), np.nan)}, InvalidArgumentError, "link_poses must be finite"),
        ({"link_poses": "left, right"}, InvalidTypeError, "link_poses must be an array of real numbers"),
        ({"lift_m": -0.01}, InvalidArgumentError, "lift_m must be in"),
        ({"name": ""}, InvalidArgumentError, "name must be a non-empty str"),
        ({"name": 7}, InvalidTypeError, "name must be a non-empty str; got 7"),
    ]:
        check_refused(lambda change=change: Demonstration(**(fields | change)), error, match)
    assert Demonstration(**fields).aperture_m == demo.aperture_m
    assert demo.aperture_m >= shipped_hand().min_aperture_m
