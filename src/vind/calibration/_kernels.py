"""Compiled inner loops (numba): the SO(3) spline recursion and the banded Cholesky.

Both are scalar loops over small fixed-size matrices, where numpy's per-call overhead
dominates and where threaded BLAS (OpenBLAS' ``pbtrf``) slows down by two orders of magnitude
when the cores are shared. The numpy reference of the recursion is
:meth:`vind.calibration.trajectory.SplineTrajectory.evaluate_reference`; tests check the two
agree. Compiled code is cached on disk by numba (``cache=True``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["banded_cholesky", "banded_solve", "so3_spline"]

FloatArray = NDArray[np.float64]


@njit(cache=True, nogil=True)
def _exp_and_jr(phi: FloatArray, E: FloatArray, Jr: FloatArray, want_jr: bool) -> None:
    x, y, z = phi[0], phi[1], phi[2]
    t2 = x * x + y * y + z * z
    th = math.sqrt(t2)
    if th < 1e-4:
        A = 1.0 - t2 / 6.0
        B = 0.5 - t2 / 24.0
        C = 1.0 / 6.0 - t2 / 120.0
    else:
        A = math.sin(th) / th
        B = 2.0 * math.sin(0.5 * th) ** 2 / t2
        C = (th - math.sin(th)) / (t2 * th)
    # K = [φ]×, K² = φφᵀ - θ² I
    K = ((0.0, -z, y), (z, 0.0, -x), (-y, x, 0.0))
    p = (x, y, z)
    for i in range(3):
        for j in range(3):
            k2 = p[i] * p[j] - (t2 if i == j else 0.0)
            eye = 1.0 if i == j else 0.0
            E[i, j] = eye + A * K[i][j] + B * k2
            if want_jr:
                Jr[i, j] = eye - B * K[i][j] + C * k2


@njit(cache=True, nogil=True)
def _mm(A: FloatArray, B: FloatArray, out: FloatArray) -> None:
    """out = A @ B for (3, 3) @ (3, m)."""
    m = B.shape[1]
    for i in range(3):
        for j in range(m):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(cache=True, nogil=True)
def _mtm(A: FloatArray, B: FloatArray, out: FloatArray) -> None:
    """out = Aᵀ @ B for (3, 3) @ (3, m)."""
    m = B.shape[1]
    for i in range(3):
        for j in range(m):
            out[i, j] = A[0, i] * B[0, j] + A[1, i] * B[1, j] + A[2, i] * B[2, j]


@njit(cache=True, nogil=True)
def _skew_mm_add(v: FloatArray, B: FloatArray, scale: float, out: FloatArray, c0: int) -> None:
    """out[:, c0:c0+m] += scale · [v]× B for B (3, m)."""
    m = B.shape[1]
    for j in range(m):
        b0, b1, b2 = B[0, j], B[1, j], B[2, j]
        out[0, c0 + j] += scale * (v[1] * b2 - v[2] * b1)
        out[1, c0 + j] += scale * (v[2] * b0 - v[0] * b2)
        out[2, c0 + j] += scale * (v[0] * b1 - v[1] * b0)


@njit(cache=True, nogil=True)
def _cross(a: FloatArray, b: FloatArray, out: FloatArray) -> None:
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True, nogil=True)
def so3_spline(
    R_ctrl: FloatArray,
    d: FloatArray,
    Da: FloatArray,
    Db: FloatArray,
    seg: NDArray[np.intp],
    lam: FloatArray,
    deriv: int,
    jac: int,
    R_out: FloatArray,
    w_out: FloatArray,
    a_out: FloatArray,
    ad_out: FloatArray,
    JR: FloatArray,
    Jw: FloatArray,
    Ja: FloatArray,
) -> None:
    """Cumulative SO(3) B-spline at N times (see trajectory.py for the recursion).

    Args:
        R_ctrl: (n, 3, 3) control rotations.
        d: (n-1, 3) ``log(R_iᵀ R_{i+1})``.
        Da, Db: (n-1, 3, 3) ``-J_l⁻¹(d_i)`` and ``J_r⁻¹(d_i)`` (only read when jac ≥ 0).
        seg: (N,) segments.
        lam: (deriv+1, N, k) cumulative basis values and time derivatives.
        deriv, jac: as in ``SplineTrajectory.evaluate``.
        R_out (N, 3, 3), w_out, a_out, ad_out (N, 3), JR, Jw, Ja (N, 3, 3k): outputs (written
            only up to the requested levels).
    """
    N = seg.shape[0]
    k = lam.shape[2]
    A = np.empty((k - 1, 3, 3))
    P = np.empty((k - 1, 3, 3))
    Ea = np.empty((k - 1, 3, 3))
    Eb = np.empty((k - 1, 3, 3))
    Jr = np.empty((3, 3))
    L = np.empty((3, 3))
    T = np.empty((3, 3))
    R = np.empty((3, 3))
    Jw_c = np.zeros((3, 3 * k))
    Jw_n = np.zeros((3, 3 * k))
    Ja_c = np.zeros((3, 3 * k))
    Ja_n = np.zeros((3, 3 * k))
    phi = np.empty(3)
    w = np.empty(3)
    c = np.empty(3)
    wn = np.empty(3)
    al = np.empty(3)
    ca = np.empty(3)
    aln = np.empty(3)
    ad = np.empty(3)
    tmp = np.empty(3)
    tmp2 = np.empty(3)
    ld = np.empty(3)
    for n in range(N):
        s = seg[n]
        for a in range(k - 1):
            l0 = lam[0, n, a + 1]
            for i in range(3):
                phi[i] = l0 * d[s + a, i]
            _exp_and_jr(phi, A[a], Jr, jac >= 0)
            if jac >= 0:
                for i in range(3):
                    for j in range(3):
                        L[i, j] = l0 * Jr[i, j]
                _mm(L, Da[s + a], Ea[a])
                _mm(L, Db[s + a], Eb[a])
        # R = R_s A_0 … A_{k-2}
        for i in range(3):
            for j in range(3):
                R[i, j] = R_ctrl[s, i, j]
        for a in range(k - 1):
            _mm(R, A[a], T)
            for i in range(3):
                for j in range(3):
                    R[i, j] = T[i, j]
        for i in range(3):
            for j in range(3):
                R_out[n, i, j] = R[i, j]
        if jac >= 0:
            # suffix products P_a = A_{a+1} … A_{k-2}
            for i in range(3):
                for j in range(3):
                    P[k - 2, i, j] = 1.0 if i == j else 0.0
            for a in range(k - 3, -1, -1):
                _mm(A[a + 1], P[a + 1], P[a])
            _mm(A[0], P[0], T)
            for i in range(3):
                for j in range(3):
                    JR[n, i, j] = T[j, i]
                for j in range(3, 3 * k):
                    JR[n, i, j] = 0.0
            for a in range(k - 1):
                _mtm(P[a], Ea[a], T)
                for i in range(3):
                    for j in range(3):
                        JR[n, i, 3 * a + j] += T[i, j]
                _mtm(P[a], Eb[a], T)
                for i in range(3):
                    for j in range(3):
                        JR[n, i, 3 * a + 3 + j] += T[i, j]
        if deriv < 1:
            continue
        for i in range(3):
            w[i] = 0.0
            al[i] = 0.0
            ad[i] = 0.0
            for j in range(3 * k):
                Jw_c[i, j] = 0.0
                Ja_c[i, j] = 0.0
        for a in range(k - 1):
            Aa = A[a]
            dd = d[s + a]
            l1 = lam[1, n, a + 1]
            for i in range(3):
                c[i] = Aa[0, i] * w[0] + Aa[1, i] * w[1] + Aa[2, i] * w[2]
                ld[i] = l1 * dd[i]
                wn[i] = c[i] + ld[i]
            if deriv >= 2:
                l2 = lam[2, n, a + 1]
                _cross(wn, ld, tmp)
                for i in range(3):
                    ca[i] = Aa[0, i] * al[0] + Aa[1, i] * al[1] + Aa[2, i] * al[2]
                    aln[i] = ca[i] + l2 * dd[i] + tmp[i]
                if deriv >= 3:
                    l3 = lam[3, n, a + 1]
                    # α̇ ← Aᵀα̇ - [λ̇d]× Aᵀα + λ⃛ d + [α_new]× λ̇d + [ω_new]× λ̈d
                    for i in range(3):
                        tmp2[i] = Aa[0, i] * ad[0] + Aa[1, i] * ad[1] + Aa[2, i] * ad[2]
                    _cross(ld, ca, tmp)
                    for i in range(3):
                        tmp2[i] += -tmp[i] + l3 * dd[i]
                    _cross(aln, ld, tmp)
                    for i in range(3):
                        tmp2[i] += tmp[i]
                        phi[i] = l2 * dd[i]
                    _cross(wn, phi, tmp)
                    for i in range(3):
                        ad[i] = tmp2[i] + tmp[i]
            if jac >= 1:
                _mtm(Aa, Jw_c, Jw_n)
                _skew_mm_add(c, Ea[a], 1.0, Jw_n, 3 * a)
                _skew_mm_add(c, Eb[a], 1.0, Jw_n, 3 * a + 3)
                for i in range(3):
                    for j in range(3):
                        Jw_n[i, 3 * a + j] += l1 * Da[s + a, i, j]
                        Jw_n[i, 3 * a + 3 + j] += l1 * Db[s + a, i, j]
                if jac >= 2:
                    l2 = lam[2, n, a + 1]
                    _mtm(Aa, Ja_c, Ja_n)
                    _skew_mm_add(ca, Ea[a], 1.0, Ja_n, 3 * a)
                    _skew_mm_add(ca, Eb[a], 1.0, Ja_n, 3 * a + 3)
                    for i in range(3):
                        for j in range(3):
                            Ja_n[i, 3 * a + j] += l2 * Da[s + a, i, j]
                            Ja_n[i, 3 * a + 3 + j] += l2 * Db[s + a, i, j]
                    _skew_mm_add(wn, Da[s + a], l1, Ja_n, 3 * a)
                    _skew_mm_add(wn, Db[s + a], l1, Ja_n, 3 * a + 3)
                    _skew_mm_add(dd, Jw_n, -l1, Ja_n, 0)
                    for i in range(3):
                        for j in range(3 * k):
                            Ja_c[i, j] = Ja_n[i, j]
                for i in range(3):
                    for j in range(3 * k):
                        Jw_c[i, j] = Jw_n[i, j]
            for i in range(3):
                w[i] = wn[i]
                al[i] = aln[i]
        for i in range(3):
            w_out[n, i] = w[i]
            if deriv >= 2:
                a_out[n, i] = al[i]
            if deriv >= 3:
                ad_out[n, i] = ad[i]
            for j in range(3 * k):
                if jac >= 1:
                    Jw[n, i, j] = Jw_c[i, j]
                if jac >= 2:
                    Ja[n, i, j] = Ja_c[i, j]


@njit(cache=True, nogil=True)
def banded_cholesky(lb: FloatArray) -> int:
    """In-place Cholesky ``A = L Lᵀ`` of a symmetric band matrix in lower form
    (``lb[i - j, j] = A[i, j]``, shape (u+1, n)); returns 0, or j+1 if the leading minor of
    order j+1 is not positive definite."""
    u1, n = lb.shape
    u = u1 - 1
    for j in range(n):
        ajj = lb[0, j]
        if not ajj > 0.0:
            return j + 1
        ajj = math.sqrt(ajj)
        lb[0, j] = ajj
        kn = min(u, n - j - 1)
        inv = 1.0 / ajj
        for i in range(1, kn + 1):
            lb[i, j] *= inv
        for cc in range(1, kn + 1):
            xc = lb[cc, j]
            if xc != 0.0:
                for r in range(cc, kn + 1):
                    lb[r - cc, j + cc] -= lb[r, j] * xc
    return 0


@njit(cache=True, nogil=True)
def banded_solve(lb: FloatArray, B: FloatArray) -> None:
    """In-place solution of ``L Lᵀ X = B`` for B (n, m) with the factor of
    :func:`banded_cholesky`."""
    u1, n = lb.shape
    u = u1 - 1
    m = B.shape[1]
    for j in range(n):
        inv = 1.0 / lb[0, j]
        for c in range(m):
            B[j, c] *= inv
        kn = min(u, n - j - 1)
        for i in range(1, kn + 1):
            lij = lb[i, j]
            if lij != 0.0:
                for c in range(m):
                    B[j + i, c] -= lij * B[j, c]
    for j in range(n - 1, -1, -1):
        kn = min(u, n - j - 1)
        for i in range(1, kn + 1):
            lij = lb[i, j]
            if lij != 0.0:
                for c in range(m):
                    B[j, c] -= lij * B[j + i, c]
        inv = 1.0 / lb[0, j]
        for c in range(m):
            B[j, c] *= inv
