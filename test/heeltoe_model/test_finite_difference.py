"""Tests of heeltoe_model.finite_difference against closed forms: both operators are exact for
quadratics at the interior samples of a non-uniform grid; the end samples use resting ghosts."""

from __future__ import annotations

import numpy as np
import pytest

from heeltoe_model.finite_difference import first_difference, second_difference

T = np.cumsum(np.r_[0.0, np.random.default_rng(3).uniform(0.002, 0.01, 40)])  # non-uniform grid [s]


def quadratic(t: np.ndarray) -> np.ndarray:
    return np.column_stack([0.3 - 1.5 * t + 2.0 * t * t, 1.0 + 0.25 * t * t])  # (N, 2)


def test_interior_is_exact_for_quadratics() -> None:
    """x = a + b t + c t²: ẋ = b + 2 c t and ẍ = 2 c at every interior sample (to rounding)."""
    x = quadratic(T)
    np.testing.assert_allclose(first_difference(T, x)[1:-1], np.column_stack([-1.5 + 4.0 * T, 0.5 * T])[1:-1], atol=1e-9)
    np.testing.assert_allclose(second_difference(T, x)[1:-1], np.tile([4.0, 0.5], (T.size - 2, 1)), atol=1e-6)


def test_ends_use_resting_ghost_samples() -> None:
    """Ghosts x_{-1} = x_0 and x_N = x_{N-1}: ẋ_0 = (x_1 - x_0) / (2 h_0), ẍ_0 = (x_1 - x_0) / h_0²."""
    x = quadratic(T)
    h0, h1 = T[1] - T[0], T[-1] - T[-2]
    np.testing.assert_allclose(first_difference(T, x)[[0, -1]], [(x[1] - x[0]) / (2 * h0), (x[-1] - x[-2]) / (2 * h1)])
    np.testing.assert_allclose(second_difference(T, x)[[0, -1]], [(x[1] - x[0]) / h0**2, (x[-2] - x[-1]) / h1**2])


def test_one_dimensional_input_and_rest() -> None:
    """(N,) samples work like (N, 1); a resting signal has zero derivatives everywhere."""
    x = quadratic(T)[:, 0]
    np.testing.assert_array_equal(first_difference(T, x), first_difference(T, x[:, None])[:, 0])
    np.testing.assert_array_equal(second_difference(T, np.full(T.size, 0.7)), np.zeros(T.size))
    np.testing.assert_allclose(first_difference(T, np.full(T.size, 0.7)), np.zeros(T.size), atol=1e-12)


@pytest.mark.parametrize(
    "t",
    [np.arange(301) * 0.005, np.array([0.0, 0.5, 1.0, 1.5, 2.0]), np.cumsum(np.random.default_rng(3).uniform(0.001, 0.01, 200))],
    ids=["rounded_grid", "uniform", "random"],
)
def test_grid_gradient_is_numpy_gradient_bit_for_bit(t):
    from heeltoe_model.finite_difference import GridGradient

    g = GridGradient(t)
    f = np.random.default_rng(4).normal(size=(t.size, 7))
    ref = np.gradient(f, t, axis=0, edge_order=2)
    assert np.array_equal(g.columns(f), ref)
    assert np.array_equal(g.columns(f[:, 2]), np.gradient(f[:, 2], t, edge_order=2))
    assert np.array_equal(g.rows(np.ascontiguousarray(f.T)), ref.T)
    with pytest.raises(ValueError, match="samples"):
        g.rows(f)
