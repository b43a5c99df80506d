"""Position from ranges to beacons at known positions (UWB, radio, acoustic).

Model: beacon ``i`` at ``b_i`` reports ``z_i = scale · ‖x - b_i‖ + bias + noise`` with noise
standard deviation ``σ_i``. :func:`trilaterate` corrects the ranges with the :class:`RangeModel`,
starts from the closed-form linear least-squares solution (:func:`trilaterate_linear`) and
refines it by Gauss–Newton weighted least squares::

    r = z̃ - h(x)                 # residuals of the corrected ranges z̃ = (z - bias)/scale
    J_i = (x - b_i)ᵀ / ‖x - b_i‖  # ∂h_i/∂x
    δ = (Jᵀ W J)⁻¹ Jᵀ W r,  W = diag(1/σ̃_i²),  σ̃ = σ/scale
    P = (Jᵀ W J)⁻¹ · c           # c = 1 ("formal"), σ̂² ("residual") or max(1, σ̂²) ("inflate")

where ``σ̂² = rᵀ W r / (N - n)`` is the a-posteriori variance factor. The geometry's quality is
its GDOP, ``√trace((JᵀJ)⁻¹)`` with unit weights; above ``max_gdop`` the result is flagged
:attr:`TrilaterationStatus.DEGENERATE_GEOMETRY` (the numbers are still reported, with their
large covariance, but ``result.ok`` is ``False``).

Unknowns: ``x, y`` with 2D beacons (needs ``N >= 3``), ``x, y, z`` with 3D beacons (``N >= 4``),
or ``x, y`` with 3D beacons and a known receiver height ``known_z_m`` (``N >= 3``).
Non-finite ranges (dropouts) are ignored.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from vind.errors import GeometryError
from vind.geometry.checks import FloatArray, as_float_array

__all__ = [
    "CovarianceScaling",
    "RangeModel",
    "TrilaterationResult",
    "TrilaterationStatus",
    "trilaterate",
    "trilaterate_linear",
]

NDArrayBool = np.ndarray[tuple[int], np.dtype[np.bool_]]

CovarianceScaling = Literal["formal", "residual", "inflate"]
"""How ``(Jᵀ W J)⁻¹`` is scaled into the reported covariance; see the module docstring."""


class TrilaterationStatus(enum.Enum):
    """Outcome of :func:`trilaterate`."""

    OK = "ok"
    """Converged with acceptable geometry."""
    TOO_FEW_RANGES = "too_few_ranges"
    """Fewer usable ranges than unknowns + 1; position and covariance are NaN."""
    DEGENERATE_GEOMETRY = "degenerate_geometry"
    """Beacons collinear/coplanar with no initial guess to pick a side, or GDOP > max_gdop."""
    NOT_CONVERGED = "not_converged"
    """Gauss–Newton reached ``max_iterations`` without meeting the step tolerance."""


@dataclass(frozen=True, slots=True)
class RangeModel:
    """Systematic range errors: ``measured = scale · true + bias_m``.

    Attributes:
        bias_m: Additive range bias (m); a scalar or one value per beacon.
        scale: Multiplicative range scale (dimensionless, > 0); a scalar or one per beacon.
    """

    bias_m: float | tuple[float, ...] = 0.0
    scale: float | tuple[float, ...] = 1.0

    def __post_init__(self) -> None:
        scale = np.asarray(self.scale, dtype=np.float64)
        bias = np.asarray(self.bias_m, dtype=np.float64)
        if not np.all(np.isfinite(scale)) or np.any(scale <= 0.0):
            raise GeometryError(f"RangeModel.scale: expected positive numbers, got {self.scale!r}")
        if not np.all(np.isfinite(bias)):
            raise GeometryError(f"RangeModel.bias_m: expected finite numbers, got {self.bias_m!r}")

    def true_from_measured(self, ranges_m: FloatArray) -> FloatArray:
        """Corrected ranges ``(measured - bias) / scale`` (m)."""
        out: FloatArray = (ranges_m - np.asarray(self.bias_m)) / np.asarray(self.scale)
        return out


@dataclass(frozen=True, slots=True)
class TrilaterationResult:
    """A position fix from ranges.

    Attributes:
        position_m: Estimated position (m), shape ``(D,)`` with ``D`` the beacons' dimension
            (with ``known_z_m`` the z component is that height).
        covariance_m2: Position covariance (m²), shape ``(D, D)``; zero in z with
            ``known_z_m``; ``inf`` in directions the geometry does not determine.
        residuals_m: Corrected range minus predicted range (m) per beacon, shape ``(N,)``
            (NaN for ignored ranges).
        status: Outcome; see :class:`TrilaterationStatus`.
        gdop: Geometric dilution of precision at the solution (unit weights).
        iterations: Gauss–Newton iterations taken.
        sigma2_hat: A-posteriori variance factor ``rᵀ W r / (N - n)`` (NaN without redundancy).
        used: Mask of the ranges used, shape ``(N,)``.
    """

    position_m: FloatArray
    covariance_m2: FloatArray
    residuals_m: FloatArray
    status: TrilaterationStatus
    gdop: float
    iterations: int
    sigma2_hat: float
    used: NDArrayBool

    @property
    def ok(self) -> bool:
        """Whether the fix is usable (status OK)."""
        return self.status is TrilaterationStatus.OK


def _validate(
    beacons_m: ArrayLike, ranges_m: ArrayLike, known_z_m: float | None
) -> tuple[FloatArray, FloatArray]:
    B = as_float_array(beacons_m, "beacons_m")
    if B.ndim != 2 or B.shape[1] not in (2, 3):
        raise GeometryError(f"beacons_m: expected shape (N, 2) or (N, 3), got {B.shape}")
    try:
        z = np.asarray(ranges_m, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise GeometryError("ranges_m: expected an array of real numbers") from err
    if z.shape != (B.shape[0],):
        raise GeometryError(
            f"ranges_m: expected shape ({B.shape[0]},) like beacons_m, got {z.shape}"
        )
    if known_z_m is not None:
        if B.shape[1] != 3:
            raise GeometryError("known_z_m: expected 3D beacons (N, 3) with a known height")
        if not math.isfinite(known_z_m):
            raise GeometryError(f"known_z_m: expected a finite height (m), got {known_z_m}")
    return B, z


def trilaterate_linear(beacons_m: ArrayLike, ranges_m: ArrayLike) -> FloatArray:
    """Closed-form linear least-squares position (the initial guess of :func:`trilaterate`).

    Subtracting the mean of ``‖x - b_i‖² = r_i²`` over the beacons removes ``‖x‖²`` and leaves
    the linear system ``2 (b_i - b̄)ᵀ x = ‖b_i‖² - mean‖b‖² - (r_i² - mean r²)``, solved by least
    squares (minimum norm in directions the beacons do not span).

    Args:
        beacons_m: Beacon positions (m), shape ``(N, D)``, ``D`` in (2, 3).
        ranges_m: Ranges (m), shape ``(N,)``, finite.

    Returns:
        Position (m), shape ``(D,)``.

    Raises:
        GeometryError: Wrong shapes, non-finite values, or fewer than 2 beacons.
    """
    B, z = _validate(beacons_m, ranges_m, None)
    if not np.all(np.isfinite(z)):
        raise GeometryError("ranges_m: expected finite ranges")
    if B.shape[0] < 2:
        raise GeometryError(f"beacons_m: expected at least 2 beacons, got {B.shape[0]}")
    sq = np.sum(B * B, axis=1)
    A = 2.0 * (B - B.mean(axis=0))
    y = (sq - sq.mean()) - (z * z - np.mean(z * z))
    x, *_ = np.linalg.lstsq(A, y, rcond=None)
    out: FloatArray = x
    return out


def _predict(
    x: FloatArray, B: FloatArray, known_z_m: float | None
) -> tuple[FloatArray, FloatArray]:
    """Predicted ranges ``h (N,)`` and Jacobian ``J (N, n)`` at unknowns ``x``."""
    p = x if known_z_m is None else np.array([x[0], x[1], known_z_m])
    d = p - B
    h = np.linalg.norm(d, axis=1)
    J = d / np.maximum(h, 1e-12)[:, None]
    if known_z_m is not None:
        J = J[:, :2]
    return h, J


def _inverse_or_inf(M: FloatArray) -> FloatArray:
    """``M⁻¹`` for a symmetric PSD ``M``; rows/columns touching its null space are ``inf``."""
    w, V = np.linalg.eigh(M)
    good = w > max(float(w[-1]), 0.0) * 1e-12
    out: FloatArray = (V[:, good] / w[good]) @ V[:, good].T
    if np.all(good):
        return 0.5 * (out + out.T)
    null = np.abs(V[:, ~good]).sum(axis=1) > 1e-9
    out[null, :] = np.inf
    out[:, null] = np.inf
    return out


def trilaterate(
    beacons_m: ArrayLike,
    ranges_m: ArrayLike,
    sigma_m: float | ArrayLike = 0.1,
    *,
    known_z_m: float | None = None,
    initial_guess_m: ArrayLike | None = None,
    range_model: RangeModel = RangeModel(),
    covariance_scaling: CovarianceScaling = "inflate",
    max_gdop: float = 10.0,
    max_iterations: int = 50,
    tol_m: float = 1e-9,
) -> TrilaterationResult:
    """Position fix by Gauss–Newton weighted least squares from a linear initial guess.

    Args:
        beacons_m: Beacon positions (m), shape ``(N, 2)`` or ``(N, 3)``, in the frame the fix is
            wanted in.
        ranges_m: Measured ranges (m), shape ``(N,)``; non-finite values are ignored.
        sigma_m: Range noise standard deviation(s) (m), scalar or ``(N,)``, positive.
        known_z_m: Known receiver height (m) in the beacons' frame (3D beacons only): solve
            for x, y only.
        initial_guess_m: Start of the iteration, shape ``(D,)``; default the linear solution.
            Needed to pick a side when the beacons are collinear (2D) or coplanar (3D).
        range_model: Range bias/scale correction applied before solving.
        covariance_scaling: ``"formal"``, ``"residual"`` or ``"inflate"`` (default; never more
            confident than ``sigma_m`` says).
        max_gdop: Geometries with a larger GDOP are flagged ``DEGENERATE_GEOMETRY``.
        max_iterations: Gauss–Newton iteration limit.
        tol_m: Convergence threshold on the step length (m).

    Returns:
        The fix; check ``result.ok`` (or ``result.status``) before using it.

    Raises:
        GeometryError: Malformed input (shapes, non-finite beacons, non-positive sigma).
    """
    B_all, z_all = _validate(beacons_m, ranges_m, known_z_m)
    n_all, D = B_all.shape
    sig_all = np.broadcast_to(as_float_array(sigma_m, "sigma_m"), (n_all,)).astype(np.float64)
    if np.any(sig_all <= 0.0):
        raise GeometryError(f"sigma_m: expected positive standard deviations, got {sigma_m!r}")
    scale = np.broadcast_to(np.asarray(range_model.scale, dtype=np.float64), (n_all,))
    bias = np.broadcast_to(np.asarray(range_model.bias_m, dtype=np.float64), (n_all,))
    corrected = (z_all - bias) / scale
    used: NDArrayBool = np.isfinite(corrected)
    n_unknown = 2 if (D == 2 or known_z_m is not None) else 3
    residuals = np.full(n_all, np.nan)
    nan_result = TrilaterationResult(
        np.full(D, np.nan),
        np.full((D, D), np.nan),
        residuals,
        TrilaterationStatus.TOO_FEW_RANGES,
        math.inf,
        0,
        math.nan,
        used,
    )
    if int(used.sum()) < n_unknown + 1:
        return nan_result
    B, z = B_all[used], corrected[used]
    W = 1.0 / (sig_all[used] / scale[used]) ** 2
    n = B.shape[0]

    # span of the beacons: collinear (2D) or coplanar (3D) beacons leave a mirror ambiguity
    Bu = B[:, :2] if known_z_m is not None else B
    sv = np.linalg.svd(Bu - Bu.mean(axis=0), compute_uv=False)
    extent = max(float(sv[0]), 1e-300)
    spans = sv.size >= n_unknown and float(sv[n_unknown - 1]) > 1e-9 * extent
    ambiguous = not spans and initial_guess_m is None

    if initial_guess_m is not None:
        x0 = as_float_array(initial_guess_m, "initial_guess_m")
        if x0.shape != (D,):
            raise GeometryError(f"initial_guess_m: expected shape ({D},), got {x0.shape}")
        x = x0[:n_unknown].copy()
    elif known_z_m is not None:
        # horizontal ranges to the beacons at the known height
        horiz2 = np.maximum(z * z - (known_z_m - B[:, 2]) ** 2, 0.0)
        x = trilaterate_linear(B[:, :2], np.sqrt(horiz2))
    else:
        x = trilaterate_linear(B, z)

    def cost(xx: FloatArray) -> float:
        hh, _ = _predict(xx, B, known_z_m)
        rr = z - hh
        return float(rr @ (W * rr))

    iterations = 0
    converged = False
    c = cost(x)
    for iterations in range(1, max_iterations + 1):  # noqa: B007  (read after the loop)
        h, J = _predict(x, B, known_z_m)
        r = z - h
        JW = J.T * W
        H = JW @ J
        g = JW @ r
        try:
            step = np.linalg.solve(H, g)
        except np.linalg.LinAlgError:
            step = np.linalg.lstsq(H, g, rcond=None)[0]
        # step halving keeps Gauss–Newton from overshooting far from the solution
        alpha = 1.0
        while True:
            x_new = x + alpha * step
            c_new = cost(x_new)
            if c_new <= c or alpha < 1e-6:
                break
            alpha *= 0.5
        x, c = x_new, c_new
        if float(np.linalg.norm(alpha * step)) < tol_m:
            converged = True
            break

    h, J = _predict(x, B, known_z_m)
    r = z - h
    residuals[used] = r
    H = (J.T * W) @ J
    cov_u = _inverse_or_inf(H)
    geo = _inverse_or_inf(J.T @ J)
    gdop = float(np.sqrt(np.trace(geo))) if np.all(np.isfinite(geo)) else math.inf
    dof = n - n_unknown
    sigma2_hat = float(r @ (W * r)) / dof if dof > 0 else math.nan
    if covariance_scaling == "residual" and dof > 0:
        cov_u = cov_u * sigma2_hat
    elif covariance_scaling == "inflate" and dof > 0:
        cov_u = cov_u * max(1.0, sigma2_hat)
    elif covariance_scaling not in ("formal", "residual", "inflate"):
        raise GeometryError(
            "covariance_scaling: expected 'formal', 'residual' or 'inflate', got "
            f"{covariance_scaling!r}"
        )

    position = np.empty(D)
    cov = np.zeros((D, D))
    position[:n_unknown] = x
    cov[:n_unknown, :n_unknown] = cov_u
    if known_z_m is not None:
        position[2] = known_z_m

    if ambiguous or gdop > max_gdop:
        status = TrilaterationStatus.DEGENERATE_GEOMETRY
    elif not converged:
        status = TrilaterationStatus.NOT_CONVERGED
    else:
        status = TrilaterationStatus.OK
    return TrilaterationResult(position, cov, residuals, status, gdop, iterations, sigma2_hat, used)
