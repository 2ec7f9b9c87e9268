"""SE(2) algebra against known truth: group axioms, angle wrapping, point maps."""

from __future__ import annotations

import numpy as np
import pytest

from mjassist.geometry import se2

rng = np.random.default_rng(0)
POSES = np.c_[rng.uniform(-1, 1, (50, 2)), rng.uniform(-np.pi, np.pi, 50)]


def test_wrap_angle_range_and_periodicity() -> None:
    theta = np.linspace(-20, 20, 1001)
    w = se2.wrap_angle(theta)
    assert np.all(w > -np.pi) and np.all(w <= np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(theta), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(theta), atol=1e-12)
    assert se2.wrap_angle(np.pi) == pytest.approx(np.pi)
    assert se2.wrap_angle(-np.pi) == pytest.approx(np.pi)


def test_identity_inverse_and_associativity() -> None:
    a, b, c = POSES[:20], POSES[20:40], POSES[40:50].repeat(2, 0)
    np.testing.assert_allclose(se2.compose(a, se2.identity((20,))), a, atol=1e-12)
    np.testing.assert_allclose(se2.compose(a, se2.inverse(a)), 0.0, atol=1e-12)
    np.testing.assert_allclose(
        se2.compose(se2.compose(a, b), c), se2.compose(a, se2.compose(b, c)), atol=1e-12
    )
    np.testing.assert_allclose(se2.between(a, se2.compose(a, b)), b, atol=1e-12)


def test_compose_matches_homogeneous_matrices() -> None:
    def mat(p):
        c, s = np.cos(p[2]), np.sin(p[2])
        return np.array([[c, -s, p[0]], [s, c, p[1]], [0, 0, 1]])

    for a, b in zip(POSES[:10], POSES[10:20], strict=True):
        M = mat(a) @ mat(b)
        ab = se2.compose(a, b)
        np.testing.assert_allclose(mat(ab), M, atol=1e-12)


def test_positive_theta_is_counter_clockwise_in_x_z() -> None:
    # A quarter turn maps the frame's first axis (x) onto world +z.
    np.testing.assert_allclose(se2.transform_points([0, 0, np.pi / 2], [1.0, 0.0]), [0.0, 1.0], atol=1e-12)


def test_bad_shape_is_rejected_with_the_shape_in_the_message() -> None:
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        se2.compose(np.zeros(2), np.zeros(3))
