"""The SO(3) × R³ spline: derivatives and Jacobians against finite differences, and the
compiled evaluation against the numpy reference."""

from __future__ import annotations

import numpy as np
import pytest

from vind.calibration.bspline import UniformGrid
from vind.calibration.trajectory import SplineTrajectory
from vind.errors import CalibrationError
from vind.geometry import so3_exp, so3_log

# the compiled kernels compile once per machine: keep these tests on one xdist worker
pytestmark = pytest.mark.xdist_group("calibration")


def _trajectory(order: int, seed: int = 0) -> SplineTrajectory:
    rng = np.random.default_rng(seed)
    grid = UniformGrid(0.0, 0.1, 10, order)
    n = grid.n_control
    return SplineTrajectory(
        grid, so3_exp(np.cumsum(rng.normal(0, 0.4, (n, 3)), axis=0)), rng.normal(size=(n, 3))
    )


FIELDS = (
    "R",
    "p",
    "v",
    "a",
    "jerk",
    "w",
    "alpha",
    "alpha_dot",
    "JR",
    "Jw",
    "Jalpha",
    "Bp",
    "Bv",
    "Ba",
)


@pytest.mark.parametrize("order", [3, 4, 5, 6])
@pytest.mark.parametrize(("deriv", "jac"), [(0, -1), (1, 0), (2, 1), (3, 2), (3, -1)])
def test_compiled_matches_reference(order: int, deriv: int, jac: int) -> None:
    traj = _trajectory(order)
    t = np.random.default_rng(1).uniform(-0.1, 1.1, 40)  # incl. extrapolation
    a = traj.evaluate(t, deriv, jac)
    b = traj.evaluate_reference(t, deriv, jac)
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert (x is None) == (y is None), f
        if x is not None:
            np.testing.assert_allclose(x, y, rtol=1e-10, atol=1e-10, err_msg=f)


@pytest.mark.parametrize("order", [3, 4, 5])
def test_time_derivatives_by_finite_differences(order: int) -> None:
    traj = _trajectory(order, seed=2)
    t = np.random.default_rng(3).uniform(0.05, 0.95, 30)
    h = 1e-5
    e = traj.evaluate(t, 3)
    ep, em = traj.evaluate(t + h, 3), traj.evaluate(t - h, 3)
    assert e.w is not None and ep.w is not None and em.w is not None
    w_fd = so3_log(np.swapaxes(em.R, 1, 2) @ ep.R) / (2 * h)  # body frame: Rᵀ Ṙ = [ω]×
    np.testing.assert_allclose(e.w, w_fd, atol=1e-6)
    for val, lo, hi in (
        ("alpha", "w", "w"),
        ("alpha_dot", "alpha", "alpha"),
        ("v", "p", "p"),
        ("a", "v", "v"),
    ):
        np.testing.assert_allclose(
            getattr(e, val),
            (getattr(ep, hi) - getattr(em, lo)) / (2 * h),
            rtol=1e-5,
            atol=5e-5,
            err_msg=val,
        )
    if order >= 4:
        assert e.jerk is not None and ep.a is not None and em.a is not None
        np.testing.assert_allclose(e.jerk, (ep.a - em.a) / (2 * h), rtol=1e-5, atol=5e-5)


@pytest.mark.parametrize("order", [3, 4, 5])
def test_jacobians_by_finite_differences(order: int) -> None:
    traj = _trajectory(order, seed=4)
    n = traj.grid.n_control
    # one time per order-th segment: disjoint control supports, one perturbation serves all
    segs = np.arange(0, traj.grid.n_segments, order)
    t = traj.grid.t0_s + (segs + 0.37) * traj.grid.dt_s
    e = traj.evaluate(t, 2, 2)
    assert e.JR is not None and e.Jw is not None and e.Jalpha is not None
    assert e.Bp is not None and e.Bv is not None and e.Ba is not None
    h = 1e-6
    for m in range(order):
        for c in range(6):
            d = np.zeros((n, 6))
            d[e.seg + m, c] = h
            ep = traj.retract(d.ravel()).evaluate(t, 2)
            em = traj.retract(-d.ravel()).evaluate(t, 2)
            assert ep.w is not None and em.w is not None
            assert ep.alpha is not None and em.alpha is not None
            col = 3 * m + c
            if c < 3:
                dR = so3_log(np.swapaxes(em.R, 1, 2) @ ep.R) / (2 * h)
                np.testing.assert_allclose(e.JR[:, :, col], dR, atol=1e-7)
                np.testing.assert_allclose(e.Jw[:, :, col], (ep.w - em.w) / (2 * h), atol=1e-6)
                np.testing.assert_allclose(
                    e.Jalpha[:, :, col], (ep.alpha - em.alpha) / (2 * h), rtol=1e-6, atol=1e-5
                )
            else:
                k = c - 3
                for B, lo, hi in ((e.Bp, em.p, ep.p), (e.Bv, em.v, ep.v), (e.Ba, em.a, ep.a)):
                    assert lo is not None and hi is not None
                    np.testing.assert_allclose(B[:, m], (hi - lo)[:, k] / (2 * h), atol=1e-5)


def test_bad_arguments() -> None:
    traj = _trajectory(4)
    with pytest.raises(CalibrationError, match="expected 0 ≤ deriv ≤ 3"):
        traj.evaluate(np.zeros(1), deriv=1, jac=2)
    with pytest.raises(CalibrationError, match="control points"):
        SplineTrajectory(traj.grid, traj.R_ctrl[:-1], traj.p_ctrl)
