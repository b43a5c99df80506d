"""Block-banded normal equations: accumulation and the banded-Cholesky/Schur solution against
a dense solve; Levenberg–Marquardt recovers a known spline."""

from __future__ import annotations

import numpy as np
import pytest

from vind.calibration._kernels import banded_cholesky, banded_solve
from vind.calibration.bspline import UniformGrid
from vind.calibration.engine import Engine, ParamLayout, PreparedSeries
from vind.calibration.models import ModelInput
from vind.calibration.normal import NormalEquations, SolveFailed
from vind.calibration.series import Modality
from vind.calibration.solver import StepInfo, levenberg_marquardt
from vind.calibration.trajectory import SplineTrajectory
from vind.geometry import so3_exp

# the compiled kernels compile once per machine: keep these tests on one xdist worker
pytestmark = pytest.mark.xdist_group("calibration")


def _random_normal_equations(
    rng: np.random.Generator, n_cal: int
) -> tuple[NormalEquations, np.ndarray, np.ndarray]:
    """Accumulate random residual blocks; return them and the stacked dense J, r."""
    order, n_ctrl = 4, 9
    neq = NormalEquations(n_ctrl, order, n_cal)
    n_s = 6 * n_ctrl
    J_rows: list[np.ndarray] = []
    r_rows: list[np.ndarray] = []
    for _ in range(3):  # three "sensors", each touching some calibration parameters
        N, d = 40, 3
        seg = np.sort(rng.integers(0, n_ctrl - order + 1, N))
        Js = rng.normal(size=(N, d, 6 * order))
        idx = np.sort(rng.choice(n_cal, size=3, replace=False))
        Jc = rng.normal(size=(N, d, 3))
        r = rng.normal(size=(N, d))
        neq.add(seg, Js, Jc, idx, r)
        for i in range(N):
            row = np.zeros((d, n_s + n_cal))
            row[:, 6 * seg[i] : 6 * seg[i] + 6 * order] = Js[i]
            row[:, n_s + idx] = Jc[i]
            J_rows.append(row)
            r_rows.append(r[i])
    return neq, np.concatenate(J_rows), np.concatenate(r_rows)


def test_accumulation_equals_dense_jtj() -> None:
    neq, J, r = _random_normal_equations(np.random.default_rng(0), n_cal=5)
    H, g = neq.dense()
    np.testing.assert_allclose(H, J.T @ J, atol=1e-10)
    np.testing.assert_allclose(g, J.T @ r, atol=1e-10)
    assert neq.cost == pytest.approx(float(r @ r))


@pytest.mark.parametrize("lam", [0.0, 1e-3, 1.0])
def test_banded_schur_solve_equals_dense_solve(lam: float) -> None:
    rng = np.random.default_rng(1)
    neq, _, _ = _random_normal_equations(rng, n_cal=6)
    H, g = neq.dense()
    D_s = rng.uniform(0.5, 2.0, neq.n_s)
    D_c = rng.uniform(0.5, 2.0, neq.n_c)
    d_s, d_c = neq.solve(lam, D_s, D_c)
    dense = np.linalg.solve(H + lam * np.diag(np.concatenate([D_s, D_c])), -g)
    np.testing.assert_allclose(np.concatenate([d_s, d_c]), dense, rtol=1e-8, atol=1e-9)
    # the marginal information is the dense Schur complement
    A, B, C = H[: neq.n_s, : neq.n_s], H[: neq.n_s, neq.n_s :], H[neq.n_s :, neq.n_s :]
    np.testing.assert_allclose(
        neq.marginal_information(), C - B.T @ np.linalg.solve(A, B), rtol=1e-8, atol=1e-8
    )


def test_banded_cholesky_kernel_and_failure() -> None:
    rng = np.random.default_rng(2)
    n, u = 30, 4
    M = rng.normal(size=(n, n))
    A = M @ M.T + n * np.eye(n)
    A[np.abs(np.subtract.outer(np.arange(n), np.arange(n))) > u] = 0.0
    A += 10 * n * np.eye(n)  # keep it positive definite after the truncation
    lb = np.zeros((u + 1, n))
    for q in range(u + 1):
        lb[q, : n - q] = np.diag(A, -q)
    assert banded_cholesky(lb) == 0
    b = rng.normal(size=(n, 2))
    x = b.copy()
    banded_solve(lb, x)
    np.testing.assert_allclose(A @ x, b, atol=1e-10)
    bad = np.zeros((u + 1, n))
    bad[0] = -1.0
    assert banded_cholesky(bad) == 1
    neq = NormalEquations(5, 4, 0)
    with pytest.raises(SolveFailed, match="not positive definite"):
        neq.solve(0.0, np.zeros(neq.n_s), np.zeros(0))


def test_levenberg_marquardt_recovers_a_known_spline() -> None:
    rng = np.random.default_rng(3)
    grid = UniformGrid(0.0, 0.2, 10, 4)
    n = grid.n_control
    truth = SplineTrajectory(
        grid, so3_exp(np.cumsum(rng.normal(0, 0.3, (n, 3)), 0)), rng.normal(size=(n, 3))
    )
    t = np.linspace(0.0, grid.t_end_s, 400)
    ev = truth.evaluate(t)
    W = np.broadcast_to(np.eye(6) * 100.0, (t.size, 6, 6)).copy()
    ps = PreparedSeries(
        "pose", "pose", t, ModelInput(Modality.POSE3D, ev.p, ev.R), W, np.arange(t.size)
    )
    from vind.calibration.engine import CalState

    cal = CalState({"pose": np.eye(3)}, {"pose": np.zeros(3)}, {"pose": 0.0}, {}, np.eye(3))
    engine = Engine((ps,), ParamLayout.build([]), 9.81)
    start = SplineTrajectory(
        grid,
        truth.R_ctrl @ so3_exp(rng.normal(0, 0.2, (n, 3))),
        truth.p_ctrl + rng.normal(0, 0.2, (n, 3)),
    )
    seen: list[StepInfo] = []
    out = levenberg_marquardt(
        (start, cal),
        lambda x: engine.linearize(*x),
        lambda x: engine.cost(*x),
        lambda x, ds, dc: (x[0].retract(ds), x[1]),
        max_iterations=30,
        rel_tolerance=1e-14,
        stage="test",
        progress=seen.append,
    )
    assert out.cost < 1e-16 * max(out.initial_cost, 1.0)
    np.testing.assert_allclose(out.x[0].p_ctrl, truth.p_ctrl, atol=1e-7)
    np.testing.assert_allclose(out.x[0].R_ctrl, truth.R_ctrl, atol=1e-7)
    assert seen and seen[0].stage == "test" and seen[0].iteration == 1
    assert all(s.damping > 0 for s in seen)
