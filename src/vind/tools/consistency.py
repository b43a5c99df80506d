"""Filter consistency: the normalised estimation error squared (NEES) of a filter's covariance
against its actual errors, and its χ² test.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from vind.geometry import (
    FloatArray,
)
from vind.tools.errors import EvaluationError

__all__ = [
    "NeesResult",
    "covariance_from_sigmas",
    "nees",
    "nees_test",
]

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
