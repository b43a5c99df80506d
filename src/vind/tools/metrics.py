"""Error metrics of an aligned estimate against its reference: ATE, RPE, mean squared position
error, heading error, and the statistics they report. Formulas in ``docs/tools.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.geometry import (
    FloatArray,
    angle_diff,
    matrix_from_quat,
    quat_conjugate,
    quat_multiply,
    rotation_angle_between,
)
from vind.tools.errors import EvaluationError, check_choice
from vind.tools.trajectory import PoseTrajectory

__all__ = [
    "AteResult",
    "ErrorStats",
    "HeadingResult",
    "RpeResult",
    "RpeUnit",
    "absolute_trajectory_error",
    "heading_error",
    "mean_squared_error",
    "relative_pose_error",
    "squared_position_errors",
]

IntArray = NDArray[np.int64]

RpeUnit = Literal["m", "s"]


# --- statistics -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class ErrorStats:
    """Summary statistics of non-negative errors (the unit of the errors).

    For no errors at all, ``count`` is 0 and every statistic is NaN.
    """

    count: int
    rmse: float
    mean: float
    median: float
    std: float
    min: float
    max: float

    @classmethod
    def of(cls, errors: ArrayLike) -> ErrorStats:
        """Statistics of ``errors`` (any shape, flattened)."""
        e = np.asarray(errors, dtype=np.float64).reshape(-1)
        if e.size == 0:
            nan = math.nan
            return cls(0, nan, nan, nan, nan, nan, nan)
        return cls(
            int(e.size),
            float(np.sqrt(np.mean(e * e))),
            float(np.mean(e)),
            float(np.median(e)),
            float(np.std(e)),
            float(np.min(e)),
            float(np.max(e)),
        )

    def as_dict(self) -> dict[str, float | int]:
        """The statistics as a JSON-friendly dict."""
        return {
            "count": self.count,
            "rmse": self.rmse,
            "mean": self.mean,
            "median": self.median,
            "std": self.std,
            "min": self.min,
            "max": self.max,
        }


# --- metrics --------------------------------------------------------------------------------------


def _paired(estimate: PoseTrajectory, reference: PoseTrajectory, what: str) -> None:
    if len(estimate) != len(reference):
        raise EvaluationError(
            f"{what}: expected paired samples, got {len(estimate)} estimate and "
            f"{len(reference)} reference samples (use associate first)"
        )


@dataclass(frozen=True, eq=False)
class AteResult:
    """Absolute trajectory error of an aligned estimate.

    Attributes:
        stamps_ns: (N,) the paired stamps.
        errors_m: (N,) position error norms ``|p_est - p_ref|`` (m).
        translation: statistics of ``errors_m`` (m).
        rotation_errors_rad: (N,) angle of ``q_ref⁻¹ ⊗ q_est`` (rad), or ``None``.
        rotation: statistics of ``rotation_errors_rad`` (rad), or ``None``.
    """

    stamps_ns: IntArray
    errors_m: FloatArray
    translation: ErrorStats
    rotation_errors_rad: FloatArray | None
    rotation: ErrorStats | None


def absolute_trajectory_error(estimate: PoseTrajectory, reference: PoseTrajectory) -> AteResult:
    """ATE of paired, aligned samples: ``eᵢ = |p_est,i - p_ref,i|``; the orientation error
    ``∠(q_ref,i⁻¹ ⊗ q_est,i)`` too when both have orientations."""
    _paired(estimate, reference, "ATE")
    e = np.linalg.norm(estimate.position_m - reference.position_m, axis=1)
    rot: FloatArray | None = None
    if estimate.q_wxyz is not None and reference.q_wxyz is not None and len(estimate):
        rot = rotation_angle_between(reference.q_wxyz, estimate.q_wxyz).reshape(-1)
    return AteResult(
        estimate.stamps_ns,
        e,
        ErrorStats.of(e),
        rot,
        None if rot is None else ErrorStats.of(rot),
    )


@dataclass(frozen=True, eq=False)
class RpeResult:
    """Relative pose error over pairs of samples a fixed distance or time apart.

    Attributes:
        delta: the separation of the pairs, in ``unit``.
        unit: ``"m"`` (distance travelled along the reference) or ``"s"``.
        pairs: (K, 2) sample indices (i, j) of each pair.
        translation_errors_m: (K,) translation error of each pair (m).
        rotation_errors_rad: (K,) rotation error of each pair (rad), or ``None``.
        translation: statistics (m).
        rotation: statistics (rad), or ``None``.
    """

    delta: float
    unit: RpeUnit
    pairs: IntArray
    translation_errors_m: FloatArray
    rotation_errors_rad: FloatArray | None
    translation: ErrorStats
    rotation: ErrorStats | None


def relative_pose_error(
    estimate: PoseTrajectory, reference: PoseTrajectory, delta: float = 1.0, unit: RpeUnit = "m"
) -> RpeResult:
    """RPE of paired samples: for every sample i, j is the first later sample at least
    ``delta`` metres (along the reference path) or seconds after it, and the pair's error is
    ``E = (T_ref,i⁻¹ T_ref,j)⁻¹ (T_est,i⁻¹ T_est,j)``: translation ``|t(E)|``, rotation ``∠R(E)``.

    Without orientation (either side) the translation error compares world-frame displacements,
    ``|(p_est,j - p_est,i) - (p_ref,j - p_ref,i)|``, which depends on the alignment: pass an
    aligned estimate.

    Raises:
        EvaluationError: unpaired inputs, unknown unit, ``delta`` not > 0.
    """
    _paired(estimate, reference, "RPE")
    check_choice(unit, get_args(RpeUnit), "RPE unit")
    if not (delta > 0.0 and math.isfinite(delta)):
        raise EvaluationError(f"RPE delta: expected a finite number > 0 {unit}, got {delta}")
    n = len(reference)
    if unit == "m":
        d = reference.path_length_m()
        j = np.searchsorted(d, d + delta, side="left")
    else:
        ts = reference.stamps_ns
        j = np.searchsorted(ts, ts + np.int64(round(delta * 1e9)), side="left")
    i = np.flatnonzero(j < n)
    j = j[i]
    pairs = np.column_stack([i, j]).astype(np.int64).reshape(-1, 2)
    pe, pr = estimate.position_m, reference.position_m
    de = pe[j] - pe[i]
    dr = pr[j] - pr[i]
    rot: FloatArray | None = None
    if estimate.q_wxyz is not None and reference.q_wxyz is not None:
        qe, qr = estimate.q_wxyz, reference.q_wxyz
        if i.size:
            # relative motions in the body frame at i: Δ = (R_iᵀ R_j, R_iᵀ (p_j - p_i))
            Re_i = matrix_from_quat(qe[i])
            Rr_i = matrix_from_quat(qr[i])
            te = np.einsum("kba,kb->ka", Re_i, de)
            tr = np.einsum("kba,kb->ka", Rr_i, dr)
            trans = np.linalg.norm(te - tr, axis=1)  # |t(E)| = |R_Δrᵀ (t_Δe - t_Δr)|
            dqe = quat_multiply(quat_conjugate(qe[i]), qe[j])
            dqr = quat_multiply(quat_conjugate(qr[i]), qr[j])
            rot = rotation_angle_between(dqr, dqe).reshape(-1)
        else:
            trans = np.zeros(0)
            rot = np.zeros(0)
    else:
        trans = np.linalg.norm(de - dr, axis=1)
    return RpeResult(
        float(delta),
        unit,
        pairs,
        trans,
        rot,
        ErrorStats.of(trans),
        None if rot is None else ErrorStats.of(rot),
    )


def squared_position_errors(position_m: ArrayLike, truth_m: ArrayLike) -> FloatArray:
    """``|p - p_true|²`` over the last axis (m²): (..., d) inputs → (...) output.

    Averaging over an axis gives a mean squared error: over time for one run, or over Monte
    Carlo runs at each time for an (M, N, d) stack (``np.mean(..., axis=0)``).
    """
    p = np.asarray(position_m, dtype=np.float64)
    g = np.asarray(truth_m, dtype=np.float64)
    if p.shape != g.shape or p.ndim < 1:
        raise EvaluationError(
            f"squared errors: expected estimate and truth of one shape (..., d), got {p.shape} "
            f"and {g.shape}"
        )
    e = p - g
    out: FloatArray = np.sum(e * e, axis=-1)
    return out


def mean_squared_error(estimate: PoseTrajectory, reference: PoseTrajectory) -> float:
    """Mean squared position error of paired samples, ``(1/N) Σ |p_est,i - p_ref,i|²`` (m²)."""
    _paired(estimate, reference, "MSE")
    if len(estimate) == 0:
        return math.nan
    return float(np.mean(squared_position_errors(estimate.position_m, reference.position_m)))


@dataclass(frozen=True, eq=False)
class HeadingResult:
    """Heading (yaw) error of paired samples.

    Attributes:
        errors_rad: (N,) signed ``wrap(ψ_est - ψ_ref)`` in [-π, π) (rad).
        stats: statistics of ``|errors_rad|`` (rad).
    """

    errors_rad: FloatArray
    stats: ErrorStats


def heading_error(estimate: PoseTrajectory, reference: PoseTrajectory) -> HeadingResult:
    """Signed yaw differences ``wrap(ψ_est - ψ_ref)`` (ZYX yaw) of paired samples.

    Raises:
        EvaluationError: unpaired inputs or a side without orientation.
    """
    _paired(estimate, reference, "heading error")
    if len(estimate) == 0:
        return HeadingResult(np.zeros(0), ErrorStats.of([]))
    e = np.asarray(angle_diff(estimate.yaw_rad, reference.yaw_rad), dtype=np.float64)
    return HeadingResult(e, ErrorStats.of(np.abs(e)))
