"""Property-based fuzzing of the public constructors and step functions with hypothesis: any
generated input either works or raises an MjassistError subclass (no other exception, no crash),
what works gives finite output, and the object is usable afterwards (a valid step after a refused
one gives finite output).

Deterministic (``derandomize``, no example database) and bounded: small synthetic fixtures and
at most a few hundred examples per property, about half a minute in all on one core."""

from __future__ import annotations

import io
import math
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from test_api_validation import BANK, FEATURES, LINK, START, synthetic_link

from mjassist.assistance.assist import Assistant, Mode
from mjassist.assistance.command import Command, UserInput
from mjassist.assistance.intent import IntentEstimator, IntentMode, SelectionCost
from mjassist.assistance.lqr import (
    MAX_GAIN_STEPS,
    PAPER_SCHEDULE,
    CostSchedule,
    closed_form_gain,
    solve_gains,
)
from mjassist.assistance.trajectory import TrajectoryBank
from mjassist.errors import DataFileError, MjassistError
from mjassist.experiment.operators import (
    GoalSwitchingOperator,
    KeyInput,
    LaggyPilot,
    NoisyPilot,
    Observation,
    Operator,
    ParticipantParams,
    ScriptedOperator,
    SimulatedParticipant,
    best_key,
)
from mjassist.geometry import se2
from mjassist.grasping.contact_model import ContactModel, LinkContacts
from mjassist.grasping.demo import Demonstration, load_demo
from mjassist.grasping.kde import MAX_SAMPLES, PoseKDE, curvature_bandwidth
from mjassist.grasping.query import QueryDensity

FUZZ = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large],
)
FEW = settings(FUZZ, max_examples=60)
BANKS = st.sampled_from([BANK, BANK, BANK, TrajectoryBank.empty()])  # mostly 3 reaches, sometimes none

# ------------------------------------------------------------------------------ strategies

SPECIAL_REALS = [0.0, -0.0, 5e-324, 1e-320, 1e-170, 1e-7, 1e-6, 1.0, 1e6, 1e9, 1e200, 1e308, -1e308, 10**400]
reals = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-10.0, 10.0),
    st.integers(-(10**6), 10**6),
    st.sampled_from(SPECIAL_REALS),
    st.sampled_from([math.nan, math.inf, -math.inf]),
)
scalars = st.one_of(
    reals,
    st.booleans(),
    st.none(),
    st.text(max_size=4),
    st.binary(max_size=4),
    st.complex_numbers(max_magnitude=1e3),
    st.builds(np.float64, st.floats(allow_nan=True, allow_infinity=True)),
    st.builds(np.int64, st.integers(-(2**63), 2**63 - 1)),
    st.builds(np.bool_, st.booleans()),
)
DTYPES = [np.float64, np.float32, np.int64, np.uint8, np.bool_, np.complex128, np.dtype("<U3")]
arrays = hnp.arrays(
    dtype=st.sampled_from(DTYPES),
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4),
)
anything = st.one_of(
    scalars,
    st.lists(scalars, max_size=4),
    st.lists(st.lists(reals, max_size=3), max_size=3),
    arrays,
    st.dictionaries(st.text(max_size=2), reals, max_size=2),
)
finite = st.floats(-0.5, 0.5)
valid_pose = st.builds(lambda x, z, t: np.array([x, z, t]), finite, st.floats(0.0, 0.5), st.floats(-4.0, 4.0))
valid_velocity = st.builds(lambda x, z: np.array([x, z]), st.floats(-0.2, 0.2), st.floats(-0.2, 0.2))
pose_like = st.one_of(
    valid_pose,
    st.tuples(reals, reals, reals).map(list),
    hnp.arrays(np.float64, st.sampled_from([(3,), (2,), (4,), (1, 3), ()])),
    anything,
)
velocity_like = st.one_of(
    valid_velocity,
    st.tuples(reals, reals).map(list),
    hnp.arrays(np.float64, st.sampled_from([(2,), (3,), (1, 2), ()])),
    anything,
)
real_like = st.one_of(reals, reals, scalars, arrays)


def either_works_or_refuses(fn: Callable[[], Any]) -> tuple[bool, Any]:
    """(True, result) or (False, the MjassistError); any other exception fails the test."""
    try:
        return True, fn()
    except MjassistError as err:
        assert "\n" not in str(err), str(err)
        return False, err


def _is(value: object, token: str) -> bool:
    """Whether a drawn value is the strategy's placeholder ``token`` (arrays compare elementwise)."""
    return isinstance(value, str) and value == token


def finite_command(command: Command) -> None:
    assert isinstance(command, Command)
    assert np.all(np.isfinite(command.ctrl)), command


# ------------------------------------------------------------------------------- assistant

ASSISTANT_OPTIONS = [
    "pull",
    "basin_m",
    "theta_rate_rad_s",
    "close_tolerance_m",
    "close_precision_m",
    "settle_s",
    "close_tolerance_rad",
    "blend_margin",
    "beta",
    "cap",
    "idle_relax",
    "hysteresis",
    "cost",
    "gains",
    "schedule",
    "bogus",
]


@FUZZ
@given(
    bank=BANKS,
    mode=st.one_of(st.sampled_from([m.value for m in Mode]), anything),
    options=st.dictionaries(st.sampled_from(ASSISTANT_OPTIONS), real_like, max_size=3),
)
def test_assistant_construction(bank: TrajectoryBank, mode: object, options: dict[str, object]) -> None:
    ok, assistant = either_works_or_refuses(lambda: Assistant(bank, mode, **options))  # type: ignore[arg-type]
    if ok:
        assistant.reset(START, 0.1)
        command, info = assistant.step(START, BANK.velocities[0, 0])
        finite_command(command)
        assert np.all(np.isfinite(info.costs)) and np.all(np.isfinite(info.belief))


CALLS = st.one_of(
    st.tuples(st.just("step"), pose_like, velocity_like),
    st.tuples(
        st.just("step-input"),
        pose_like,
        st.tuples(
            velocity_like, real_like, st.one_of(st.booleans(), scalars), st.one_of(st.booleans(), scalars)
        ),
    ),
    st.tuples(st.just("reset"), pose_like, real_like),
    st.tuples(st.just("valid"), valid_pose, valid_velocity),
)


@FUZZ
@given(bank=BANKS, mode=st.sampled_from(list(Mode)), calls=st.lists(CALLS, min_size=1, max_size=8))
def test_assistant_reset_and_step(bank: TrajectoryBank, mode: Mode, calls: list[tuple]) -> None:
    assistant = Assistant(bank, mode)
    assistant.reset(START, 0.1)
    for kind, pose, arg in calls:
        if kind == "reset":
            either_works_or_refuses(lambda: assistant.reset(pose, arg))  # noqa: B023
            continue
        if kind == "step-input":
            made, user = either_works_or_refuses(lambda: UserInput(*arg))  # noqa: B023
            if not made:
                continue
        else:
            user = arg
        ok, out = either_works_or_refuses(lambda: assistant.step(pose, user))  # noqa: B023
        if ok:
            finite_command(out[0])
            assert np.all(np.isfinite(out[1].belief)) and np.all(np.isfinite(out[1].costs))
        else:
            assert kind != "valid", out
    command, _ = assistant.step(START, BANK.velocities[1, 0])  # usable afterwards
    finite_command(command)


@FUZZ
@given(
    velocity=velocity_like,
    theta=real_like,
    aperture=real_like,
    closing=st.one_of(st.booleans(), scalars),
)
def test_command_and_user_input_construction(
    velocity: object, theta: object, aperture: object, closing: object
) -> None:
    ok, command = either_works_or_refuses(lambda: Command(velocity, theta, aperture, closing))  # type: ignore[arg-type]
    if ok:
        assert np.all(np.isfinite(command.ctrl))
    ok, user = either_works_or_refuses(lambda: UserInput(velocity, theta, closing, closing))  # type: ignore[arg-type]
    if ok:
        assert np.all(np.isfinite(user.velocity)) and math.isfinite(user.rotate_rad_s)


# ---------------------------------------------------------------------------------- intent

INTENT_CALLS = st.one_of(
    st.tuples(st.just("update"), pose_like, velocity_like),
    st.tuples(st.just("reset"), pose_like, st.none()),
    st.tuples(st.just("select"), st.one_of(st.integers(-5, 8), anything), st.none()),
)


@FUZZ
@given(
    bank=BANKS,
    mode=st.one_of(st.sampled_from([m.value for m in IntentMode]), anything),
    options=st.dictionaries(
        st.sampled_from(["beta", "cap", "idle_relax", "hysteresis", "cost"]), real_like, max_size=2
    ),
    calls=st.lists(INTENT_CALLS, max_size=6),
)
def test_intent_estimator(
    bank: TrajectoryBank, mode: object, options: dict[str, object], calls: list[tuple]
) -> None:
    ok, estimator = either_works_or_refuses(lambda: IntentEstimator(bank, mode, **options))  # type: ignore[arg-type]
    if not ok:
        return
    estimator.reset(START)
    for kind, a, b in calls:
        if kind == "update":
            done, est = either_works_or_refuses(lambda: estimator.update(a, b))  # noqa: B023
            if done:
                assert np.all(np.isfinite(est.costs)) and np.all(np.isfinite(est.belief))
        elif kind == "reset":
            either_works_or_refuses(lambda: estimator.reset(a))  # noqa: B023
        else:
            either_works_or_refuses(lambda: estimator.select(a))  # noqa: B023
    est = estimator.update(START, BANK.velocities[2, 0])
    assert np.all(np.isfinite(est.costs)) and np.all(np.isfinite(est.belief))
    assert -1 <= est.selected < len(bank)


@FUZZ
@given(
    fields=st.fixed_dictionaries(
        {},
        optional={
            "q_pos": real_like,
            "r_vel": real_like,
            "theta_weight": real_like,
            "discount": st.one_of(st.booleans(), scalars),
            "decay_per_s": real_like,
        },
    )
)
def test_selection_cost(fields: dict[str, object]) -> None:
    ok, cost = either_works_or_refuses(lambda: SelectionCost(**fields))  # type: ignore[arg-type]
    if ok:
        estimator = IntentEstimator(BANK, "bayes", cost=cost)
        estimator.reset(START)
        for i in range(3):
            est = estimator.update(BANK.states[0, i], BANK.velocities[0, i])
            assert np.all(np.isfinite(est.costs)) and np.all(np.isfinite(est.belief))


# ------------------------------------------------------------------------------------- LQR

steps_like = st.one_of(
    st.integers(-5, 300), st.integers(MAX_GAIN_STEPS + 1, 10**30), st.sampled_from([10**400]), anything
)


@FUZZ
@given(
    fields=st.fixed_dictionaries(
        {},
        optional={
            "q_pos": real_like,
            "q_theta": real_like,
            "r_vel": real_like,
            "decay_per_s": real_like,
            "terminal_pos": st.one_of(st.none(), real_like),
        },
    ),
    dt=st.one_of(st.sampled_from([0.04, 0.01, 1.0]), real_like),
    n=steps_like,
    tau=st.one_of(st.lists(st.floats(0.0, 20.0), max_size=4), anything),
)
def test_cost_schedule_and_gains(fields: dict[str, object], dt: object, n: object, tau: object) -> None:
    ok, schedule = either_works_or_refuses(lambda: CostSchedule(**fields))  # type: ignore[arg-type]
    if not ok:
        schedule = PAPER_SCHEDULE
    ok, table = either_works_or_refuses(lambda: solve_gains(schedule, dt, n))  # type: ignore[arg-type]
    if ok:
        assert np.all(np.isfinite(table.k_pos)) and np.all(table.k_pos >= 0.0)
    ok, k = either_works_or_refuses(lambda: closed_form_gain(schedule, tau))  # type: ignore[arg-type]
    if ok:
        assert np.all(np.isfinite(k))
    assert len(solve_gains(PAPER_SCHEDULE, 0.04, 10)) == 10


# ------------------------------------------------------------------------------ KDE, query

CENTRES = np.array([[0.01, -0.004, 0.3], [-0.006, 0.008, 2.9], [0.002, 0.0, -3.0]])
small_arrays = hnp.arrays(
    dtype=st.sampled_from([np.float64, np.int64, np.bool_, np.complex128]),
    shape=st.sampled_from([(3, 3), (3,), (2, 3), (3, 2), (0, 3), ()]),
)
centres_like = st.one_of(
    st.just(CENTRES),
    hnp.arrays(np.float64, (3, 3), elements=st.floats(-0.1, 0.1)),
    hnp.arrays(np.float64, (3, 3)),
    small_arrays,
    anything,
)
weights_like = st.one_of(
    st.just(np.array([0.5, 0.2, 0.3])),
    hnp.arrays(np.float64, (3,), elements=st.floats(0.0, 10.0)),
    hnp.arrays(np.float64, (3,)),
    small_arrays,
    anything,
)
curvature_like = st.one_of(
    st.none(),
    st.just(np.array([20.0, -5.0, 33.0])),
    hnp.arrays(np.float64, (3,)),
    anything,
)
KDE_OPTIONS = ["sigma_p_m", "sigma_theta_rad", "sigma_r", "cutoff_sigmas"]


def _check_density(values: np.ndarray) -> None:
    assert not np.any(np.isnan(values)) and not np.any(values == np.inf), values


@FUZZ
@given(
    centres=centres_like,
    weights=weights_like,
    curvature=curvature_like,
    bandwidths=st.dictionaries(st.sampled_from(KDE_OPTIONS), st.one_of(st.none(), real_like), max_size=3),
)
def test_pose_kde_construction(centres: object, weights: object, curvature: object, bandwidths: dict) -> None:
    ok, kde = either_works_or_refuses(lambda: PoseKDE(centres, weights, curvature, **bandwidths))  # type: ignore[arg-type]
    if ok:
        r = None if kde.curvature is None else kde.curvature
        _check_density(kde.log_density(kde.centres, r, method="dense"))
        _check_density(kde.log_density(kde.centres, r, method="cutoff"))
        samples = kde.sample(np.random.default_rng(0), 5)
        assert np.all(np.isfinite(samples.poses))
    ok, kde = either_works_or_refuses(lambda: PoseKDE.from_data(centres, weights, curvature, **bandwidths))
    if ok:
        _check_density(kde.log_density(kde.centres, kde.curvature))


FIXED_KDE = PoseKDE(CENTRES, [0.5, 0.2, 0.3], [20.0, -5.0, 33.0], sigma_r=4.0)
queries = st.one_of(
    hnp.arrays(np.float64, st.tuples(st.integers(0, 4), st.just(3)), elements=st.floats(-1.0, 1.0)),
    hnp.arrays(np.float64, st.tuples(st.integers(0, 4), st.just(3))),
    anything,
)


@FUZZ
@given(
    poses=queries,
    curvature=st.one_of(st.none(), hnp.arrays(np.float64, st.integers(0, 4)), anything),
    method=st.one_of(st.sampled_from(["auto", "dense", "cutoff"]), anything),
    n=st.one_of(st.integers(-3, 40), st.integers(MAX_SAMPLES + 1, 10**30), anything),
    rng=st.one_of(st.just("generator"), anything),
)
def test_pose_kde_queries_and_samples(
    poses: object, curvature: object, method: object, n: object, rng: object
) -> None:
    ok, out = either_works_or_refuses(lambda: FIXED_KDE.log_density(poses, curvature, method=method))  # type: ignore[arg-type]
    if ok:
        _check_density(out)
    generator = np.random.default_rng(0) if _is(rng, "generator") else rng
    ok, samples = either_works_or_refuses(lambda: FIXED_KDE.sample(generator, n))  # type: ignore[arg-type]
    if ok:
        assert np.all(np.isfinite(samples.poses)) and np.all(np.isfinite(samples.curvature))
    ok, sigma = either_works_or_refuses(
        lambda: curvature_bandwidth(curvature if curvature is not None else poses)
    )
    if ok:
        assert math.isfinite(sigma) and sigma > 0
    _check_density(FIXED_KDE.log_density(CENTRES, [20.0, 0.0, 1.0]))  # usable afterwards


@FEW
@given(
    n_kernels=st.one_of(st.integers(-3, 200), st.integers(10**5 + 1, 10**30), anything),
    sigma_p=st.one_of(st.just(0.005), real_like),
    sigma_theta=st.one_of(st.just(0.15), real_like),
    sigma_r=st.one_of(st.none(), real_like),
)
def test_query_density_build(
    n_kernels: object, sigma_p: object, sigma_theta: object, sigma_r: object
) -> None:
    ok, q = either_works_or_refuses(
        lambda: QueryDensity.build(
            LINK,
            FEATURES,
            np.random.default_rng(0),
            n_kernels=n_kernels,  # type: ignore[arg-type]
            sigma_p_m=sigma_p,  # type: ignore[arg-type]
            sigma_theta_rad=sigma_theta,  # type: ignore[arg-type]
            sigma_r=sigma_r,  # type: ignore[arg-type]
        )
    )
    if ok:
        _check_density(q.log_density(q.kde.centres[:5]))
        assert np.all(np.isfinite(q.sample(np.random.default_rng(1), 4)))


# ------------------------------------------------------------------------------------- se2

pose_arrays = st.one_of(
    hnp.arrays(np.float64, hnp.array_shapes(min_dims=1, max_dims=3, max_side=4)),
    hnp.arrays(np.float64, st.sampled_from([(3,), (4, 3), (1, 3), (2, 1, 3)])),
    anything,
)


@FUZZ
@given(a=pose_arrays, b=pose_arrays, p=pose_arrays, shape=st.one_of(st.tuples(st.integers(-2, 3)), anything))
def test_se2_functions(a: object, b: object, p: object, shape: object) -> None:
    for fn in (
        lambda: se2.compose(a, b),
        lambda: se2.between(a, b),
        lambda: se2.inverse(a),
        lambda: se2.transform_points(a, p),
        lambda: se2.wrap_angle(a),
        lambda: se2.rotation(a),
        lambda: se2.identity(shape),  # type: ignore[arg-type]
    ):
        with np.errstate(invalid="ignore", over="ignore"):  # the algebra passes NaN and inf through
            either_works_or_refuses(fn)
    np.testing.assert_allclose(se2.compose(CENTRES, se2.inverse(CENTRES)), 0.0, atol=1e-12)


# ------------------------------------------------------------------------------- operators

PARAM_NAMES = ["reaction_s", "dwell_s", "noise_base_m", "noise_frac", "slip_p", "stop_m", "turn_tol_rad"]
GOOD_PARAMS = ParticipantParams(0.25, 0.18, 0.001, 0.04, 0.05, 0.003, 0.07)
observations = st.tuples(real_like, pose_like, real_like)


def _valid_act(op: Operator, t: float) -> KeyInput:
    keys = op.act(Observation(t, START.copy(), 0.1))
    assert isinstance(keys, KeyInput) and np.all(np.isfinite(keys.velocity))
    return keys


@FUZZ
@given(
    values=st.fixed_dictionaries(
        {n: st.one_of(st.just(getattr(GOOD_PARAMS, n)), real_like) for n in PARAM_NAMES}
    ),
    rng=st.one_of(st.integers(0, 10), st.just("generator"), anything),
    manual=st.one_of(st.booleans(), scalars),
    target=pose_like,
    seen=st.lists(observations, max_size=4),
)
def test_participant(values: dict, rng: object, manual: object, target: object, seen: list[tuple]) -> None:
    made, params = either_works_or_refuses(lambda: ParticipantParams(**values))
    params = params if made else GOOD_PARAMS
    generator = np.random.default_rng(0) if _is(rng, "generator") else rng
    made, op = either_works_or_refuses(lambda: SimulatedParticipant(params, generator, manual=manual))  # type: ignore[arg-type]
    if not made:
        op = SimulatedParticipant(params, 0)
    either_works_or_refuses(lambda: op.reset(target))
    for i, (t, pose, aperture) in enumerate(seen):
        made, obs = either_works_or_refuses(lambda: Observation(t, pose, aperture))  # type: ignore[arg-type]  # noqa: B023
        if made:
            either_works_or_refuses(lambda: op.act(obs))  # noqa: B023
        either_works_or_refuses(lambda: op.act(pose))  # type: ignore[arg-type]  # noqa: B023
        _valid_act(op, 0.04 * i)
    _valid_act(op, 1.0)


@FUZZ
@given(
    wrapper=st.sampled_from(["noisy", "laggy", "switching"]),
    p=real_like,
    rng=st.one_of(st.integers(0, 10), anything),
    second=pose_like,
    base=st.one_of(st.just("operator"), anything),
)
def test_pilots(wrapper: str, p: object, rng: object, second: object, base: object) -> None:
    inner = ScriptedOperator() if _is(base, "operator") else base
    make = {
        "noisy": lambda: NoisyPilot(inner, rng, p),  # type: ignore[arg-type]
        "laggy": lambda: LaggyPilot(inner, rng, p),  # type: ignore[arg-type]
        "switching": lambda: GoalSwitchingOperator(inner, second, p),  # type: ignore[arg-type]
    }[wrapper]
    made, op = either_works_or_refuses(make)
    if made:
        op.reset(BANK.grasps[0].pose)
        for i in range(5):
            _valid_act(op, 0.5 * i)


@FUZZ
@given(
    key=st.one_of(st.integers(-2, 12), anything),
    turn=st.one_of(st.integers(-2, 2), anything),
    close=st.one_of(st.booleans(), scalars),
    delta=velocity_like,
    stop=real_like,
    continuous=st.one_of(st.booleans(), scalars),
)
def test_keys_and_scripted_operator(
    key: object, turn: object, close: object, delta: object, stop: object, continuous: object
) -> None:
    ok, keys = either_works_or_refuses(lambda: KeyInput(key, turn, close, close))  # type: ignore[arg-type]
    if ok:
        assert np.all(np.isfinite(keys.velocity))
    ok, k = either_works_or_refuses(lambda: best_key(delta))  # type: ignore[arg-type]
    if ok:
        assert isinstance(KeyInput(k), KeyInput)
    ok, op = either_works_or_refuses(lambda: ScriptedOperator(continuous=continuous, stop_m=stop))  # type: ignore[arg-type]
    if ok:
        op.reset(BANK.grasps[1].pose)
        _valid_act(op, 0.0)


# ---------------------------------------------------------------- contact model, demonstration

link_arrays = st.one_of(
    hnp.arrays(np.float64, st.tuples(st.integers(0, 5), st.sampled_from([3, 2]))),
    hnp.arrays(np.float64, st.integers(0, 5)),
    anything,
)


@FEW
@given(
    z=link_arrays,
    r=link_arrays,
    w=st.one_of(st.just(np.full(4, 0.25)), link_arrays),
    d=link_arrays,
    cutoff=st.one_of(st.just(0.01), real_like),
    lam=st.one_of(st.just(1e4), real_like),
    name=st.one_of(st.just("pinch"), anything),
)
def test_contact_model_construction(
    z: object, r: object, w: object, d: object, cutoff: object, lam: object, name: object
) -> None:
    made, link = either_works_or_refuses(lambda: LinkContacts(z, r, w, d))  # type: ignore[arg-type]
    link = link if made else synthetic_link(4)
    ok, model = either_works_or_refuses(lambda: ContactModel((link, link), cutoff, lam, name))  # type: ignore[arg-type]
    if ok:
        QueryDensity.build(model.links[0], FEATURES, np.random.default_rng(0), n_kernels=20)


DEMO = load_demo("pinch")
DEMO_FIELDS = {k: getattr(DEMO, k) for k in DEMO.__dataclass_fields__}


@FEW
@given(
    changes=st.dictionaries(
        st.sampled_from(sorted(DEMO_FIELDS)),
        st.one_of(anything, hnp.arrays(np.float64, st.sampled_from([(2,), (3,), (2, 3)]))),
        min_size=1,
        max_size=2,
    )
)
def test_demonstration_construction(changes: dict[str, object]) -> None:
    ok, demo = either_works_or_refuses(lambda: Demonstration(**(DEMO_FIELDS | changes)))  # type: ignore[arg-type]
    if ok:
        assert np.all(np.isfinite(demo.link_poses_on(DEMO.box_pose)))


# ---------------------------------------------------------------------------------- files


@pytest.fixture(scope="module")
def data_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    folder = tmp_path_factory.mktemp("fuzz-files")
    model = ContactModel((synthetic_link(8, 0), synthetic_link(8, 1)), 0.01, 1e4, "synthetic")
    out = {}
    for name, obj in (("demo", DEMO), ("model", model)):
        path = obj.save(folder / f"{name}.npz")
        out[name] = path.read_bytes()
        with np.load(path) as npz:
            arrays = {k: npz[k] for k in npz.files}
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
        out[f"{name}-compressed"] = buf.getvalue()
    return out


LOAD = {"demo": Demonstration.load, "model": ContactModel.load}


def _load_or_refuse(kind: str, path: Path) -> None:
    try:
        LOAD[kind](path)
    except DataFileError as err:
        assert str(err).startswith(f"{path}:") and "\n" not in str(err)


@FUZZ
@given(
    which=st.sampled_from(["demo", "model", "demo-compressed", "model-compressed"]),
    flips=st.lists(st.tuples(st.floats(0.0, 1.0, exclude_max=True), st.integers(1, 255)), max_size=4),
    cut=st.one_of(st.none(), st.floats(0.0, 1.0)),
    insert=st.one_of(st.none(), st.tuples(st.floats(0.0, 1.0), st.binary(min_size=1, max_size=8))),
)
def test_mutated_files_load_or_raise_data_file_error(
    data_files: dict[str, bytes], tmp_path_factory: pytest.TempPathFactory, which, flips, cut, insert
) -> None:
    data = bytearray(data_files[which])
    for where, mask in flips:
        data[int(where * len(data))] ^= mask
    if insert is not None:
        at = int(insert[0] * len(data))
        data[at:at] = insert[1]
    if cut is not None:
        data = data[: int(cut * len(data))]
    path = tmp_path_factory.getbasetemp() / "mutated.npz"
    path.write_bytes(bytes(data))
    _load_or_refuse(which.split("-")[0], path)


@FUZZ
@given(
    which=st.sampled_from(["demo", "model"]),
    replace=st.dictionaries(st.text(min_size=1, max_size=3), arrays, max_size=2),
    override=st.dictionaries(
        st.sampled_from(["format", "version", "name", "cutoff_m", "aperture_m"]), arrays, max_size=2
    ),
    drop=st.lists(st.sampled_from(["format", "version", "box_pose", "left_weights", "lift_m"]), max_size=2),
)
def test_npz_files_of_arbitrary_arrays(
    data_files: dict[str, bytes], tmp_path_factory: pytest.TempPathFactory, which, replace, override, drop
) -> None:
    with np.load(io.BytesIO(data_files[which])) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays |= replace | override
    for key in drop:
        arrays.pop(key, None)
    assume(all("/" not in k and "\x00" not in k for k in arrays))
    path = tmp_path_factory.getbasetemp() / "arbitrary.npz"
    with zipfile.ZipFile(path, "w") as zf:
        for key, value in arrays.items():
            buf = io.BytesIO()
            np.save(buf, value)
            zf.writestr(f"{key}.npy", buf.getvalue())
    _load_or_refuse(which, path)
