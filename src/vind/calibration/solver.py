"""Levenberg–Marquardt on the block-banded calibration problem.

Nielsen's damping update (Madsen, Nielsen & Tingleff 2004, "Methods for non-linear least
squares problems"): Marquardt scaling ``(H + λ diag(H)) δ = -g``, gain ratio
``ρ = (F(x) - F(x ⊕ δ)) / (L(0) - L(δ))`` with ``L(0) - L(δ) = -gᵀδ + λ δᵀ D δ``;
on success ``λ ← λ · max(1/3, 1 - (2ρ - 1)³)``, on failure ``λ ← λ ν, ν ← 2ν``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from vind.calibration.normal import NormalEquations, SolveFailed

__all__ = ["LMOutcome", "StepInfo", "levenberg_marquardt"]

FloatArray = NDArray[np.float64]
X = TypeVar("X")


@dataclass(frozen=True)
class StepInfo:
    """Progress of one Levenberg–Marquardt iteration (what the progress callback receives).

    Attributes:
        stage: which fit, e.g. ``"init"``, ``"cv dt=0.100s"``, ``"final dt=0.050s"``.
        iteration: iteration number within the fit, from 1.
        cost: objective after the iteration.
        step_norm: norm of the tried step.
        damping: λ after the iteration.
        accepted: whether the step was accepted.
    """

    stage: str
    iteration: int
    cost: float
    step_norm: float
    damping: float
    accepted: bool


ProgressCallback = Callable[[StepInfo], None]


@dataclass(frozen=True)
class LMOutcome(Generic[X]):
    """Result of a Levenberg–Marquardt run.

    Attributes:
        x: final state.
        cost: final objective.
        initial_cost: objective at the start.
        iterations: iterations run.
        converged: the relative decrease fell below the tolerance (else: iteration limit).
        normal: normal equations at the final state.
    """

    x: X
    cost: float
    initial_cost: float
    iterations: int
    converged: bool
    normal: NormalEquations


def _damping_diagonal(neq: NormalEquations) -> tuple[FloatArray, FloatArray]:
    D_s, D_c = neq.diagonal()
    top = max(float(D_s.max(initial=0.0)), float(D_c.max(initial=0.0)), 1e-300)
    floor = 1e-9 * top
    return np.maximum(D_s, floor), np.maximum(D_c, floor)


def levenberg_marquardt(
    x0: X,
    linearize: Callable[[X], NormalEquations],
    cost: Callable[[X], float],
    retract: Callable[[X, FloatArray, FloatArray], X],
    *,
    max_iterations: int = 30,
    rel_tolerance: float = 1e-7,
    initial_damping: float = 1e-4,
    cal_step_tolerance: float = 0.0,
    stage: str = "",
    progress: ProgressCallback | None = None,
) -> LMOutcome[X]:
    """Minimise ``cost`` from ``x0``.

    Args:
        x0: initial state (opaque).
        linearize: normal equations (with ``cost`` filled in) at a state.
        cost: objective at a state (cheaper than ``linearize``).
        retract: state moved by (δ_spline, δ_cal).
        max_iterations: iteration limit (tried steps, accepted or not).
        rel_tolerance: stop when an accepted step lowers the cost by less than this fraction.
        initial_damping: λ₀ (relative to diag(H)).
        cal_step_tolerance: also stop when an accepted step lowers the cost by less than
            100 × ``rel_tolerance`` (relative) and moves no calibration parameter by more than
            this — the trajectory may still creep along directions that are nearly free
            (low-frequency position modes known only through accelerations), which change
            neither the cost nor the calibration.
        stage: name passed to ``progress``.
        progress: called after every iteration.

    Returns:
        An :class:`LMOutcome`.
    """
    x = x0
    neq = linearize(x)
    F = neq.cost
    F0 = F
    lam = initial_damping
    nu = 2.0
    converged = False
    it = 0
    while it < max_iterations:
        it += 1
        D_s, D_c = _damping_diagonal(neq)
        try:
            d_s, d_c = neq.solve(lam, D_s, D_c)
        except SolveFailed:
            lam *= nu
            nu *= 2.0
            if progress is not None:
                progress(StepInfo(stage, it, F, 0.0, lam, False))
            continue
        step = float(math.sqrt(d_s @ d_s + d_c @ d_c))
        x_new = retract(x, d_s, d_c)
        F_new = cost(x_new)
        g = np.concatenate([neq.g_spline(), neq.g_c])
        d = np.concatenate([d_s, d_c])
        pred = float(-(g @ d) + lam * (d * np.concatenate([D_s, D_c])) @ d)
        rho = (F - F_new) / pred if pred > 0 else -1.0
        accepted = math.isfinite(F_new) and rho > 0
        if accepted:
            decrease = F - F_new
            x = x_new
            lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
            neq = linearize(x)
            F = neq.cost
            if progress is not None:
                progress(StepInfo(stage, it, F, step, lam, True))
            if decrease <= rel_tolerance * max(F, 1e-300):
                converged = True
                break
            if (
                cal_step_tolerance > 0.0
                and decrease <= 100.0 * rel_tolerance * max(F, 1e-300)
                and float(np.max(np.abs(d_c), initial=0.0)) <= cal_step_tolerance
            ):
                converged = True
                break
        else:
            lam *= nu
            nu *= 2.0
            if progress is not None:
                progress(StepInfo(stage, it, F, step, lam, False))
            if lam > 1e16:
                converged = True  # no descent direction left: at a minimum to rounding
                break
    return LMOutcome(x, F, F0, it, converged, neq)
