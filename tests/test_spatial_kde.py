"""The SE(3) x R^2 kernel density against known truth: its normaliser against quadrature, the
integral over a position grid times a uniform grid on SO(3), the q = -q symmetry, the samples'
distribution against the kernel's, and log_density against a direct sum over kernels."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.stats import kstest

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry import se3
from mjassist.grasping.spatial_kde import SpatialPoseKDE, log_rotation_normaliser

PHI, PSI = np.sqrt(2.0), 1.533751168755204288118041  # Alexa's super-Fibonacci constants


def super_fibonacci(n: int) -> np.ndarray:
    """(n, 4) unit quaternions spread evenly over SO(3) (Alexa, CVPR 2022): a uniform grid."""
    s = np.arange(n) + 0.5
    r, big_r = np.sqrt(s / n), np.sqrt(1.0 - s / n)
    a, b = 2.0 * np.pi * s / PHI, 2.0 * np.pi * s / PSI
    q = np.stack([r * np.sin(a), r * np.cos(a), big_r * np.sin(b), big_r * np.cos(b)], 1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def random_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _c_density(kappa: float):
    """The density of c = |q . mu| under one rotation kernel: (4/pi) sqrt(1 - c^2) e^{kappa (c - 1)} / Z."""
    z = np.exp(log_rotation_normaliser(kappa))
    return lambda c: (4.0 / np.pi) * np.sqrt(max(0.0, 1.0 - c * c)) * np.exp(kappa * (c - 1.0)) / z


@pytest.mark.parametrize("kappa", [0.3, 4.0, 50.0, 204.0, 2000.0])
def test_rotation_normaliser_is_the_mean_over_uniform_rotations(kappa: float):
    f = _c_density(kappa)
    total = quad(f, 0.0, 1.0, points=[1.0 - 1.0 / kappa] if kappa > 2 else None, limit=400)[0]
    assert total == pytest.approx(1.0, rel=1e-6)
    # and a uniform grid on SO(3) agrees, for kernels wide enough for the grid to resolve
    if kappa <= 50.0:
        c = np.abs(
            super_fibonacci(200_000) @ np.array([0.3, -0.5, 0.1, 0.8]) / np.linalg.norm([0.3, -0.5, 0.1, 0.8])
        )
        mean = np.exp(kappa * (c - 1.0) - log_rotation_normaliser(kappa)).mean()
        assert mean == pytest.approx(1.0, rel=2e-3)


def test_density_integrates_to_one_over_position_grid_times_uniform_so3_grid():
    rng = np.random.default_rng(0)
    centres = np.c_[np.array([[0.0, 0.0, 0.0], [0.004, -0.003, 0.002]]), random_quats(rng, 2)]
    kde = SpatialPoseKDE(centres, [0.3, 0.7], sigma_p_m=0.005, sigma_rot_rad=0.5)
    step = 0.005  # one sigma: the Riemann sum of a Gaussian is exact to ~1e-8 at this spacing
    axis = np.arange(-0.035, 0.0351, step)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    rotations = super_fibonacci(2000)
    total = 0.0
    for chunk in np.array_split(rotations, 20):
        poses = np.c_[np.tile(grid, (len(chunk), 1)), np.repeat(chunk, len(grid), 0)]
        total += kde.density(poses, method="dense").sum()
    integral = total * step**3 / len(rotations)  # uniform probability on SO(3): a mean
    assert integral == pytest.approx(1.0, rel=5e-3)


def test_curvature_factor_integrates_to_one():
    rng = np.random.default_rng(1)
    centres = np.c_[rng.normal(0.0, 0.01, (3, 3)), random_quats(rng, 3)]
    k = np.array([[30.0, 0.0], [40.0, 35.0], [0.0, 0.0]])
    with_k = SpatialPoseKDE(centres, [1.0, 2.0, 1.0], k, sigma_r=5.0)
    without = SpatialPoseKDE(centres, [1.0, 2.0, 1.0])
    poses = centres[[1]]  # at a centre, so the mixture weights of the curvature modes differ
    step = 1.0
    axis = np.arange(-40.0, 80.0, step)
    grid = np.stack(np.meshgrid(axis, axis, indexing="ij"), -1).reshape(-1, 2)
    marginal = with_k.density(np.repeat(poses, len(grid), 0), grid, method="dense").sum() * step**2
    assert marginal == pytest.approx(float(without.density(poses)[0]), rel=1e-6)


def test_q_and_minus_q_are_one_rotation():
    rng = np.random.default_rng(2)
    centres = np.c_[rng.normal(0.0, 0.01, (20, 3)), random_quats(rng, 20)]
    centres[::2, 3:] *= -1.0  # centres given with either sign
    kde = SpatialPoseKDE(centres, rng.random(20) + 0.1)
    q = np.c_[rng.normal(0.0, 0.01, (50, 3)), random_quats(rng, 50)]
    flipped = q.copy()
    flipped[:, 3:] *= -1.0
    np.testing.assert_array_equal(kde.log_density(q), kde.log_density(flipped))


def test_log_density_is_the_direct_sum_over_kernels():
    rng = np.random.default_rng(3)
    n, m = 40, 30
    centres = np.c_[rng.normal(0.0, 0.01, (n, 3)), random_quats(rng, n)]
    w = rng.random(n)
    k = rng.normal(20.0, 10.0, (n, 2))
    kde = SpatialPoseKDE(centres, w, k, sigma_p_m=0.006, sigma_rot_rad=0.3, sigma_r=4.0)
    queries = kde.sample(np.random.default_rng(4), m)
    kappa = 4.0 / 0.3**2
    direct = np.zeros(m)
    for j in range(n):  # the kernel written out, term by term
        d2 = ((queries.poses[:, :3] - centres[j, :3]) ** 2).sum(1)
        dot = np.abs(queries.poses[:, 3:] @ centres[j, 3:])
        dk2 = ((queries.curvature - k[j]) ** 2).sum(1)
        direct += (w[j] / w.sum()) * (
            np.exp(-d2 / (2 * 0.006**2))
            / (2 * np.pi * 0.006**2) ** 1.5
            * np.exp(kappa * (dot - 1.0) - log_rotation_normaliser(kappa))
            * np.exp(-dk2 / (2 * 4.0**2))
            / (2 * np.pi * 4.0**2)
        )
    np.testing.assert_allclose(
        kde.density(queries.poses, queries.curvature, method="dense"), direct, rtol=1e-9
    )
    cut = kde.density(queries.poses, queries.curvature, method="cutoff")
    np.testing.assert_allclose(cut, direct, rtol=1e-3)  # kernels beyond 4 sigma carry < 3.4e-4
    far = queries.poses.copy()
    far[:, 0] += 1.0
    assert np.all(np.isneginf(kde.log_density(far, queries.curvature, method="cutoff")))


def test_samples_follow_the_kernel():
    mu = np.array([0.1, -0.2, 0.05, *se3.quat_exp(np.array([0.4, -0.2, 1.1]))])
    kde = SpatialPoseKDE(
        mu[None], [1.0], np.array([[25.0, 5.0]]), sigma_p_m=0.004, sigma_rot_rad=0.25, sigma_r=3.0
    )
    s = kde.sample(np.random.default_rng(6), 20_000)
    assert s.poses.shape == (20_000, 7) and np.all(s.poses[:, 3] >= 0.0)
    np.testing.assert_allclose(s.poses[:, :3].mean(0), mu[:3], atol=3 * 0.004 / np.sqrt(20_000) * 1.5)
    np.testing.assert_allclose(np.cov(s.poses[:, :3].T), 0.004**2 * np.eye(3), atol=0.004**2 * 0.05)
    np.testing.assert_allclose(s.curvature.mean(0), [25.0, 5.0], atol=0.1)
    np.testing.assert_allclose(s.curvature.std(0), [3.0, 3.0], rtol=0.03)
    # |q . mu| follows the kernel's own law (a KS test against its quadrature CDF) ...
    c = np.abs(s.poses[:, 3:] @ mu[3:])
    f = _c_density(kde.kappa)
    lo = float(c.min()) * 0.99

    def cdf(x):
        return np.array([quad(f, lo, min(1.0, v))[0] if v > lo else 0.0 for v in np.atleast_1d(x)])

    assert kstest(c, cdf).pvalue > 1e-3
    # ... and the offsets from the centre have no preferred axis (isotropic about mu).
    offset = se3.quat_log(se3.quat_multiply(se3.quat_conjugate(mu[3:]), s.poses[:, 3:]))
    np.testing.assert_allclose(offset.mean(0), 0.0, atol=0.01)
    cov = np.cov(offset.T)
    np.testing.assert_allclose(np.diag(cov), np.full(3, cov.trace() / 3), rtol=0.06)


def test_kernel_probabilities_choose_the_kernels_and_nothing_else():
    """A proposal's kernel probabilities replace the weights in the choice of kernel only: the
    draws come from each kernel's own law, the density's weights are left as they were."""
    q = np.array([1.0, 0.0, 0.0, 0.0])
    centres = np.array([[0.0, 0.0, 0.0, *q], [0.5, 0.0, 0.0, *q]])  # 100 sigma apart
    kde = SpatialPoseKDE(centres, [0.9, 0.1], sigma_p_m=0.005)
    n = 20_000
    s = kde.sample(np.random.default_rng(10), n, kernel_probabilities=np.array([1.0, 3.0]))
    second = s.poses[:, 0] > 0.25
    assert abs(second.mean() - 0.75) < 4 * np.sqrt(0.75 * 0.25 / n)
    np.testing.assert_allclose(s.poses[second, 0].mean(), 0.5, atol=4 * 0.005 / np.sqrt(second.sum()))
    np.testing.assert_allclose(kde.weights, [0.9, 0.1])
    by_weight = kde.sample(np.random.default_rng(10), n).poses[:, 0] > 0.25
    assert abs(by_weight.mean() - 0.1) < 4 * np.sqrt(0.1 * 0.9 / n)
    for bad in (np.array([1.0, -1.0]), np.array([0.0, 0.0]), np.ones(3), np.array([np.nan, 1.0])):
        with pytest.raises(InvalidArgumentError, match="kernel_probabilities"):
            kde.sample(np.random.default_rng(0), 5, kernel_probabilities=bad)


def test_same_seed_same_samples():
    rng = np.random.default_rng(7)
    kde = SpatialPoseKDE(np.c_[rng.normal(0, 0.01, (5, 3)), random_quats(rng, 5)], np.ones(5))
    a = kde.sample(np.random.default_rng(8), 100)
    b = kde.sample(np.random.default_rng(8), 100)
    np.testing.assert_array_equal(a.poses, b.poses)
    assert a.curvature is None


@pytest.mark.parametrize(
    ("kwargs", "error", "words"),
    [
        ({"centres": np.zeros((2, 7))}, InvalidArgumentError, "unit"),
        ({"centres": np.zeros((2, 3))}, InvalidArgumentError, "(n, 7)"),
        ({"centres": [[0, 0, 0, 1, 0, 0, np.nan]]}, InvalidArgumentError, "finite"),
        ({"weights": [-1.0]}, InvalidArgumentError, ">= 0"),
        ({"sigma_r": 3.0}, InvalidArgumentError, "curvature is None"),
        ({"curvature": np.zeros((1, 2))}, InvalidArgumentError, "sigma_r"),
        ({"sigma_rot_rad": 0.0}, InvalidArgumentError, "sigma_rot_rad"),
        ({"sigma_p_m": "5mm"}, InvalidTypeError, "real number"),
    ],
)
def test_bad_kernels_are_refused(kwargs, error, words):
    args = {"centres": [[0, 0, 0, 1, 0, 0, 0]], "weights": [1.0], **kwargs}
    with pytest.raises(error) as info:
        SpatialPoseKDE(**args)
    assert words in str(info.value)


def test_bad_queries_are_refused():
    kde = SpatialPoseKDE([[0, 0, 0, 1, 0, 0, 0]], [1.0])
    with pytest.raises(InvalidArgumentError, match="curvature"):
        kde.log_density([[0, 0, 0, 1, 0, 0, 0]], [[1.0, 2.0]])
    with pytest.raises(InvalidArgumentError, match="method"):
        kde.log_density([[0, 0, 0, 1, 0, 0, 0]], method="fast")
    with pytest.raises(InvalidTypeError, match="Generator"):
        kde.sample(0, 3)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="MAX_SAMPLES"):
        kde.sample(np.random.default_rng(0), -1)
