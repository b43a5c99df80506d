"""Numba kernels of the filters: one call per predict or update, end to end.

The Python layer calls these kernels directly, one call per predict or update: every argument
of a numba entry point is unboxed on every call, so an entry takes what its operation needs and
no more.

Boolean flags are passed to the model kernels as ``bool(1)``/``bool(0)``, not as the literals
``True``/``False``: numba compiles a separate specialisation for every literal argument value.

Each kernel takes the model's id and parameter arrays (see :mod:`vind.models.kernels`) and
returns a status code first (``OK``, ``P_NOT_PD``, ``S_NOT_PD``) so that the Python layer can
raise :class:`vind.errors.EstimationError` with a message.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vind.models.kernels import (
    FP_T_BS,
    IP_DIM,
    IP_IS3D,
    IP_KIND,
    IP_NX,
    K_P,
    K_TH,
    MEAS_POSE,
    OK,
    P_NOT_PD,
    S_NOT_PD,
    boxminus,
    boxplus,
    dot,
    kinematics,
    lin2,
    linear_matrices,
    meas_noise,
    meas_residual,
    meas_select,
    mlin2,
    mm,
    mmt,
    motion_f,
    motion_Q,
    mtv,
    mv,
    put,
    reset_covariance,
    sandwich,
    unflatten,
    vscale,
)

# ---------------------------------------------------------------------------------------------
# small dense linear algebra


@njit(cache=True)
def chol(A: np.ndarray) -> tuple[bool, np.ndarray]:
    """Lower Cholesky factor L (A = L Lᵀ); False if A is not positive definite."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False, L
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    return True, L


@njit(cache=True)
def chol_solve(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with (L Lᵀ) X = B, B of shape (n, k)."""
    n, k = B.shape
    X = B.copy()
    for c in range(k):
        for i in range(n):  # forward: L w = b
            s = X[i, c]
            for j in range(i):
                s -= L[i, j] * X[j, c]
            X[i, c] = s / L[i, i]
        for i in range(n - 1, -1, -1):  # back: Lᵀ x = w
            s = X[i, c]
            for j in range(i + 1, n):
                s -= L[j, i] * X[j, c]
            X[i, c] = s / L[i, i]
    return X


@njit(cache=True)
def chol_solve_vec(L: np.ndarray, b: np.ndarray) -> np.ndarray:
    n = b.size
    x = b.copy()
    for i in range(n):  # forward: L w = b
        s = x[i]
        for j in range(i):
            s -= L[i, j] * x[j]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):  # back: Lᵀ x = w
        s = x[i]
        for j in range(i + 1, n):
            s -= L[j, i] * x[j]
        x[i] = s / L[i, i]
    return x


@njit(cache=True)
def weighted_cov(A: np.ndarray, w: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Σᵢ wᵢ Aᵢ Bᵢᵀ over the rows Aᵢ, Bᵢ."""
    N, n = A.shape
    m = B.shape[1]
    out = np.zeros((n, m))
    for k in range(N):
        wk = w[k]
        for i in range(n):
            a = wk * A[k, i]
            for j in range(m):
                out[i, j] += a * B[k, j]
    return out


@njit(cache=True)
def symmetrize(P: np.ndarray) -> np.ndarray:
    """½ (P + Pᵀ)."""
    n = P.shape[0]
    out = np.empty((n, n))
    for i in range(n):
        for j in range(i + 1):
            v = 0.5 * (P[i, j] + P[j, i])
            out[i, j] = v
            out[j, i] = v
    return out


# ---------------------------------------------------------------------------------------------
# linear Kalman filter (matrices given)


@njit(cache=True)
def kf_predict(
    F: np.ndarray, B: np.ndarray, Q: np.ndarray, x: np.ndarray, P: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    xn = mv(F, x)  # x = F x + B u
    if B.shape[1] > 0:
        xn = lin2(xn, 1.0, mv(B, u), 1.0)
    Pn = mlin2(sandwich(F, P), 1.0, Q, 1.0)  # P = F P Fᵀ + Q
    return xn, symmetrize(Pn)


@njit(cache=True)
def kf_update(
    H: np.ndarray, x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray, gate: float
) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, bool]:
    y = lin2(z, 1.0, mv(H, x), -1.0)  # y = z − H x
    PHt = mmt(P, H)
    S = symmetrize(mlin2(mm(H, PHt), 1.0, R, 1.0))  # S = H P Hᵀ + R
    ok, L = chol(S)
    if not ok:
        return S_NOT_PD, x.copy(), P.copy(), y, S, math.nan, False
    Si = chol_solve(L, np.eye(S.shape[0]))  # S⁻¹
    K = mm(PHt, Si)  # K = P Hᵀ S⁻¹
    nis = dot(y, mv(Si, y))  # NIS = yᵀ S⁻¹ y
    if nis > gate:
        return OK, x.copy(), P.copy(), y, S, nis, True
    xn = lin2(x, 1.0, mv(K, y), 1.0)  # x = x + K y
    IKH = mlin2(np.eye(x.size), 1.0, mm(K, H), -1.0)
    Pn = mlin2(sandwich(IKH, P), 1.0, mmt(mm(K, R), K), 1.0)  # P = (I − K H) P (I − K H)ᵀ + K R Kᵀ
    return OK, xn, symmetrize(Pn), y, S, nis, False


@njit(cache=True)
def kf_predict_into(
    prm: np.ndarray,
    Qc: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    u: np.ndarray,
    out_x: np.ndarray,
    out_P: np.ndarray,
) -> int:
    """:func:`kf_predict` with the F and B of a linear motion model's parameter array,
    written into the caller's buffers."""
    F, B = linear_matrices(prm)
    xn, Pn = kf_predict(F, B, Qc, x, P, u)
    emit_belief(out_x, out_P, xn, Pn)
    return OK


@njit(cache=True)
def kf_update_into(
    iprm: np.ndarray,
    fprm: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    z: np.ndarray,
    R: np.ndarray,
    mask: int,
    gate: float,
    out_x: np.ndarray,
    out_P: np.ndarray,
    out_y: np.ndarray,
    out_S: np.ndarray,
    out_used: np.ndarray,
) -> tuple[int, int, float, bool]:
    """:func:`kf_update` of a linear measurement (H = fprm as (m, n)) on the components that
    are in the mask and finite, written into the caller's buffers (the prior whenever the
    update is not applied)."""
    used = meas_select(iprm, z, R, mask)
    m = used.size
    if m == 0:
        emit_update(out_x, out_P, out_y, out_S, out_used, x, P, np.zeros(0), np.zeros((0, 0)),
                    used)  # fmt: skip
        return OK, 0, 0.0, False
    n = iprm[IP_NX]
    H_all = unflatten(fprm, int(0), iprm[IP_DIM], n)  # noqa: UP018, RUF046 (non-literal)
    H = np.empty((m, n))
    zu = np.empty(m)
    for i in range(m):
        zu[i] = z[used[i]]
        for j in range(n):
            H[i, j] = H_all[used[i], j]
    st, xn, Pn, y, S, nis, gated = kf_update(H, x, P, zu, meas_noise(R, used), gate)
    if st != OK:
        emit_update(out_x, out_P, out_y, out_S, out_used, x, P, y, S, used)
        return st, m, nis, False
    return OK, emit_update(out_x, out_P, out_y, out_S, out_used, xn, Pn, y, S, used), nis, gated


# ---------------------------------------------------------------------------------------------
# extended Kalman filter


@njit(cache=True)
def emit_belief(out_x: np.ndarray, out_P: np.ndarray, x: np.ndarray, P: np.ndarray) -> None:
    """Copy a result into the caller's buffers (a new array returned across the numba boundary
    is boxed into a Python object, which costs more than the caller allocating it)."""
    put(out_x, x)
    n = P.shape[0]
    for i in range(n):
        for j in range(n):
            out_P[i, j] = P[i, j]


@njit(cache=True)
def emit_update(
    out_x: np.ndarray,
    out_P: np.ndarray,
    out_y: np.ndarray,
    out_S: np.ndarray,
    out_used: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    y: np.ndarray,
    S: np.ndarray,
    used: np.ndarray,
) -> int:
    """:func:`emit_belief` plus y, S and used (first m entries); returns m."""
    emit_belief(out_x, out_P, x, P)
    m = used.size
    for i in range(m):
        out_y[i] = y[i]
        out_used[i] = used[i]
        for j in range(m):
            out_S[i, j] = S[i, j]
    return m


@njit(cache=True)
def ekf_predict(
    mid: int,
    prm: np.ndarray,
    Qc: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    u: np.ndarray,
    dt: float,
    out_x: np.ndarray,
    out_P: np.ndarray,
) -> int:
    xn, F = motion_f(mid, prm, x, u, dt, bool(1))  # x = f(x, u, dt), F = ∂f/∂δx
    Q = motion_Q(mid, prm, Qc, x, u, dt)
    Pn = mlin2(sandwich(F, P), 1.0, Q, 1.0)  # P = F P Fᵀ + Q
    emit_belief(out_x, out_P, xn, symmetrize(Pn))
    return OK


@njit(cache=True)
def _gain_update(
    mid: int,
    x: np.ndarray,
    P: np.ndarray,
    y: np.ndarray,
    S: np.ndarray,
    Pxz: np.ndarray,
    HPHt_or_R: np.ndarray,
    H: np.ndarray,
    gate: float,
) -> tuple[int, np.ndarray, np.ndarray, float, bool]:
    """Shared tail of the EKF and UKF updates (Joseph form)."""
    ok, L = chol(S)
    if not ok:
        return S_NOT_PD, x.copy(), P.copy(), math.nan, False
    w = chol_solve_vec(L, y)
    nis = dot(y, w)  # NIS = yᵀ S⁻¹ y
    if nis > gate:
        return OK, x.copy(), P.copy(), nis, True
    K = chol_solve(L, Pxz.T.copy()).T.copy()  # K = P Hᵀ S⁻¹ (S Kᵀ = H P)
    dx = mv(K, y)
    xn = boxplus(mid, x, dx)  # x = x ⊞ K y
    return OK, xn, reset_covariance(mid, dx, joseph(P, K, H, HPHt_or_R)), nis, False


@njit(cache=True)
def joseph(P: np.ndarray, K: np.ndarray, H: np.ndarray, R: np.ndarray) -> np.ndarray:
    """P = (I − K H) P (I − K H)ᵀ + K R Kᵀ, symmetrised (few allocations, zeros skipped)."""
    n = P.shape[0]
    m = K.shape[1]
    A = np.zeros((n, n))  # A = I − K H
    for i in range(n):
        A[i, i] = 1.0
        for r in range(m):
            kir = K[i, r]
            for j in range(n):
                A[i, j] -= kir * H[r, j]
    Pn = sandwich(A, P)
    KR = mm(K, R)
    for i in range(n):
        for j in range(i + 1):
            acc = 0.0
            for r in range(m):
                acc += KR[i, r] * K[j, r]
            v = 0.5 * (Pn[i, j] + Pn[j, i]) + acc
            Pn[i, j] = v
            Pn[j, i] = v
    return Pn


@njit(cache=True)
def ekf_update(
    mid: int,
    ndx: int,
    iprm: np.ndarray,
    fprm: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    z: np.ndarray,
    R: np.ndarray,
    mask: int,
    gate: float,
    out_x: np.ndarray,
    out_P: np.ndarray,
    out_y: np.ndarray,
    out_S: np.ndarray,
    out_used: np.ndarray,
) -> tuple[int, int, float, bool]:
    used = meas_select(iprm, z, R, mask)
    y, H = meas_residual(mid, ndx, iprm, fprm, x, z, used, bool(1))  # y = z ⊟ h(x), H
    return _ekf_tail(mid, x, P, y, H, meas_noise(R, used), used, gate, out_x, out_P, out_y,
                     out_S, out_used)  # fmt: skip


@njit(cache=True)
def _ekf_tail(
    mid: int,
    x: np.ndarray,
    P: np.ndarray,
    y: np.ndarray,
    H: np.ndarray,
    Ru: np.ndarray,
    used: np.ndarray,
    gate: float,
    out_x: np.ndarray,
    out_P: np.ndarray,
    out_y: np.ndarray,
    out_S: np.ndarray,
    out_used: np.ndarray,
) -> tuple[int, int, float, bool]:
    """An EKF update after its residual: S, gate, gain, Joseph update (and the error-state
    reset), written into the caller's buffers (the prior when nothing is applied)."""
    if used.size == 0:
        m_used = emit_update(out_x, out_P, out_y, out_S, out_used, x, P, y, Ru, used)
        return OK, m_used, 0.0, False
    PHt = mmt(P, H)
    S = symmetrize(mlin2(mm(H, PHt), 1.0, Ru, 1.0))  # S = H P Hᵀ + R
    st, xn, Pn, nis, gated = _gain_update(mid, x, P, y, S, PHt, Ru, H, gate)
    m_used = emit_update(out_x, out_P, out_y, out_S, out_used, xn, Pn, y, S, used)
    return st, m_used, nis, gated


# ---------------------------------------------------------------------------------------------
# unscented Kalman filter (Van der Merwe scaled sigma points)


@njit(cache=True)
def merwe_weights(
    n: int, alpha: float, beta: float, kappa: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """Wm, Wc and the scale γ = √(n + λ), λ = α² (n + κ) − n."""
    lam = alpha * alpha * (n + kappa) - n
    Wm = np.full(2 * n + 1, 0.5 / (n + lam))
    Wc = Wm.copy()
    Wm[0] = lam / (n + lam)
    Wc[0] = lam / (n + lam) + (1.0 - alpha * alpha + beta)
    return Wm, Wc, math.sqrt(n + lam)


@njit(cache=True)
def sigma_points(mid: int, x: np.ndarray, P: np.ndarray, gamma: float) -> tuple[bool, np.ndarray]:
    """χ₀ = x, χ_k = x ⊞ γ Lₖ, χ_{n+k} = x ⊞ (−γ Lₖ), L Lᵀ = P (Lₖ: column k)."""
    n = P.shape[0]
    ok, L = chol(P)
    X = np.empty((2 * n + 1, x.size))
    put(X[0], x)
    if not ok:
        return False, X
    d = np.empty(n)
    for k in range(n):
        for i in range(n):
            d[i] = gamma * L[i, k]
        put(X[1 + k], boxplus(mid, x, d))
        put(X[1 + n + k], boxplus(mid, x, vscale(d, -1.0)))
    return True, X


@njit(cache=True)
def manifold_mean(mid: int, Y: np.ndarray, Wm: np.ndarray, ndx: int, iters: int) -> np.ndarray:
    """Weighted mean in the chart at Y₀: x̄ = Y₀ ⊞ Σ Wmᵢ (Yᵢ ⊟ Y₀), iterated ``iters`` times."""
    xm: np.ndarray = Y[0].copy()
    for _ in range(iters):
        acc = np.zeros(ndx)
        for i in range(Y.shape[0]):
            acc = lin2(acc, 1.0, boxminus(mid, Y[i], xm), Wm[i])
        xm = boxplus(mid, xm, acc)
    return xm


@njit(cache=True)
def ukf_predict(
    mid: int,
    prm: np.ndarray,
    Qc: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    u: np.ndarray,
    dt: float,
    alpha: float,
    beta: float,
    kappa: float,
    mean_iters: int,
    out_x: np.ndarray,
    out_P: np.ndarray,
) -> int:
    n = P.shape[0]
    Wm, Wc, gamma = merwe_weights(n, alpha, beta, kappa)
    ok, X = sigma_points(mid, x, P, gamma)
    if not ok:
        emit_belief(out_x, out_P, x, P)
        return P_NOT_PD
    Y = np.empty_like(X)
    for i in range(X.shape[0]):
        yi, _ = motion_f(mid, prm, X[i], u, dt, bool(0))  # 𝒴ᵢ = f(χᵢ, u, dt)
        put(Y[i], yi)
    xm = manifold_mean(mid, Y, Wm, n, mean_iters)  # x = Σ Wmᵢ 𝒴ᵢ (on the manifold)
    D = np.empty((Y.shape[0], n))
    for i in range(Y.shape[0]):
        put(D[i], boxminus(mid, Y[i], xm))
    Pn = mlin2(
        weighted_cov(D, Wc, D), 1.0, motion_Q(mid, prm, Qc, x, u, dt), 1.0
    )  # P = Σ Wcᵢ (𝒴ᵢ ⊟ x)(𝒴ᵢ ⊟ x)ᵀ + Q
    emit_belief(out_x, out_P, xm, symmetrize(Pn))
    return OK


@njit(cache=True)
def ukf_update(
    mid: int,
    ndx: int,
    iprm: np.ndarray,
    fprm: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    z: np.ndarray,
    R: np.ndarray,
    mask: int,
    gate: float,
    alpha: float,
    beta: float,
    kappa: float,
    out_x: np.ndarray,
    out_P: np.ndarray,
    out_y: np.ndarray,
    out_S: np.ndarray,
    out_used: np.ndarray,
) -> tuple[int, int, float, bool]:
    used = meas_select(iprm, z, R, mask)
    Ru = meas_noise(R, used)
    m = used.size
    if m == 0:
        return (
            OK,
            emit_update(out_x, out_P, out_y, out_S, out_used, x, P, np.zeros(0), Ru, used),
            0.0,
            False,
        )
    n = P.shape[0]
    Wm, Wc, gamma = merwe_weights(n, alpha, beta, kappa)
    ok, X = sigma_points(mid, x, P, gamma)
    if not ok:
        return (
            P_NOT_PD,
            emit_update(out_x, out_P, out_y, out_S, out_used, x, P, np.zeros(m), Ru, used),
            math.nan,
            False,
        )
    N = X.shape[0]
    # Each sigma point's innovation eᵢ = z ⊟ h(χᵢ): the measurement in the chart at z, so
    # that angles and rotations are averaged where they are linear.
    E = np.empty((N, m))
    for i in range(N):
        ei, _ = meas_residual(mid, ndx, iprm, fprm, X[i], z, used, bool(0))
        put(E[i], ei)
    y = mtv(E, Wm)  # y = z − Σ Wmᵢ h(χᵢ)
    Dz = np.empty((N, m))  # −(h(χᵢ) − ẑ)
    Dx = np.empty((N, n))
    for i in range(N):
        put(Dx[i], boxminus(mid, X[i], x))
    for i in range(N):
        for j in range(m):
            Dz[i, j] = E[i, j] - y[j]
    Pzz = weighted_cov(Dz, Wc, Dz)  # Σ Wcᵢ (hᵢ − ẑ)(hᵢ − ẑ)ᵀ
    S = symmetrize(mlin2(Pzz, 1.0, Ru, 1.0))  # S = P_zz + R
    Pxz = weighted_cov(Dx, vscale(Wc, -1.0), Dz)  # P_xz = Σ Wcᵢ (χᵢ ⊟ x)(hᵢ − ẑ)ᵀ
    # Statistical linearisation H = P_xzᵀ P⁻¹ lets the covariance update take the Joseph form
    # P = (I − K H) P (I − K H)ᵀ + K (S − H P Hᵀ) Kᵀ, which equals P − K S Kᵀ exactly and is a
    # sum of PSD terms (S − H P Hᵀ = R + P_zz − P_zx P⁻¹ P_xz ⪰ R).
    okp, LP = chol(P)
    if not okp:
        return (
            P_NOT_PD,
            emit_update(out_x, out_P, out_y, out_S, out_used, x, P, y, S, used),
            math.nan,
            False,
        )
    H = chol_solve(LP, Pxz).T.copy()
    Reff = symmetrize(mlin2(S, 1.0, mm(H, Pxz), -1.0))
    st, xn, Pn, nis, gated = _gain_update(mid, x, P, y, S, Pxz, Reff, H, gate)
    m_used = emit_update(out_x, out_P, out_y, out_S, out_used, xn, Pn, y, S, used)
    return st, m_used, nis, gated


# ---------------------------------------------------------------------------------------------
# one Bayes step (predict then update) in one call: one numba boundary instead of two
#
# The step kernels are the predict kernel followed by the update kernel inside one call (the
# tests compare them bit for bit with the two calls). The EKF's update takes, for a
# position-only pose measurement (the GNSS/mocap position case), a residual that evaluates only
# the rows it uses instead of the generic one (the same sums, in the same order, skipping the
# same zeros); the rest of the update is ekf_update's own (_ekf_tail).


@njit(cache=True)
def _position_only(iprm: np.ndarray, used: np.ndarray) -> bool:
    """True for a pose measurement of which only position components are used."""
    if iprm[IP_KIND] != MEAS_POSE:
        return False
    lim = 3 if iprm[IP_IS3D] == 1 else 2
    for r in range(used.size):  # noqa: SIM110 (a loop: numba compiles it without a generator)
        if used[r] >= lim:
            return False
    return True


@njit(cache=True)
def _position_residual(
    mid: int, ndx: int, iprm: np.ndarray, fprm: np.ndarray, x: np.ndarray, z: np.ndarray,
    used: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """:func:`meas_residual` of a pose measurement on its position rows only: y = z − (p + R t),
    H = ∂(p + R t)/∂δx through the kinematic Jacobian (the rows the generic code would select,
    with its sums and zero skips)."""
    p, Rwb, _, _, _, J = kinematics(mid, x, ndx)
    t = np.empty(3)
    nt = np.empty(3)
    for j in range(3):
        t[j] = fprm[FP_T_BS + j]
        nt[j] = -1.0 * t[j]
    Sk = np.zeros((3, 3))  # skew(−t)
    Sk[0, 1] = -nt[2]
    Sk[0, 2] = nt[1]
    Sk[1, 0] = nt[2]
    Sk[1, 2] = -nt[0]
    Sk[2, 0] = -nt[1]
    Sk[2, 1] = nt[0]
    is3d = iprm[IP_IS3D]
    m = used.size
    y = np.empty(m)
    H = np.zeros((m, ndx))
    g = np.empty(3)
    for r in range(m):
        i = used[r]
        acc = 0.0  # (R_wb t)_i
        for j in range(3):
            acc += Rwb[i, j] * t[j]
        ps = 1.0 * p[i] + 1.0 * acc  # p_sensor = p + R_wb t_bs
        y[r] = (z[i] if (is3d == 1 or i < 2) else 0.0) - ps
        for j in range(3):  # row i of G = R_wb [−t×] = ∂p_sensor/∂δθ
            g[j] = 0.0
        for q in range(3):
            a = Rwb[i, q]
            if a != 0.0:
                for j in range(3):
                    g[j] += a * Sk[q, j]
        # H row = D_i J with D_i = (e_i on K_P, g on K_TH), zeros skipped in ascending order
        for c in range(ndx):
            H[r, c] += 1.0 * J[K_P + i, c]
        for j in range(3):
            a = g[j]
            if a != 0.0:
                for c in range(ndx):
                    H[r, c] += a * J[K_TH + j, c]
    return y, H


@njit(cache=True)
def ekf_update_into(
    mid: int,
    ndx: int,
    iprm: np.ndarray,
    fprm: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    z: np.ndarray,
    R: np.ndarray,
    mask: int,
    gate: float,
    out_x: np.ndarray,
    out_P: np.ndarray,
    out_y: np.ndarray,
    out_S: np.ndarray,
    out_used: np.ndarray,
) -> tuple[int, int, float, bool]:
    """:func:`ekf_update`, bit for bit, with the lean residual of a position-only pose. The
    buffers hold the prior whenever the update is not applied (gated, nothing usable, S not
    positive definite)."""
    used = meas_select(iprm, z, R, mask)
    if _position_only(iprm, used):
        y, H = _position_residual(mid, ndx, iprm, fprm, x, z, used)
    else:
        y, H = meas_residual(mid, ndx, iprm, fprm, x, z, used, bool(1))  # y = z ⊟ h(x), H
    return _ekf_tail(mid, x, P, y, H, meas_noise(R, used), used, gate, out_x, out_P, out_y,
                     out_S, out_used)  # fmt: skip
