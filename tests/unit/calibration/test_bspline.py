"""Uniform B-spline basis: against scipy's B-splines, partition of unity, derivatives."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline

from vind.calibration.bspline import (
    UniformGrid,
    basis_matrix,
    cumulative_basis_matrix,
    polynomial_weights,
)
from vind.errors import CalibrationError

# the compiled kernels compile once per machine: keep these tests on one xdist worker
pytestmark = pytest.mark.xdist_group("calibration")


@pytest.mark.parametrize("order", [2, 3, 4, 5, 6])
def test_basis_matches_scipy_bspline(order: int) -> None:
    rng = np.random.default_rng(order)
    grid = UniformGrid(0.3, 0.1, 8, order)
    n = grid.n_control
    c = rng.normal(size=n)
    # scipy: knots t_j = t0 + (j - k + 1) Δt, so that segment i uses coefficients i … i+k-1
    knots = grid.t0_s + (np.arange(n + order) - order + 1) * grid.dt_s
    ref = BSpline(knots, c, order - 1, extrapolate=False)
    t = np.linspace(grid.t0_s, grid.t_end_s - 1e-9, 97)
    seg, u = grid.locate(t)
    W = polynomial_weights(basis_matrix(order), u, 0, grid.dt_s)
    ours = np.sum(W * c[seg[:, None] + np.arange(order)], axis=1)
    np.testing.assert_allclose(ours, ref(t), atol=1e-12)
    for d in range(1, order):
        Wd = polynomial_weights(basis_matrix(order), u, d, grid.dt_s)
        ours_d = np.sum(Wd * c[seg[:, None] + np.arange(order)], axis=1)
        np.testing.assert_allclose(ours_d, ref.derivative(d)(t), rtol=1e-9, atol=1e-8)


@pytest.mark.parametrize("order", [3, 4, 5])
def test_partition_of_unity_and_cumulative_form(order: int) -> None:
    u = np.linspace(0.0, 1.0, 11)
    W = polynomial_weights(basis_matrix(order), u, 0, 1.0)
    np.testing.assert_allclose(W.sum(axis=1), 1.0, atol=1e-14)
    assert np.all(W >= -1e-15)
    lam = polynomial_weights(cumulative_basis_matrix(order), u, 0, 1.0)
    np.testing.assert_allclose(lam[:, 0], 1.0, atol=1e-14)
    np.testing.assert_allclose(lam[:, 1:], np.cumsum(W[:, ::-1], axis=1)[:, ::-1][:, 1:])


def test_time_derivative_by_finite_differences() -> None:
    grid = UniformGrid(0.0, 0.05, 20, 4)
    c = np.random.default_rng(0).normal(size=grid.n_control)

    def x(t: np.ndarray, d: int = 0) -> np.ndarray:
        seg, u = grid.locate(t)
        W = polynomial_weights(basis_matrix(4), u, d, grid.dt_s)
        out: np.ndarray = np.sum(W * c[seg[:, None] + np.arange(4)], axis=1)
        return out

    t = np.linspace(0.01, 0.99, 50)
    h = 1e-6
    np.testing.assert_allclose(x(t, 1), (x(t + h) - x(t - h)) / (2 * h), rtol=1e-6, atol=1e-5)
    # a time shift only moves u: x(t + τ) evaluated directly equals the Taylor prediction
    tau = 1e-4
    np.testing.assert_allclose(x(t + tau), x(t) + tau * x(t, 1) + 0.5 * tau**2 * x(t, 2), atol=1e-8)


def test_grid_layout_and_extrapolation() -> None:
    grid = UniformGrid.covering(1.0, 2.0, 0.3, 4)
    assert grid.n_segments == 4 and grid.n_control == 7
    assert grid.t_end_s >= 2.0
    seg, u = grid.locate(np.array([0.9, 1.0, 1.31, 2.3]))
    np.testing.assert_array_equal(seg, [0, 0, 1, 3])
    assert u[0] < 0.0 and u[-1] > 1.0  # outside the domain the end segments extrapolate
    with pytest.raises(CalibrationError, match="expected an integer ≥ 2"):
        basis_matrix(1)
    with pytest.raises(CalibrationError, match="positive time"):
        UniformGrid(0.0, 0.0, 3, 4)
