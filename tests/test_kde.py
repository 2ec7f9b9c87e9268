"""PoseKDE against known truth: analytic kernels, normalisation, periodicity, sample moments,
cut-off vs dense evaluation, reproducibility and input validation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats
from scipy.special import i0e, i1e

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.grasping.kde import PoseKDE, curvature_bandwidth

CENTRES = np.array([[0.01, -0.004, 0.3], [-0.006, 0.008, 2.9], [0.002, 0.0, -3.0]])
WEIGHTS = np.array([0.5, 0.2, 0.3])
CURV = np.array([20.0, -5.0, 33.0])


def random_poses(rng: np.random.Generator, n: int, span_m: float) -> np.ndarray:
    return np.c_[rng.uniform(-span_m, span_m, (n, 2)), rng.uniform(-np.pi, np.pi, n)]


def grid(lo: float, hi: float, step: float) -> tuple[np.ndarray, float]:
    n = int(np.ceil((hi - lo) / step)) + 1
    return np.linspace(lo, hi, n), (hi - lo) / (n - 1)


@pytest.mark.parametrize("method", ["dense", "cutoff"])
def test_single_kernel_is_the_analytic_product(method: str) -> None:
    rng = np.random.default_rng(1)
    mu, mu_r, sp, st, sr = np.array([0.1, -0.2, 3.0]), 12.0, 0.004, 0.2, 3.0
    kde = PoseKDE(mu[None], [2.5], [mu_r], sigma_p_m=sp, sigma_theta_rad=st, sigma_r=sr, cutoff_sigmas=40)
    q = mu + np.c_[rng.normal(0, 2 * sp, (200, 2)), rng.uniform(-np.pi, np.pi, 200)]
    r = rng.normal(mu_r, 2 * sr, 200)
    truth = (
        stats.norm.pdf(q[:, 0], mu[0], sp)
        * stats.norm.pdf(q[:, 1], mu[1], sp)
        * stats.vonmises.pdf(q[:, 2], 1 / st**2, loc=mu[2])
        * stats.norm.pdf(r, mu_r, sr)
    )
    np.testing.assert_allclose(kde.density(q, r, method=method), truth, rtol=1e-9)
    se2_only = PoseKDE(mu[None], [1.0], sigma_p_m=sp, sigma_theta_rad=st, cutoff_sigmas=40)
    np.testing.assert_allclose(
        se2_only.density(q, method=method), truth / stats.norm.pdf(r, mu_r, sr), rtol=1e-9
    )


def test_se2_density_integrates_to_one() -> None:
    kde = PoseKDE(CENTRES, WEIGHTS, sigma_theta_rad=0.3)
    s = kde.sigma_p_m
    xs, dx = grid(CENTRES[:, 0].min() - 8 * s, CENTRES[:, 0].max() + 8 * s, 0.5 * s)
    zs, dz = grid(CENTRES[:, 1].min() - 8 * s, CENTRES[:, 1].max() + 8 * s, 0.5 * s)
    ts = np.linspace(-np.pi, np.pi, 64, endpoint=False) + np.pi / 64  # periodic: a Riemann sum
    q = np.stack(np.meshgrid(xs, zs, ts, indexing="ij"), -1).reshape(-1, 3)
    total = kde.density(q, method="dense").sum() * dx * dz * (2 * np.pi / 64)
    assert total == pytest.approx(1.0, rel=1e-2)


def test_density_with_curvature_integrates_to_one() -> None:
    kde = PoseKDE(CENTRES, WEIGHTS, CURV, sigma_r=4.0)
    s, sr = kde.sigma_p_m, kde.sigma_r
    assert sr is not None
    xs, dx = grid(CENTRES[:, 0].min() - 7 * s, CENTRES[:, 0].max() + 7 * s, 0.8 * s)
    zs, dz = grid(CENTRES[:, 1].min() - 7 * s, CENTRES[:, 1].max() + 7 * s, 0.8 * s)
    ts = np.linspace(-np.pi, np.pi, 40, endpoint=False)
    rs, dr = grid(CURV.min() - 7 * sr, CURV.max() + 7 * sr, 0.8 * sr)
    q = np.stack(np.meshgrid(xs, zs, ts, rs, indexing="ij"), -1).reshape(-1, 4)
    total = kde.density(q[:, :3], q[:, 3]).sum() * dx * dz * (2 * np.pi / 40) * dr
    assert total == pytest.approx(1.0, rel=1e-2)


@pytest.mark.parametrize("method", ["dense", "cutoff"])
def test_theta_and_theta_plus_two_pi_are_the_same_point(method: str) -> None:
    rng = np.random.default_rng(2)
    kde = PoseKDE(CENTRES, WEIGHTS, CURV, sigma_r=4.0)
    q = CENTRES[rng.integers(0, 3, 50)] + rng.normal(0, 0.004, (50, 3))
    r = rng.normal(20, 10, 50)
    base = kde.log_density(q, r, method=method)
    for turn in (2 * np.pi, -2 * np.pi, 4 * np.pi):
        np.testing.assert_allclose(
            kde.log_density(q + np.array([0.0, 0.0, turn]), r, method=method), base, rtol=1e-10
        )
    # A kernel centre given outside (-pi, pi] is wrapped and denotes the same kernel.
    shifted = PoseKDE(CENTRES + np.array([0.0, 0.0, 2 * np.pi]), WEIGHTS, CURV, sigma_r=4.0)
    assert np.all(shifted.centres[:, 2] > -np.pi) and np.all(shifted.centres[:, 2] <= np.pi)
    np.testing.assert_allclose(shifted.log_density(q, r, method=method), base, rtol=1e-10)


def test_weights_are_normalised_and_zero_weights_drop_out() -> None:
    rng = np.random.default_rng(3)
    q = random_poses(rng, 100, 0.02)
    kde = PoseKDE(CENTRES, WEIGHTS)
    np.testing.assert_allclose(kde.weights.sum(), 1.0)
    np.testing.assert_allclose(PoseKDE(CENTRES, 37.0 * WEIGHTS).log_density(q), kde.log_density(q))
    padded = PoseKDE(np.r_[CENTRES, [[0.0, 0.0, 0.0]]], np.r_[WEIGHTS, 0.0])
    np.testing.assert_allclose(padded.log_density(q), kde.log_density(q), rtol=1e-12)
    assert not kde.weights.flags.writeable and not kde.centres.flags.writeable


def test_sample_moments_match_the_mixture() -> None:
    kde = PoseKDE(CENTRES, WEIGHTS, CURV, sigma_r=4.0, sigma_theta_rad=0.2)
    n = 40_000
    poses, r = kde.sample(np.random.default_rng(4), n)
    assert r is not None and poses.shape == (n, 3) and r.shape == (n,)
    w, mu = WEIGHTS, CENTRES[:, :2]
    mean = w @ mu
    cov = kde.sigma_p_m**2 * np.eye(2) + ((mu - mean).T * w) @ (mu - mean)
    np.testing.assert_allclose(poses[:, :2].mean(0), mean, atol=5 * np.sqrt(cov.max() / n))
    np.testing.assert_allclose(np.cov(poses[:, :2].T), cov, rtol=0.04, atol=0.04 * cov.max())
    # The first trigonometric moment of a von Mises mixture is A(kappa) sum_j w_j e^{i mu_j}.
    a_kappa = i1e(kde.kappa) / i0e(kde.kappa)
    moment = np.exp(1j * poses[:, 2]).mean()
    assert abs(moment - a_kappa * (w @ np.exp(1j * CENTRES[:, 2]))) < 5 / np.sqrt(n)
    assert np.all(poses[:, 2] > -np.pi) and np.all(poses[:, 2] <= np.pi)
    r_mean = w @ CURV
    r_var = kde.sigma_r**2 + w @ (CURV - r_mean) ** 2
    assert r.mean() == pytest.approx(r_mean, abs=5 * np.sqrt(r_var / n))
    assert r.var() == pytest.approx(r_var, rel=0.04)


def test_single_kernel_angles_have_the_von_mises_mean_and_resultant_length() -> None:
    kde = PoseKDE(np.array([[0.0, 0.0, 3.05]]), [1.0], sigma_theta_rad=0.3)
    theta = kde.sample(np.random.default_rng(5), 20_000).poses[:, 2]
    moment = np.exp(1j * theta).mean()
    assert np.angle(moment) == pytest.approx(3.05, abs=0.01)
    assert abs(moment) == pytest.approx(i1e(kde.kappa) / i0e(kde.kappa), abs=0.005)


@pytest.mark.parametrize("with_curvature", [False, True])
def test_cutoff_path_equals_dense_path_on_random_data(with_curvature: bool) -> None:
    rng = np.random.default_rng(6)
    centres, weights = random_poses(rng, 500, 0.1), rng.uniform(0.0, 1.0, 500)
    curv = rng.normal(0, 30, 500) if with_curvature else None
    near = centres[rng.integers(0, 500, 400)] + rng.normal(0, 0.006, (400, 3))
    r = rng.normal(0, 30, 400) if with_curvature else None
    sigma_r = 10.0 if with_curvature else None
    # At 9 sigma the truncated mass is exp(-40.5) ~ 3e-18 of a kernel: the paths must agree.
    wide = PoseKDE(centres, weights, curv, sigma_r=sigma_r, cutoff_sigmas=9.0)
    dense, cut = wide.log_density(near, r, method="dense"), wide.log_density(near, r, method="cutoff")
    assert np.all(np.isfinite(cut))
    np.testing.assert_allclose(cut, dense, rtol=1e-10, atol=1e-9)
    # At the default 4 sigma the cut-off only ever drops mass.
    kde = PoseKDE(centres, weights, curv, sigma_r=sigma_r)
    cut4 = kde.log_density(near, r, method="cutoff")
    assert np.all(cut4 <= kde.log_density(near, r, method="dense") + 1e-9)


def test_cutoff_is_minus_inf_far_from_every_kernel_and_auto_uses_it_on_big_sparse_data() -> None:
    rng = np.random.default_rng(7)
    kde = PoseKDE(random_poses(rng, 2000, 0.3), np.ones(2000))
    q = np.r_[random_poses(rng, 199, 0.3), [[2.0, 2.0, 0.0]]]
    cut = kde.log_density(q, method="cutoff")
    assert cut[-1] == -np.inf and np.isfinite(kde.log_density(q, method="dense")[-1])
    np.testing.assert_array_equal(kde.log_density(q), cut)  # 400k pairs over ~700 cut-off discs
    small = PoseKDE(CENTRES, WEIGHTS)
    assert np.isfinite(small.log_density([[2.0, 2.0, 0.0]]))  # few pairs: "auto" is dense


def test_chunking_does_not_change_the_result(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(8)
    kde = PoseKDE(random_poses(rng, 300, 0.05), rng.uniform(0.1, 1.0, 300))
    q = random_poses(rng, 250, 0.05)
    whole = {method: kde.log_density(q, method=method) for method in ("dense", "cutoff")}
    monkeypatch.setattr("mjassist.grasping.kde.MAX_PAIRS", 1000)  # 3 queries per chunk
    for method, expected in whole.items():
        np.testing.assert_allclose(kde.log_density(q, method=method), expected, rtol=1e-12, atol=1e-12)


def test_same_seed_gives_identical_samples() -> None:
    kde = PoseKDE(CENTRES, WEIGHTS, CURV, sigma_r=4.0)
    a, b = kde.sample(np.random.default_rng(9), 500), kde.sample(np.random.default_rng(9), 500)
    np.testing.assert_array_equal(a.poses, b.poses)
    np.testing.assert_array_equal(a.curvature, b.curvature)
    c = kde.sample(np.random.default_rng(10), 500)
    assert not np.array_equal(a.poses, c.poses)
    assert PoseKDE(CENTRES, WEIGHTS).sample(np.random.default_rng(9), 5).curvature is None
    assert kde.sample(np.random.default_rng(9), 0).poses.shape == (0, 3)


def test_curvature_bandwidth_rule() -> None:
    rng = np.random.default_rng(11)
    r = rng.normal(10.0, 8.0, 1000)
    q1, q3 = np.percentile(r, [25, 75])
    silverman = 0.9 * min(r.std(), (q3 - q1) / 1.34) * 1000 ** (-0.2)
    assert curvature_bandwidth(r) == pytest.approx(silverman, rel=0.01)
    assert curvature_bandwidth(np.full(50, 30.0)) == 1.0  # no spread: the floor
    assert curvature_bandwidth(np.full(50, 30.0), floor=2.5) == 2.5
    # One kernel carrying all the weight has n_eff = 1 and no spread.
    assert curvature_bandwidth([1.0, 50.0, 90.0], [1.0, 0.0, 0.0]) == 1.0
    kde = PoseKDE.from_data(CENTRES, WEIGHTS, CURV, sigma_theta_rad=0.2)
    assert kde.sigma_r == curvature_bandwidth(CURV, WEIGHTS) and kde.sigma_theta_rad == 0.2
    assert PoseKDE.from_data(CENTRES, WEIGHTS).sigma_r is None


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"weights": [1.0, -0.1, 1.0]}, "weights must be >= 0"),
        ({"weights": [1.0, np.nan, 1.0]}, "weights must be finite"),
        ({"weights": [0.0, 0.0, 0.0]}, "positive sum"),
        ({"weights": [1.0, 1.0]}, r"weights must have shape \(3,\)"),
        ({"centres": np.zeros((3, 2))}, r"centres must have shape \(n, 3\)"),
        ({"centres": np.full((3, 3), np.inf)}, "centres must be finite"),
        ({"curvature": CURV}, "sigma_r .* is required"),
        ({"curvature": CURV[:2], "sigma_r": 1.0}, r"curvature must have shape \(3,\)"),
        ({"sigma_r": 1.0}, "curvature is None"),
        ({"sigma_p_m": -0.005}, r"sigma_p_m must be in \(0.0, 1.0\] m; got -0.005"),
        ({"sigma_theta_rad": 0.0}, "sigma_theta_rad must be in"),
        ({"sigma_theta_rad": np.nan}, "sigma_theta_rad must be in"),
        ({"curvature": CURV, "sigma_r": 0.0}, "sigma_r must be in"),
        ({"cutoff_sigmas": 0.0}, "cutoff_sigmas must be in"),
    ],
)
def test_bad_construction_raises_invalid_argument(kwargs: dict, match: str) -> None:
    args = {"centres": CENTRES, "weights": WEIGHTS} | kwargs
    with pytest.raises(InvalidArgumentError, match=match):
        PoseKDE(**args)


def test_bad_queries_and_sampling_arguments_raise() -> None:
    se2_only, with_r = PoseKDE(CENTRES, WEIGHTS), PoseKDE(CENTRES, WEIGHTS, CURV, sigma_r=4.0)
    q = CENTRES.copy()
    with pytest.raises(InvalidArgumentError, match="has no curvature"):
        se2_only.log_density(q, CURV)
    with pytest.raises(InvalidArgumentError, match="has curvature"):
        with_r.log_density(q)
    with pytest.raises(InvalidArgumentError, match=r"curvature must have shape \(3,\)"):
        with_r.log_density(q, CURV[:2])
    with pytest.raises(InvalidArgumentError, match=r"poses must have shape \(m, 3\)"):
        se2_only.log_density(q[:, :2])
    with pytest.raises(InvalidArgumentError, match="poses must be finite"):
        se2_only.density(np.r_[q, [[0.0, np.nan, 0.0]]])
    with pytest.raises(InvalidArgumentError, match="method must be"):
        se2_only.log_density(q, method="sparse")  # type: ignore[arg-type]
    with pytest.raises(InvalidTypeError, match="poses must be a float array"):
        se2_only.log_density([["a", "b", "c"]])
    with pytest.raises(InvalidTypeError, match=r"numpy\.random\.Generator; got RandomState"):
        se2_only.sample(np.random.RandomState(0), 3)  # type: ignore[arg-type]
    with pytest.raises(InvalidTypeError, match="got int"):
        se2_only.sample(0, 3)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="n must be >= 0; got -1"):
        se2_only.sample(np.random.default_rng(0), -1)
    with pytest.raises(InvalidTypeError, match="n must be an int"):
        se2_only.sample(np.random.default_rng(0), 2.0)  # type: ignore[arg-type]
    with pytest.raises(InvalidTypeError, match="sigma_p_m must be a real number"):
        PoseKDE(CENTRES, WEIGHTS, sigma_p_m="5mm")  # type: ignore[arg-type]
