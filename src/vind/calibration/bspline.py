"""Uniform B-splines of any order: basis matrices, segment lookup and basis derivatives.

A uniform B-spline of order ``k`` (degree ``k - 1``) with knot spacing ``Δt`` and start ``t₀``
is, on segment ``i`` (``t ∈ [t₀ + iΔt, t₀ + (i+1)Δt)``, ``u = (t - t₀)/Δt - i ∈ [0, 1)``), a
blend of the ``k`` control points ``i … i+k-1``::

    x(t) = Σ_s B_s(u) c_{i+s},      B_s(u) = Σ_n M[s, n] uⁿ

with the matrix ``M`` of Qin (2000), as written by Sommer et al. (2020)::

    M[s, n] = C(k-1, n) / (k-1)! · Σ_{l=s}^{k-1} (-1)^{l-s} C(k, l-s) (k-1-l)^{k-1-n}

The cumulative form ``x(t) = c_i + Σ_{j≥1} λ_j(u) (c_{i+j} - c_{i+j-1})`` uses
``λ_j(u) = Σ_{s≥j} B_s(u)`` (matrix :func:`cumulative_basis_matrix`); it is what the SO(3)
spline needs. Time derivatives of order ``d`` are the polynomial derivatives divided by
``Δtᵈ``, so shifting a sensor in time only moves ``u``: every derivative stays analytic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.typing import NDArray

from vind.errors import CalibrationError

__all__ = [
    "UniformGrid",
    "basis_matrix",
    "cumulative_basis_matrix",
    "polynomial_weights",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@cache
def _basis_matrix(order: int) -> FloatArray:
    k = order
    M = np.zeros((k, k))
    for s in range(k):
        for n in range(k):
            acc = 0.0
            for ell in range(s, k):
                acc += (-1) ** (ell - s) * math.comb(k, ell - s) * float(k - 1 - ell) ** (k - 1 - n)
            M[s, n] = math.comb(k - 1, n) / math.factorial(k - 1) * acc
    M.flags.writeable = False
    return M


def basis_matrix(order: int) -> FloatArray:
    """Blending matrix ``M`` (k×k): ``B_s(u) = Σ_n M[s, n] uⁿ`` for control point ``i + s``.

    Args:
        order: spline order ``k`` ≥ 2 (4 = cubic).

    Returns:
        Read-only array of shape ``(k, k)``; rows are control points, columns powers of ``u``.

    Raises:
        CalibrationError: order < 2.
    """
    if order < 2:
        raise CalibrationError(f"spline order: expected an integer ≥ 2, got {order}")
    return _basis_matrix(int(order))


@cache
def _cumulative(order: int) -> FloatArray:
    M = _basis_matrix(order)
    Mc = np.cumsum(M[::-1], axis=0)[::-1].copy()
    Mc.flags.writeable = False
    return Mc


def cumulative_basis_matrix(order: int) -> FloatArray:
    """Cumulative blending matrix: ``λ_j(u) = Σ_{s≥j} B_s(u) = Σ_n Mc[j, n] uⁿ``; ``λ_0 ≡ 1``.

    Args:
        order: spline order ``k`` ≥ 2.

    Returns:
        Read-only array of shape ``(k, k)``.
    """
    basis_matrix(order)  # validates
    return _cumulative(int(order))


def polynomial_weights(M: FloatArray, u: FloatArray, deriv: int, dt_s: float) -> FloatArray:
    """``d^deriv/dt^deriv`` of ``Σ_n M[s, n] uⁿ`` for every row ``s`` and every ``u``.

    Args:
        M: (k, k) blending matrix (rows = weights, columns = powers of ``u``).
        u: (N,) normalised times within their segment.
        deriv: derivative order ≥ 0 with respect to time.
        dt_s: knot spacing Δt (s); ``d/dt = (1/Δt) d/du``.

    Returns:
        (N, k) array of weights (unit s^-deriv).
    """
    k = M.shape[1]
    n = np.arange(k)
    # d^d/du^d uⁿ = n!/(n-d)! u^(n-d) for n ≥ d
    coef = (
        np.array([math.perm(int(p), deriv) if p >= deriv else 0 for p in n], dtype=np.float64)
        / dt_s**deriv
    )
    powers = np.maximum(n - deriv, 0)
    U = u[:, None] ** powers[None, :] * coef[None, :]
    return U @ M.T


@dataclass(frozen=True)
class UniformGrid:
    """Time layout of a uniform spline: start, spacing, segments and order.

    Attributes:
        t0_s: start of segment 0 (s, reference clock, relative to the problem's time origin).
        dt_s: knot spacing Δt (s).
        n_segments: number of segments; the domain is ``[t0, t0 + n_segments Δt]``.
        order: spline order k (4 = cubic).
    """

    t0_s: float
    dt_s: float
    n_segments: int
    order: int

    def __post_init__(self) -> None:
        if not self.dt_s > 0.0:
            raise CalibrationError(f"knot spacing: expected a positive time (s), got {self.dt_s}")
        if self.n_segments < 1:
            raise CalibrationError(f"spline: expected at least one segment, got {self.n_segments}")
        basis_matrix(self.order)

    @staticmethod
    def covering(t_start_s: float, t_end_s: float, dt_s: float, order: int) -> UniformGrid:
        """The grid whose domain starts at ``t_start_s`` and covers ``t_end_s``."""
        if not t_end_s > t_start_s:
            raise CalibrationError(
                f"spline domain: expected an end after the start, got [{t_start_s}, {t_end_s}] s"
            )
        n = max(1, math.ceil((t_end_s - t_start_s) / dt_s - 1e-9))
        return UniformGrid(t_start_s, dt_s, n, order)

    @property
    def n_control(self) -> int:
        """Number of control points: ``n_segments + order - 1``."""
        return self.n_segments + self.order - 1

    @property
    def t_end_s(self) -> float:
        return self.t0_s + self.n_segments * self.dt_s

    def control_times_s(self) -> FloatArray:
        """Centre of each control point's support (s), a natural place to initialise it."""
        j = np.arange(self.n_control, dtype=np.float64)
        return self.t0_s + (j - (self.order - 2) / 2.0) * self.dt_s

    def locate(self, t_s: FloatArray) -> tuple[IntArray, FloatArray]:
        """Segment index and normalised time of each time.

        Times outside the domain use the first or last segment with ``u`` outside [0, 1)
        (polynomial extrapolation, smooth), so a cost stays continuous when a time offset moves
        a sample across the border.

        Args:
            t_s: (N,) times (s).

        Returns:
            ``(segment (N,) int, u (N,) float)``.
        """
        x = (np.asarray(t_s, dtype=np.float64) - self.t0_s) / self.dt_s
        seg = np.clip(np.floor(x).astype(np.intp), 0, self.n_segments - 1)
        return seg, x - seg
