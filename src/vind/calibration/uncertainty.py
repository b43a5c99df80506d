"""Standard deviations that hold when the configured noise is wrong: the sandwich covariance of
the 1/N-weighted estimator with each sensor's noise scaled by its own residuals.

The estimator minimises ``F = Σ_s w_s Σ_n ‖W_{s,n} r_{s,n}‖²`` (``w_s = 1/N_s``). Linearised at
the solution, the estimate's error is ``δθ = -H⁻¹ Σ_s w_s J_sᵀ W_sᵀ (W_s r_s)`` with
``H = Σ_s w_s J_sᵀ W_sᵀ W_s J_s``, so

    Cov(θ) = H⁻¹ M H⁻¹,     M = Σ_s w_s² J_sᵀ W_sᵀ Cov(W_s r_s) W_s J_s.

The Fisher figure (``S⁻¹`` of the unit-weight information) is this only when every whitened
residual has unit variance, is white, and the weights are 1. On real data neither holds: on
EuRoC the IMU's in-flight residuals are 19–30× its datasheet noise and coloured by the rotors'
vibration. Here ``Cov(W r)`` is estimated per sensor and whitened component ``c`` from the
residuals themselves, as ``κ_{s,c} = ŝ²_{s,c} · τ_{s,c}``:

- ``ŝ²``: the mean squared whitened residual (1 when the configured noise is right);
- ``τ``: the integrated autocorrelation time of that residual in samples (1 for white noise),
  ``1 + 2 Σ_k ρ_k`` summed over Geyer's initial positive sequence — the factor by which
  correlated samples carry less information than independent ones, for a Jacobian that varies
  slowly against the correlation time. It is floored at 1: anti-correlated residuals are not
  allowed to shrink a standard deviation.

So ``M = Σ_s w_s² J_sᵀ (D_s W_s)ᵀ (D_s W_s) J_s`` with ``D_s = diag(√κ_s)``: the normal
equations of the series with their whitening rows scaled, built by the same engine. The
calibration block of ``H⁻¹ M H⁻¹`` with the trajectory marginalised out is

    P = S⁻¹ [-Bᵀ A⁻¹, I],    Cov_c = P M Pᵀ = S⁻¹ (C_M - B_Mᵀ X - Xᵀ B_M + Xᵀ A_M X) S⁻¹,

with ``A, B, C`` and ``S = C - Bᵀ A⁻¹ B`` those of ``H`` and ``X = A⁻¹ B``; ``Xᵀ A_M X`` is summed
per spline segment from ``A_M``'s segment blocks (``A_M`` itself is never formed).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from vind.calibration._kernels import banded_cholesky, banded_solve
from vind.calibration.engine import CalState, Engine, PreparedSeries
from vind.calibration.normal import NormalEquations
from vind.calibration.trajectory import PARAMS_PER_CONTROL, SplineTrajectory

__all__ = [
    "integrated_autocorrelation",
    "noise_inflation",
    "sandwich_covariance",
    "sandwich_from_normal_equations",
    "scaled_series",
]

FloatArray = NDArray[np.float64]


def integrated_autocorrelation(x: FloatArray, max_lag: int | None = None) -> float:
    """Integrated autocorrelation time ``τ = 1 + 2 Σ_{k≥1} ρ_k`` of a sequence, in samples.

    The sum runs over Geyer's initial positive sequence (pairs ``ρ_{2m} + ρ_{2m+1}`` while they
    are positive), which stops before the noisy tail of the estimated correlation; the result
    is floored at 1.

    Args:
        x: (N,) samples in time order.
        max_lag: longest lag considered (default N // 4).
    """
    n = int(x.shape[0])
    if n < 8:
        return 1.0
    y = x - x.mean()
    var = float(y @ y) / n
    if not var > 0:
        return 1.0
    L = min(n - 1, n // 4 if max_lag is None else max_lag)
    size = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfft(y, size)
    acov = np.fft.irfft(f * np.conj(f), size)[: L + 1] / n
    rho = acov / var
    tau = -1.0
    for m in range((L + 1) // 2):
        pair = float(rho[2 * m] + rho[2 * m + 1])
        if pair <= 0.0:
            break
        tau += 2.0 * pair
    return max(tau, 1.0)


def noise_inflation(
    engine: Engine, ps: PreparedSeries, traj: SplineTrajectory, cal: CalState
) -> FloatArray:
    """``κ_c = ŝ²_c · τ_c`` per whitened component of one series (d,): the variance of its
    whitened residual relative to the configured noise, times its autocorrelation time.
    Components no sample uses get 1."""
    d = ps.W.shape[1]
    kappa = np.ones(d)
    if not len(ps):
        return kappa
    _, rw = engine.whitened(ps, traj, cal)
    used = np.any(ps.W != 0.0, axis=2)  # (N, d): whitened row c has weight at sample n
    for c in range(d):
        x = rw[used[:, c], c]
        if x.shape[0] < 8:
            continue
        s2 = float(np.mean(x * x))
        kappa[c] = s2 * integrated_autocorrelation(x)
    return kappa


def scaled_series(ps: PreparedSeries, factor: FloatArray) -> PreparedSeries:
    """The series with whitening row ``c`` multiplied by ``factor[c]`` (d,)."""
    W = ps.W * factor[None, :, None]
    w_diag = None if ps.w_diag is None else ps.w_diag * factor[None, :]
    return replace(ps, W=W, w_diag=w_diag)


def _middle(neq_m: NormalEquations, X: FloatArray) -> FloatArray:
    """``C_M - B_Mᵀ X - Xᵀ B_M + Xᵀ A_M X`` with ``A_M`` summed per segment."""
    w = neq_m.w
    rows = PARAMS_PER_CONTROL * np.arange(neq_m.n_seg)[:, None] + np.arange(w)[None, :]
    Xs = X[rows]  # (n_seg, w, n_c)
    XAX = np.einsum("sai,sab,sbj->ij", Xs, neq_m.G_spline, Xs, optimize=True)
    BX = neq_m.B.T @ X
    out = neq_m.C - BX - BX.T + XAX
    return np.asarray(0.5 * (out + out.T))


def sandwich_covariance(
    engine: Engine,
    traj: SplineTrajectory,
    cal: CalState,
    inflation: dict[str, FloatArray],
) -> FloatArray:
    """The calibration block of ``H⁻¹ M H⁻¹`` (see the module's docstring).

    Args:
        engine: the estimator's objective (its weights, its gauge priors).
        traj, cal: the solution.
        inflation: series name → κ (d,), the variance factor of each whitened component
            (missing: 1).

    Returns:
        (n_c, n_c) covariance; directions without information have infinite variance on
        every parameter they touch.
    """
    n_c = engine.layout.size
    if n_c == 0:
        return np.zeros((0, 0))
    neq_h = engine.linearize(traj, cal)
    # M: each series whitened by w_s √κ_s and summed with unit weights; the gauge priors
    # (weight 1 in F) enter M as they enter H
    m_series = tuple(
        scaled_series(s, engine.weight(s) * np.sqrt(inflation.get(s.name, np.ones(s.W.shape[1]))))
        for s in engine.series
    )
    # the bias random-walk priors, pseudo-observations of unit variance, enter M as in H
    prior_weight = engine.bias_prior_weight
    if prior_weight is None and not engine.unit_weights:
        prior_weight = 1.0
    neq_m = replace(
        engine, series=m_series, unit_weights=True, bias_prior_weight=prior_weight
    ).linearize(traj, cal)
    return sandwich_from_normal_equations(neq_h, neq_m)


def sandwich_from_normal_equations(neq_h: NormalEquations, neq_m: NormalEquations) -> FloatArray:
    """The calibration block of ``H⁻¹ M H⁻¹`` for the normal equations of ``H`` (the
    estimator's curvature) and ``M`` (the score's covariance), the spline marginalised out.

    Returns:
        (n_c, n_c) covariance; directions without information in ``H`` have infinite variance
        on every parameter they touch.
    """
    n_c = neq_h.n_c
    lb = neq_h.banded().copy()
    lb[0] += 1e-12 * max(float(lb[0].max()), 1e-300)
    if banded_cholesky(lb):
        return np.full((n_c, n_c), np.inf)
    X = neq_h.B.copy()
    banded_solve(lb, X)
    S = neq_h.C - neq_h.B.T @ X
    S = 0.5 * (S + S.T)
    w, V = np.linalg.eigh(S)
    tiny = 1e-12 * max(float(w.max()), 1e-300)
    ok = w > tiny
    S_inv = (V[:, ok] / w[ok]) @ V[:, ok].T
    cov = S_inv @ _middle(neq_m, X) @ S_inv
    cov = 0.5 * (cov + cov.T)
    for i in np.flatnonzero(~ok):
        touched = np.abs(V[:, i]) > 1e-6
        cov[np.ix_(touched, touched)] = np.inf
    return np.asarray(cov)
