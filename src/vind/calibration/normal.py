"""Normal equations of the spline problem: a banded spline block with a dense border.

Ordering the unknowns as ``x = [spline (n_s) | calibration (n_c)]``, every residual touches
``k`` consecutive control points (6k contiguous spline parameters) and its sensor's calibration
block, so the Gauss–Newton matrix is::

    H = [ A   B ]     A: (n_s × n_s) banded, upper bandwidth u = 6k - 1
        [ Bᵀ  C ]     B: (n_s × n_c) dense, C: (n_c × n_c) dense, n_c ≪ n_s

Accumulation (vectorised): the whitened rows ``[J_spline | J_cal | r]`` of one sensor are laid
out per segment in a padded array and multiplied once per segment
(``G_s = Σ_rows [J|r]ᵀ [J|r]``), which gives the segment's blocks of A, B, C, the gradient and
the cost in one batched product; the blocks are then scattered with ``bincount``.

Solution with damping ``D`` (Levenberg–Marquardt) by the Schur complement::

    (A + λD_A) X = B,  (A + λD_A) y = g_s          banded Cholesky (compiled, O(n u²))
    S = C + λD_C - Bᵀ X                             dense, n_c × n_c
    S δ_c = -(g_c - Bᵀ y),   δ_s = -y - X δ_c
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve

from vind.calibration._kernels import banded_cholesky, banded_solve
from vind.calibration.trajectory import PARAMS_PER_CONTROL

__all__ = ["NormalEquations", "SegmentProducts", "SolveFailed", "segment_products"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


class SolveFailed(ArithmeticError):
    """The damped system was not positive definite (raise the damping)."""


@dataclass(frozen=True, eq=False)
class SegmentProducts:
    """Per-segment Gram matrices ``Σ [J_spline | J_cal | r]ᵀ [J_spline | J_cal | r]``.

    Attributes:
        used: (S,) segments that hold at least one row.
        G: (S, w + m + 1, w + m + 1) their products.
        w: number of spline columns (6k).
    """

    used: IntArray
    G: FloatArray
    w: int


def segment_products(
    n_seg: int,
    seg: IntArray,
    J_spline: FloatArray,
    J_cal: FloatArray | None,
    r: FloatArray,
) -> SegmentProducts | None:
    """The expensive, side-effect-free half of :meth:`NormalEquations.add` (thread-safe).

    Rows are laid out per segment in a padded array and multiplied once per segment (one
    batched product), which gives every block of the segment at once.
    """
    N, d, w = J_spline.shape
    if N == 0:
        return None
    m = 0 if J_cal is None else J_cal.shape[2]
    cols = [J_spline] + ([J_cal] if J_cal is not None and m else []) + [r[..., None]]
    aug = np.concatenate(cols, axis=2).reshape(N * d, w + m + 1)
    rows_seg = np.repeat(seg, d)
    counts = np.bincount(rows_seg, minlength=n_seg)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    pos = np.arange(N * d) - starts[rows_seg]
    used = np.flatnonzero(counts)
    slot = np.zeros(n_seg, dtype=np.intp)
    slot[used] = np.arange(used.size)
    padded = np.zeros((used.size, w + m + 1, int(counts.max())))
    padded[slot[rows_seg], :, pos] = aug
    G = padded @ np.swapaxes(padded, 1, 2)  # (n_used, w+m+1, w+m+1)
    return SegmentProducts(used, G, w)


class NormalEquations:
    """Accumulator and solver of ``H δ = -g`` with the banded-plus-border structure.

    Args:
        n_control: number of spline control points.
        order: spline order k.
        n_cal: number of free calibration parameters.
    """

    def __init__(self, n_control: int, order: int, n_cal: int) -> None:
        self.k = order
        self.n_seg = n_control - order + 1
        self.w = PARAMS_PER_CONTROL * order  # spline columns of one residual
        self.n_s = PARAMS_PER_CONTROL * n_control
        self.u = self.w - 1
        self.n_c = n_cal
        self.G_spline = np.zeros((self.n_seg, self.w, self.w))
        self.g_seg = np.zeros((self.n_seg, self.w))
        self.B = np.zeros((self.n_s, n_cal))
        self.C = np.zeros((n_cal, n_cal))
        self.g_c = np.zeros(n_cal)
        self.cost = 0.0
        self._ab: FloatArray | None = None
        self._g_s: FloatArray | None = None

    def add(
        self,
        seg: IntArray,
        J_spline: FloatArray,
        J_cal: FloatArray | None,
        cal_index: IntArray,
        r: FloatArray,
    ) -> None:
        """Add whitened, weighted residual blocks.

        Args:
            seg: (N,) segment of each sample, non-decreasing.
            J_spline: (N, d, 6k) Jacobian with respect to the sample's control points.
            J_cal: (N, d, m) Jacobian with respect to the calibration parameters ``cal_index``,
                or None (m = 0).
            cal_index: (m,) indices of those parameters in the calibration vector.
            r: (N, d) residuals.
        """
        self.accumulate(segment_products(self.n_seg, seg, J_spline, J_cal, r), cal_index)

    def accumulate(self, products: SegmentProducts | None, cal_index: IntArray) -> None:
        """Scatter the products of :func:`segment_products` into the blocks."""
        if products is None:
            return
        used, G, w = products.used, products.G, products.w
        m = G.shape[1] - w - 1
        self.G_spline[used] += G[:, :w, :w]
        self.g_seg[used] += G[:, :w, -1]
        self.cost += float(G[:, -1, -1].sum())
        if m:
            # B[6 s + a, cal_index[c]] += G[s, a, w + c]
            rows = (PARAMS_PER_CONTROL * used)[:, None, None] + np.arange(w)[None, :, None]
            flat = rows * self.n_c + cal_index[None, None, :]
            self.B += np.bincount(
                flat.ravel(), weights=G[:, :w, w : w + m].ravel(), minlength=self.B.size
            ).reshape(self.B.shape)
            self.C[np.ix_(cal_index, cal_index)] += G[:, w : w + m, w : w + m].sum(axis=0)
            self.g_c[cal_index] += G[:, w : w + m, -1].sum(axis=0)
        self._ab = None
        self._g_s = None

    def add_control_prior(self, index: int, offset: int, J: FloatArray, r: FloatArray) -> None:
        """Add a residual r (d,) on 3 parameters of control point ``index`` (< order):
        rotation (offset 0) or translation (offset 3), Jacobian J (d, 3)."""
        sl = slice(PARAMS_PER_CONTROL * index + offset, PARAMS_PER_CONTROL * index + offset + 3)
        self.G_spline[0, sl, sl] += J.T @ J
        self.g_seg[0, sl] += J.T @ r
        self.cost += float(r @ r)
        self._ab = None
        self._g_s = None

    def add_cal_prior(self, cal_index: IntArray, J: FloatArray, r: FloatArray) -> None:
        """Add a residual on calibration parameters only: rows J (d, m), residual r (d,)."""
        self.C[np.ix_(cal_index, cal_index)] += J.T @ J
        self.g_c[cal_index] += J.T @ r
        self.cost += float(r @ r)

    # --- assembled views ------------------------------------------------------------------

    def banded(self) -> FloatArray:
        """Lower banded form of A: ``lb[i - j, j] = A[i, j]`` for ``i ≥ j``, shape (u+1, n)."""
        if self._ab is None:
            w, u, n = self.w, self.u, self.n_s
            a_idx, b_idx = np.tril_indices(w)
            cols = PARAMS_PER_CONTROL * np.arange(self.n_seg)[:, None] + b_idx[None, :]
            flat = (a_idx - b_idx)[None, :] * n + cols
            vals = self.G_spline[:, a_idx, b_idx]
            ab = np.bincount(flat.ravel(), weights=vals.ravel(), minlength=(u + 1) * n)
            self._ab = np.asarray(ab, dtype=np.float64).reshape(u + 1, n)
        return self._ab

    def g_spline(self) -> FloatArray:
        """Gradient (half of it: Jᵀr) with respect to the spline parameters."""
        if self._g_s is None:
            cols = PARAMS_PER_CONTROL * np.arange(self.n_seg)[:, None] + np.arange(self.w)
            g = np.bincount(cols.ravel(), weights=self.g_seg.ravel(), minlength=self.n_s)
            self._g_s = np.asarray(g, dtype=np.float64)
        return self._g_s

    def diagonal(self) -> tuple[FloatArray, FloatArray]:
        """Diagonals of A and C."""
        return self.banded()[0].copy(), np.diag(self.C).copy()

    def dense(self) -> tuple[FloatArray, FloatArray]:
        """The full H and g (for tests and small problems)."""
        ab = self.banded()
        n = self.n_s
        A = np.zeros((n, n))
        for q in range(self.u + 1):
            idx = np.arange(n - q)
            A[idx + q, idx] = ab[q, : n - q]
        A = A + np.tril(A, -1).T
        H = np.block([[A, self.B], [self.B.T, self.C]])
        return H, np.concatenate([self.g_spline(), self.g_c])

    # --- solution -------------------------------------------------------------------------

    def solve(self, lam: float, D_s: FloatArray, D_c: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Damped Gauss–Newton step ``(H + λ diag(D)) δ = -g``.

        Args:
            lam: damping λ ≥ 0.
            D_s, D_c: (n_s,), (n_c,) damping diagonals (Marquardt: diag(H), floored).

        Returns:
            ``(δ_spline (n_s,), δ_cal (n_c,))``.

        Raises:
            SolveFailed: the damped matrix is not positive definite.
        """
        lb = self.banded().copy()
        lb[0] += lam * D_s
        info = banded_cholesky(lb)
        if info:
            raise SolveFailed(f"spline block not positive definite at row {info - 1}")
        g_s = self.g_spline()
        rhs = np.concatenate([self.B, g_s[:, None]], axis=1)
        banded_solve(lb, rhs)
        X, y = rhs[:, :-1], rhs[:, -1]
        if self.n_c == 0:
            return -y, np.zeros(0)
        S = self.C + np.diag(lam * D_c) - self.B.T @ X
        S = 0.5 * (S + S.T)
        try:
            cf = cho_factor(S, check_finite=False)
        except np.linalg.LinAlgError as err:
            raise SolveFailed(str(err)) from err
        d_c = -cho_solve(cf, self.g_c - self.B.T @ y, check_finite=False)
        d_s = -y - X @ d_c
        return d_s, d_c

    def marginal_information(self, eps: float = 0.0) -> FloatArray:
        """Schur complement ``S = C - Bᵀ A⁻¹ B``: the information of the calibration
        parameters with the trajectory marginalised out. ``eps`` regularises A (relative)."""
        lb = self.banded().copy()
        if eps:
            lb[0] += eps * max(float(lb[0].max()), 1e-300)
        if banded_cholesky(lb):
            raise SolveFailed("spline block of the information matrix is singular")
        if self.n_c == 0:
            return np.zeros((0, 0))
        X = self.B.copy()
        banded_solve(lb, X)
        S = self.C - self.B.T @ X
        return 0.5 * (S + S.T)
