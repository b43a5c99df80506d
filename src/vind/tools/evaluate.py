"""PoseTrajectory evaluation against a reference: association, alignment and error metrics.

Pure numpy (and scipy's χ² quantiles); no I/O. The metrics and their formulas are in
``docs/tools.md``. The usual pipeline is :func:`evaluate`; its steps are public too:

1. :func:`associate` pairs each estimate sample with the reference at the same time — the
   nearest reference sample, or the reference interpolated (linearly for positions, by slerp for
   orientations) at the estimate's stamp;
2. :func:`fit_alignment` finds the transform ``T_ref_est`` (SE(3), yaw-only "SE(2)", optionally
   with scale, or the first pose) that best maps the estimate onto the reference;
3. :func:`absolute_trajectory_error`, :func:`relative_pose_error`, :func:`mean_squared_error`,
   :func:`heading_error` compare the aligned estimate with the reference; :func:`nees_test`
   checks a filter's covariance against its actual errors.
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
    quat_from_matrix,
    quat_multiply,
    quat_slerp,
    rotation_angle_between,
)
from vind.tools.errors import EvaluationError
from vind.tools.trajectory import PoseTrajectory

__all__ = [
    "AlignMethod",
    "Alignment",
    "Association",
    "AssociationMethod",
    "AteResult",
    "ErrorStats",
    "Evaluation",
    "HeadingResult",
    "NeesResult",
    "RpeResult",
    "RpeUnit",
    "absolute_trajectory_error",
    "align_trajectory",
    "associate",
    "covariance_from_sigmas",
    "evaluate",
    "fit_alignment",
    "heading_error",
    "mean_squared_error",
    "nees",
    "nees_test",
    "relative_pose_error",
    "squared_position_errors",
    "umeyama",
]

AlignMethod = Literal["se3", "se2", "origin", "none"]
AssociationMethod = Literal["interpolate", "nearest"]
RpeUnit = Literal["m", "s"]

IntArray = NDArray[np.int64]


def _label(t: PoseTrajectory, default: str) -> str:
    return t.name or default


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


# --- association ----------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Association:
    """An estimate and the reference paired sample by sample.

    Attributes:
        estimate: the estimate samples that found a reference (their own stamps).
        reference: the reference at those samples (same stamps as ``estimate``), interpolated
            or taken from the nearest reference sample; ``q_wxyz`` is ``None`` if the reference
            has no orientation.
        estimate_index: (M,) indices of the paired samples in the full estimate.
        dt_s: (M,) time from each estimate sample to the nearest reference sample used (s).
        method: ``"interpolate"`` or ``"nearest"``.
        max_dt_s: the tolerance used (s).
        time_offset_s: added to the estimate's stamps before pairing (s).
    """

    estimate: PoseTrajectory
    reference: PoseTrajectory
    estimate_index: IntArray
    dt_s: FloatArray
    method: AssociationMethod
    max_dt_s: float
    time_offset_s: float

    def __len__(self) -> int:
        return len(self.estimate)


def _check_choice(value: str, choices: tuple[str, ...], what: str) -> None:
    if value not in choices:
        raise EvaluationError(f"{what}: expected one of {', '.join(choices)}, got {value!r}")


def associate(
    estimate: PoseTrajectory,
    reference: PoseTrajectory,
    *,
    method: AssociationMethod = "interpolate",
    max_dt_s: float = 0.05,
    time_offset_s: float = 0.0,
) -> Association:
    """Pairs each estimate sample with the reference at the same time.

    The estimate's stamps are first put on the reference clock: ``t = t_est + time_offset_s``.
    No reference sample further than ``max_dt_s`` from ``t`` is ever used:

    - ``"nearest"``: the reference sample nearest to ``t``, if within ``max_dt_s``;
    - ``"interpolate"``: the reference linearly interpolated (positions) and slerped
      (orientations) between the two samples that bracket ``t``, if both are within
      ``max_dt_s`` of ``t`` (an exact stamp match needs no neighbour). The reference is never
      extrapolated, and gaps longer than ``2 max_dt_s`` are not bridged.

    Args:
        estimate: the estimated trajectory.
        reference: the reference (ground truth).
        method: ``"interpolate"`` or ``"nearest"``.
        max_dt_s: tolerance (s), ≥ 0.
        time_offset_s: estimate-to-reference clock offset (s).

    Returns:
        The pairs, in the estimate's order.

    Raises:
        EvaluationError: an unknown method, a negative tolerance, or no pair at all (the message
            gives both time spans: the usual cause is a different clock base).
    """
    _check_choice(method, get_args(AssociationMethod), "association method")
    if not (max_dt_s >= 0.0 and math.isfinite(max_dt_s)):
        raise EvaluationError(f"max_dt_s: expected a finite number ≥ 0 s, got {max_dt_s}")
    est_name = _label(estimate, "estimate")
    if len(reference) == 0 or len(estimate) == 0:
        raise EvaluationError(
            f"cannot associate {est_name} ({len(estimate)} samples) with "
            f"{_label(reference, 'the reference')} ({len(reference)} samples)"
        )
    offset_ns = round(time_offset_s * 1e9)
    max_ns = round(max_dt_s * 1e9)
    t = estimate.stamps_ns + np.int64(offset_ns)
    tr = reference.stamps_ns
    n = tr.shape[0]
    j = np.searchsorted(tr, t, side="left")  # tr[j-1] < t <= tr[j]
    hi = np.minimum(j, n - 1)
    lo = np.maximum(j - 1, 0)
    exact = tr[hi] == t
    lo = np.where(exact, hi, lo)
    before = t - tr[lo]  # ≥ 0 where j > 0
    after = tr[hi] - t  # ≥ 0 where j < n
    if method == "nearest":
        use_hi = (j < n) & ((j == 0) | (after <= before))
        pick = np.where(use_hi, hi, lo)
        dt = np.abs(tr[pick] - t)
        ok = dt <= max_ns
        idx = np.flatnonzero(ok)
        pos = reference.position_m[pick[idx]]
        q = None if reference.q_wxyz is None else reference.q_wxyz[pick[idx]]
        dt_s = dt[idx].astype(np.float64) * 1e-9
    else:
        inside = exact | ((j > 0) & (j < n))
        ok = inside & (np.abs(before) <= max_ns) & (np.abs(after) <= max_ns)
        idx = np.flatnonzero(ok)
        lo_i, hi_i = lo[idx], hi[idx]
        span = (tr[hi_i] - tr[lo_i]).astype(np.float64)
        frac = np.divide(
            (t[idx] - tr[lo_i]).astype(np.float64), span, out=np.zeros_like(span), where=span > 0
        )
        p0, p1 = reference.position_m[lo_i], reference.position_m[hi_i]
        pos = p0 + frac[:, None] * (p1 - p0)
        q = None
        if reference.q_wxyz is not None:
            q = quat_slerp(reference.q_wxyz[lo_i], reference.q_wxyz[hi_i], frac).reshape(-1, 4)
        dt_s = np.minimum(before[idx], after[idx]).astype(np.float64) * 1e-9
    if idx.size == 0:
        est_span = f"{estimate.stamps_ns[0] * 1e-9:.3f}..{estimate.stamps_ns[-1] * 1e-9:.3f} s"
        ref_span = f"{tr[0] * 1e-9:.3f}..{tr[-1] * 1e-9:.3f} s"
        raise EvaluationError(
            f"no sample of {est_name} (stamps {est_span}, time offset {time_offset_s:g} s) has "
            f"reference data within {max_dt_s:g} s ({_label(reference, 'reference')} spans "
            f"{ref_span}, method {method}); are the clocks on the same base?"
        )
    est = estimate.subset(idx)
    ref = PoseTrajectory(est.stamps_ns, pos, q, reference.name)
    return Association(est, ref, idx.astype(np.int64), dt_s, method, max_dt_s, time_offset_s)


# --- alignment ------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Alignment:
    """A similarity transform ``T_ref_est`` mapping estimate poses into the reference frame:
    ``p_ref = s R p_est + t``, ``q_ref = q(R) ⊗ q_est``.

    Attributes:
        method: how it was found (``"se3"``, ``"se2"``, ``"origin"``, ``"none"``).
        rotation: (3, 3) ``R_ref_est``.
        translation_m: (3,) ``t_ref_est`` (m).
        scale: ``s`` (1 unless fitted with scale).
        samples: number of paired samples it was fitted on.
    """

    method: AlignMethod
    rotation: FloatArray
    translation_m: FloatArray
    scale: float = 1.0
    samples: int = 0

    @classmethod
    def identity(cls, samples: int = 0) -> Alignment:
        """The identity (method ``"none"``)."""
        return cls("none", np.eye(3), np.zeros(3), 1.0, samples)

    @property
    def matrix(self) -> FloatArray:
        """(4, 4) homogeneous ``[[s R, t], [0, 1]]``."""
        M = np.eye(4)
        M[:3, :3] = self.scale * self.rotation
        M[:3, 3] = self.translation_m
        return M

    @property
    def yaw_rad(self) -> float:
        """The heading of ``R_ref_est`` (rad): its ZYX yaw."""
        return math.atan2(float(self.rotation[1, 0]), float(self.rotation[0, 0]))

    def apply_points(self, points_m: ArrayLike) -> FloatArray:
        """Maps (..., 3) points: ``s R p + t``."""
        p = np.asarray(points_m, dtype=np.float64)
        out: FloatArray = self.scale * p @ self.rotation.T + self.translation_m
        return out

    def apply(self, trajectory: PoseTrajectory) -> PoseTrajectory:
        """The trajectory expressed in the reference frame."""
        q = trajectory.q_wxyz
        if q is not None and len(trajectory):
            q = quat_multiply(quat_from_matrix(self.rotation, None), q).reshape(-1, 4)
        return PoseTrajectory(
            trajectory.stamps_ns, self.apply_points(trajectory.position_m), q, trajectory.name
        )

    def apply_covariance(self, covariance: ArrayLike) -> FloatArray:
        """Maps (..., 3, 3) position covariances: ``s² R P Rᵀ``."""
        P = np.asarray(covariance, dtype=np.float64)
        R = self.rotation
        out: FloatArray = self.scale**2 * (R @ P @ R.T)
        return out

    def as_dict(self) -> dict[str, object]:
        """JSON-friendly: method, samples, scale, rotation (row-major), translation, yaw."""
        return {
            "method": self.method,
            "samples": self.samples,
            "scale": self.scale,
            "rotation": self.rotation.tolist(),
            "translation_m": self.translation_m.tolist(),
            "yaw_deg": math.degrees(self.yaw_rad),
        }


def umeyama(
    source: ArrayLike, target: ArrayLike, *, with_scale: bool = False
) -> tuple[FloatArray, FloatArray, float]:
    """Least-squares similarity between point sets (Umeyama 1991; Horn's closed form).

    Minimises ``Σᵢ |yᵢ - (s R xᵢ + t)|²`` over rotations ``R`` (det +1), translations ``t``
    and, if ``with_scale``, the scale ``s > 0`` (else ``s = 1``).

    Args:
        source: (N, d) points ``xᵢ``.
        target: (N, d) points ``yᵢ``.
        with_scale: fit the scale too.

    Returns:
        ``(R (d, d), t (d,), s)``.

    Raises:
        EvaluationError: shapes differ, fewer than 2 points, non-finite values, or (with
            scale) source points all equal.
    """
    X = np.asarray(source, dtype=np.float64)
    Y = np.asarray(target, dtype=np.float64)
    if X.ndim != 2 or X.shape != Y.shape:
        raise EvaluationError(
            f"umeyama: expected source and target of one shape (N, d), got {X.shape} and {Y.shape}"
        )
    n, d = X.shape
    need = 2 if d > 1 else 1
    if n < need:
        raise EvaluationError(f"umeyama: expected at least {need} point pairs in {d}-D, got {n}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(Y))):
        raise EvaluationError("umeyama: expected finite points")
    mu_x, mu_y = X.mean(axis=0), Y.mean(axis=0)
    Xc, Yc = X - mu_x, Y - mu_y
    Sigma = Yc.T @ Xc / n  # cross-covariance Σ_yx
    U, D, Vt = np.linalg.svd(Sigma)
    S = np.eye(d)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0.0:
        S[-1, -1] = -1.0  # reflection → rotation
    R = U @ S @ Vt
    s = 1.0
    if with_scale:
        var_x = float(np.mean(np.sum(Xc * Xc, axis=1)))
        if var_x <= 0.0:
            raise EvaluationError("umeyama: cannot fit a scale: the source points are all equal")
        s = float(np.trace(np.diag(D) @ S)) / var_x  # s = tr(D S) / σ²_x
    t = mu_y - s * R @ mu_x
    return R, t, s


def _yaw_only(
    X: FloatArray, Y: FloatArray, with_scale: bool
) -> tuple[FloatArray, FloatArray, float]:
    """Least-squares ``Y ≈ s Rz(ψ) X + t`` with a rotation about z only (4 DoF, + scale)."""
    mu_x, mu_y = X.mean(axis=0), Y.mean(axis=0)
    Xc, Yc = X - mu_x, Y - mu_y
    # the z components do not depend on ψ: ψ maximises Σ ⟨y_xy, R2 x_xy⟩ (2-D Umeyama)
    R2, _, _ = umeyama(Xc[:, :2], Yc[:, :2])
    R = np.eye(3)
    R[:2, :2] = R2
    s = 1.0
    if with_scale:
        var_x = float(np.sum(Xc * Xc))
        if var_x <= 0.0:
            raise EvaluationError("se2 alignment: cannot fit a scale: the points are all equal")
        s = float(np.sum(Yc * (Xc @ R.T))) / var_x  # s = Σ⟨y, R x⟩ / Σ|x|²
    t = mu_y - s * R @ mu_x
    return R, t, s


def fit_alignment(
    estimate: PoseTrajectory,
    reference: PoseTrajectory,
    method: AlignMethod = "se3",
    *,
    with_scale: bool = False,
    n_samples: int | None = None,
) -> Alignment:
    """The transform ``T_ref_est`` that best maps paired estimate samples onto the reference.

    Args:
        estimate: paired estimate samples (e.g. ``associate(...).estimate``).
        reference: the reference at the same samples.
        method: ``"se3"`` (rotation + translation, Umeyama), ``"se2"`` (rotation about z only
            plus a 3-D translation: 4 DoF, for planar robots and gravity-aware estimators),
            ``"origin"`` (the first estimate pose onto the first reference pose; positions only
            if either has no orientation) or ``"none"``.
        with_scale: also fit a scale (``se3``/``se2`` only): a Sim(3) / 4-DoF+scale fit.
        n_samples: fit on the first ``n_samples`` pairs only (default all).

    Raises:
        EvaluationError: unknown method, unpaired inputs, scale with ``origin``, too few pairs.
    """
    _check_choice(method, get_args(AlignMethod), "alignment method")
    if len(estimate) != len(reference):
        raise EvaluationError(
            f"alignment: expected paired samples, got {len(estimate)} estimate and "
            f"{len(reference)} reference samples (use associate first)"
        )
    n = len(estimate) if n_samples is None else min(int(n_samples), len(estimate))
    if n < 1:
        raise EvaluationError(f"alignment: expected at least one pair, got {n}")
    if with_scale and method in ("origin", "none"):
        raise EvaluationError(f"alignment: a scale can be fitted with se3 or se2, not {method}")
    X, Y = estimate.position_m[:n], reference.position_m[:n]
    if method == "none":
        return Alignment.identity(n)
    if method == "origin":
        if estimate.q_wxyz is not None and reference.q_wxyz is not None:
            # T_ref_est = T_ref0 · T_est0⁻¹
            R = matrix_from_quat(reference.q_wxyz[0]) @ matrix_from_quat(estimate.q_wxyz[0]).T
        else:
            R = np.eye(3)
        return Alignment("origin", R, Y[0] - R @ X[0], 1.0, n)
    if method == "se3":
        if n < 3:
            raise EvaluationError(f"se3 alignment: expected at least 3 pairs, got {n}")
        R, t, s = umeyama(X, Y, with_scale=with_scale)
    else:
        if n < 2:
            raise EvaluationError(f"se2 alignment: expected at least 2 pairs, got {n}")
        R, t, s = _yaw_only(X, Y, with_scale)
    return Alignment(method, R, t, s, n)


def align_trajectory(
    estimate: PoseTrajectory,
    reference: PoseTrajectory,
    method: AlignMethod = "se3",
    *,
    with_scale: bool = False,
    association: AssociationMethod = "interpolate",
    max_dt_s: float = 0.05,
    time_offset_s: float = 0.0,
) -> tuple[PoseTrajectory, Alignment]:
    """The whole estimate expressed in the reference frame, and the alignment used.

    Pairs the samples (:func:`associate`), fits the alignment on the pairs
    (:func:`fit_alignment`) and applies it to every estimate sample. ``method="none"`` returns
    the estimate unchanged without pairing.
    """
    if method == "none":
        return estimate, Alignment.identity()
    pairs = associate(
        estimate, reference, method=association, max_dt_s=max_dt_s, time_offset_s=time_offset_s
    )
    al = fit_alignment(pairs.estimate, pairs.reference, method, with_scale=with_scale)
    return al.apply(estimate), al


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
    _check_choice(unit, get_args(RpeUnit), "RPE unit")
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


# --- consistency ----------------------------------------------------------------------------------


def covariance_from_sigmas(sigmas: ArrayLike) -> FloatArray:
    """(..., d) standard deviations → (..., d, d) diagonal covariances (no correlation)."""
    s = np.asarray(sigmas, dtype=np.float64)
    out: FloatArray = s[..., :, None] * np.eye(s.shape[-1]) * s[..., None, :]
    return out


def nees(error: ArrayLike, covariance: ArrayLike) -> FloatArray:
    """Normalised estimation error squared, ``εᵢ = eᵢᵀ Pᵢ⁻¹ eᵢ``.

    Args:
        error: (..., d) estimate minus truth.
        covariance: (..., d, d) the estimate's covariances (symmetric positive definite).

    Returns:
        (...) the NEES of each sample (χ²-distributed with d degrees of freedom for a
        consistent estimator).

    Raises:
        EvaluationError: shapes do not match or a covariance is not positive definite.
    """
    e = np.asarray(error, dtype=np.float64)
    P = np.asarray(covariance, dtype=np.float64)
    if e.ndim < 1 or P.shape != (*e.shape, e.shape[-1]):
        raise EvaluationError(
            f"NEES: expected errors (..., d) and covariances (..., d, d), got {e.shape} and "
            f"{P.shape}"
        )
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError as err:
        raise EvaluationError("NEES: a covariance is not positive definite") from err
    # ε = |L⁻¹ e|² with P = L Lᵀ
    z = np.linalg.solve(L, e[..., None])[..., 0]
    out: FloatArray = np.sum(z * z, axis=-1)
    return out


@dataclass(frozen=True, eq=False)
class NeesResult:
    """A χ² consistency test of an estimator's covariance.

    Attributes:
        values: the NEES of each sample (shape of the inputs' leading dimensions).
        dof: degrees of freedom d of each sample.
        mean: average NEES ε̄ (d for a consistent estimator).
        lower: lower bound of the two-sided ``confidence`` interval of ε̄.
        upper: upper bound of that interval.
        fraction_inside: fraction of samples whose NEES lies in the two-sided ``confidence``
            interval of χ²(d) (≈ ``confidence`` when consistent).
        confidence: the confidence level of the intervals.
    """

    values: FloatArray
    dof: int
    mean: float
    lower: float
    upper: float
    fraction_inside: float
    confidence: float

    @property
    def consistent(self) -> bool:
        """Whether the average NEES lies within its interval."""
        return self.lower <= self.mean <= self.upper

    def as_dict(self) -> dict[str, float | int | bool]:
        """JSON-friendly summary (without the per-sample values)."""
        return {
            "samples": int(self.values.size),
            "dof": self.dof,
            "mean": self.mean,
            "lower": self.lower,
            "upper": self.upper,
            "fraction_inside": self.fraction_inside,
            "confidence": self.confidence,
            "consistent": self.consistent,
        }


def nees_test(
    estimate_m: ArrayLike,
    covariance: ArrayLike,
    truth_m: ArrayLike,
    *,
    confidence: float = 0.95,
) -> NeesResult:
    """χ² test of estimates against truth given their covariances.

    The K samples' NEES (over every leading dimension: time, or Monte Carlo runs × time) are
    averaged; if the estimator is consistent and the samples independent, ``K ε̄ ~ χ²(K d)``,
    so ε̄ lies in ``[χ²⁻¹((1-c)/2; K d), χ²⁻¹((1+c)/2; K d)] / K`` with probability c. The errors
    of one filter run are correlated in time, which makes this interval optimistic (too
    narrow); average over independent runs when the test matters.

    Args:
        estimate_m: (..., d) estimates.
        covariance: (..., d, d) their covariances.
        truth_m: (..., d) true values.
        confidence: c in (0, 1).

    Raises:
        EvaluationError: shapes, a covariance not positive definite, c outside (0, 1), no
            sample.
    """
    from scipy.stats import chi2

    if not 0.0 < confidence < 1.0:
        raise EvaluationError(f"NEES confidence: expected a number in (0, 1), got {confidence}")
    x = np.asarray(estimate_m, dtype=np.float64)
    g = np.asarray(truth_m, dtype=np.float64)
    if x.shape != g.shape:
        raise EvaluationError(
            f"NEES: expected estimates and truth of one shape, got {x.shape} and {g.shape}"
        )
    values = nees(x - g, covariance)
    k = int(values.size)
    if k == 0:
        raise EvaluationError("NEES: expected at least one sample, got none")
    d = int(x.shape[-1])
    lo_q, hi_q = (1.0 - confidence) / 2.0, (1.0 + confidence) / 2.0
    mean = float(np.mean(values))
    lower = float(chi2.ppf(lo_q, k * d)) / k
    upper = float(chi2.ppf(hi_q, k * d)) / k
    a, b = float(chi2.ppf(lo_q, d)), float(chi2.ppf(hi_q, d))
    inside = float(np.mean((values >= a) & (values <= b)))
    return NeesResult(values, d, mean, lower, upper, inside, confidence)


# --- the pipeline ---------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Evaluation:
    """An estimate evaluated against a reference (see :func:`evaluate`).

    Attributes:
        name: the estimate's name.
        association: the paired samples (raw estimate, reference).
        alignment: ``T_ref_est`` fitted on the pairs.
        aligned: the paired estimate samples in the reference frame.
        ate: absolute trajectory error.
        rpe: relative pose error.
        mse_m2: mean squared position error (m²).
        heading: heading error, or ``None`` if a side has no orientation.
    """

    name: str
    association: Association
    alignment: Alignment
    aligned: PoseTrajectory
    ate: AteResult
    rpe: RpeResult
    mse_m2: float
    heading: HeadingResult | None

    @property
    def reference(self) -> PoseTrajectory:
        """The reference at the paired samples."""
        return self.association.reference

    def as_dict(self) -> dict[str, object]:
        """JSON-friendly summary (statistics only, no per-sample arrays)."""
        a = self.association
        return {
            "name": self.name,
            "association": {
                "method": a.method,
                "max_dt_s": a.max_dt_s,
                "time_offset_s": a.time_offset_s,
                "paired": len(a),
            },
            "alignment": self.alignment.as_dict(),
            "ate_m": self.ate.translation.as_dict(),
            "ate_rotation_rad": None if self.ate.rotation is None else self.ate.rotation.as_dict(),
            "rpe": {
                "delta": self.rpe.delta,
                "unit": self.rpe.unit,
                "translation_m": self.rpe.translation.as_dict(),
                "rotation_rad": None if self.rpe.rotation is None else self.rpe.rotation.as_dict(),
            },
            "mse_m2": self.mse_m2,
            "heading_rad": None if self.heading is None else self.heading.stats.as_dict(),
        }


def evaluate(
    estimate: PoseTrajectory,
    reference: PoseTrajectory,
    *,
    align: AlignMethod = "se3",
    with_scale: bool = False,
    association: AssociationMethod = "interpolate",
    max_dt_s: float = 0.05,
    time_offset_s: float = 0.0,
    rpe_delta: float = 1.0,
    rpe_unit: RpeUnit = "m",
    n_align: int | None = None,
) -> Evaluation:
    """Pairs, aligns and compares an estimate with a reference.

    Args:
        estimate: the estimated trajectory.
        reference: the reference (ground truth).
        align: alignment method (see :func:`fit_alignment`).
        with_scale: fit a scale in the alignment too.
        association: ``"interpolate"`` or ``"nearest"`` (see :func:`associate`).
        max_dt_s: association tolerance (s).
        time_offset_s: added to the estimate's stamps (s).
        rpe_delta: RPE pair separation, in ``rpe_unit``.
        rpe_unit: ``"m"`` or ``"s"``.
        n_align: fit the alignment on the first ``n_align`` pairs only.

    Raises:
        EvaluationError: see :func:`associate`, :func:`fit_alignment`.
    """
    pairs = associate(
        estimate, reference, method=association, max_dt_s=max_dt_s, time_offset_s=time_offset_s
    )
    al = fit_alignment(
        pairs.estimate, pairs.reference, align, with_scale=with_scale, n_samples=n_align
    )
    aligned = al.apply(pairs.estimate)
    ref = pairs.reference
    heading = None
    if aligned.has_orientation and ref.has_orientation:
        heading = heading_error(aligned, ref)
    return Evaluation(
        estimate.name,
        pairs,
        al,
        aligned,
        absolute_trajectory_error(aligned, ref),
        relative_pose_error(aligned, ref, rpe_delta, rpe_unit),
        mean_squared_error(aligned, ref),
        heading,
    )
