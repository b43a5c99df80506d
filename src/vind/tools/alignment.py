"""The transform ``T_ref_est`` that best maps an estimate onto its reference: SE(3) (Umeyama),
yaw-only "SE(2)", optionally with scale, or the first pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike

from vind.geometry import (
    FloatArray,
    matrix_from_quat,
    quat_from_matrix,
    quat_multiply,
)
from vind.tools.association import AssociationMethod, associate
from vind.tools.errors import EvaluationError, check_choice
from vind.tools.trajectory import PoseTrajectory

__all__ = [
    "AlignMethod",
    "Alignment",
    "align_trajectory",
    "fit_alignment",
    "umeyama",
]

AlignMethod = Literal["se3", "se2", "origin", "none"]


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
    check_choice(method, get_args(AlignMethod), "alignment method")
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
