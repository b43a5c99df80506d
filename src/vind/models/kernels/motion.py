"""Motion-model kernels: f, F = ∂(f ⊟)/∂δx and Q by model id, the manifold operations and the
kinematics every rigid-body sensor sees (see :mod:`vind.models.kernels`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vind.models.kernels.base import (
    K_A,
    K_P,
    K_SIZE,
    K_TH,
    K_V,
    K_W,
    MOTION_AUGMENTED,
    MOTION_CV2D,
    MOTION_IMU3D,
    MOTION_LINEAR,
    MOTION_OMNI3D,
    MOTION_PLANAR_IMU,
    MOTION_POINT_FIRST,
    MOTION_POINT_LAST,
    MOTION_UNICYCLE2D,
    OMNI_TWO_D_STATES,
    TWO_D_VARIANCE,
    body_to_euler_rate,
    dot,
    euler_rate_to_body,
    lin2,
    lin3,
    m3,
    matrix_from_quat,
    matrix_from_rpy,
    mlin2,
    mm,
    mtv,
    mv,
    put,
    quat_conj,
    quat_exp,
    quat_log,
    quat_mul,
    rot_z,
    skew,
    so3_exp,
    so3_jr,
    unflatten,
    vscale,
    wrap,
)

# ---------------------------------------------------------------------------------------------
# motion models: f, F = ∂(f ⊟)/∂δx, Q


@njit(cache=True)
def linear_matrices(prm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = int(prm[0])
    nu = int(prm[1])
    F = unflatten(prm, int(2), n, n)  # noqa: UP018, RUF046 (non-literal)
    B = unflatten(prm, 2 + n * n, n, nu)
    return F, B


@njit(cache=True)
def _planar_imu(
    x: np.ndarray, u: np.ndarray, dt: float, want_F: bool
) -> tuple[np.ndarray, np.ndarray]:
    # x = [x, y, ẋ, ẏ, ψ, b_ax, b_ay, b_r], u = [a_x, a_y, ω_z] (body frame)
    w = u[2] - x[7]  # ψ̇ = ω_z − b_r
    pm = x[4] + 0.5 * w * dt  # heading at mid-interval
    c = math.cos(pm)
    s = math.sin(pm)
    abx = u[0] - x[5]
    aby = u[1] - x[6]
    awx = c * abx - s * aby  # a_world = R(ψ_m) (a − b_acc)
    awy = s * abx + c * aby
    h2 = 0.5 * dt * dt
    xn = x.copy()
    xn[0] = x[0] + x[2] * dt + h2 * awx  # p' = p + v dt + ½ a_w dt²
    xn[1] = x[1] + x[3] * dt + h2 * awy
    xn[2] = x[2] + awx * dt  # v' = v + a_w dt
    xn[3] = x[3] + awy * dt
    xn[4] = wrap(x[4] + w * dt)  # ψ' = ψ + (ω_z − b_r) dt
    if not want_F:
        return xn, np.empty((0, 0))
    F = np.eye(8)
    F[0, 2] = dt
    F[1, 3] = dt
    # ∂a_w/∂ψ_m = [−a_wy, a_wx]; ∂ψ_m/∂ψ = 1, ∂ψ_m/∂b_r = −dt/2
    F[0, 4] = -h2 * awy
    F[1, 4] = h2 * awx
    F[2, 4] = -dt * awy
    F[3, 4] = dt * awx
    # ∂a_w/∂b_ax = −[c, s], ∂a_w/∂b_ay = −[−s, c]
    F[0, 5] = -h2 * c
    F[0, 6] = h2 * s
    F[1, 5] = -h2 * s
    F[1, 6] = -h2 * c
    F[2, 5] = -dt * c
    F[2, 6] = dt * s
    F[3, 5] = -dt * s
    F[3, 6] = -dt * c
    F[0, 7] = 0.5 * dt * h2 * awy
    F[1, 7] = -0.5 * dt * h2 * awx
    F[2, 7] = 0.5 * dt * dt * awy
    F[3, 7] = -0.5 * dt * dt * awx
    F[4, 7] = -dt
    return xn, F


@njit(cache=True)
def _imu3d(
    prm: np.ndarray, x: np.ndarray, u: np.ndarray, dt: float, want_F: bool
) -> tuple[np.ndarray, np.ndarray]:
    # x = [p(3), v(3), q_wxyz(4), b_a(3), b_g(3)], u = [a_m(3), ω_m(3)], δx = [δp δv δθ δb_a δb_g]
    g = prm[0]
    R = matrix_from_quat(x[6:10])
    a = lin2(u[0:3], 1.0, x[10:13], -1.0)  # a = a_m − b_a
    w = lin2(u[3:6], 1.0, x[13:16], -1.0)  # ω = ω_m − b_g
    aw = mv(R, a)  # a_world = R a + g_w
    aw[2] -= g
    xn = x.copy()
    put(xn[0:3], lin3(x[0:3], 1.0, x[3:6], dt, aw, 0.5 * dt * dt))  # p' = p + v dt + ½ a_w dt²
    put(xn[3:6], lin2(x[3:6], 1.0, aw, dt))  # v' = v + a_w dt
    phi = vscale(w, dt)
    qn = quat_mul(x[6:10], quat_exp(phi))  # q' = q ⊗ Exp(ω dt)
    put(xn[6:10], vscale(qn, 1.0 / math.sqrt(dot(qn, qn))))
    if not want_F:
        return xn, np.empty((0, 0))
    F = np.eye(15)
    Ra = mm(R, skew(a))
    for i in range(3):
        F[i, 3 + i] = dt
        for j in range(3):
            F[i, 6 + j] = -0.5 * dt * dt * Ra[i, j]  # ∂p'/∂δθ = −½ R [a×] dt²
            F[i, 9 + j] = -0.5 * dt * dt * R[i, j]  # ∂p'/∂δb_a = −½ R dt²
            F[3 + i, 6 + j] = -dt * Ra[i, j]  # ∂v'/∂δθ = −R [a×] dt
            F[3 + i, 9 + j] = -dt * R[i, j]  # ∂v'/∂δb_a = −R dt
    Et = so3_exp(phi).T  # ∂δθ'/∂δθ = Exp(ω dt)ᵀ
    Jr = so3_jr(phi)  # ∂δθ'/∂δb_g = −J_r(ω dt) dt
    for i in range(3):
        for j in range(3):
            F[6 + i, 6 + j] = Et[i, j]
            F[6 + i, 12 + j] = -dt * Jr[i, j]
    return xn, F


@njit(cache=True)
def _omni3d(
    prm: np.ndarray, x: np.ndarray, dt: float, want_F: bool
) -> tuple[np.ndarray, np.ndarray]:
    # x = [x y z, roll pitch yaw, vx vy vz (body), vroll vpitch vyaw (body), ax ay az (body)]
    r = x[3]
    p = x[4]
    y = x[5]
    Rot = matrix_from_rpy(r, p, y)
    T = body_to_euler_rate(r, p)
    v = x[6:9]
    w = x[9:12]
    a = x[12:15]
    # The same sums as lin2/mv, in their order, written into xn: f runs once per sigma point
    # of a UKF and once per event of a replay, and each small temporary array is an allocation.
    h2 = 0.5 * dt * dt
    d0 = dt * v[0] + h2 * a[0]  # d = v dt + ½ a dt²
    d1 = dt * v[1] + h2 * a[1]
    d2 = dt * v[2] + h2 * a[2]
    xn = x.copy()
    for i in range(3):
        rd = ((0.0 + Rot[i, 0] * d0) + Rot[i, 1] * d1) + Rot[i, 2] * d2
        xn[i] = 1.0 * x[i] + 1.0 * rd  # p' = p + R(rpy) (v dt + ½ a dt²)
        tw = ((0.0 + T[i, 0] * w[0]) + T[i, 1] * w[1]) + T[i, 2] * w[2]
        xn[3 + i] = wrap(1.0 * x[3 + i] + dt * tw)  # rpy' = rpy + T(roll, pitch) ω dt
        xn[6 + i] = 1.0 * v[i] + dt * a[i]  # v' = v + a dt
    two_d = prm[0] != 0.0
    if two_d:
        for i in OMNI_TWO_D_STATES:
            xn[i] = 0.0
    if not want_F:
        return xn, np.empty((0, 0))
    d = lin2(v, dt, a, h2)
    F = np.eye(15)
    cr = math.cos(r)
    sr = math.sin(r)
    cp = math.cos(p)
    sp = math.sin(p)
    cy = math.cos(y)
    sy = math.sin(y)
    # ∂R/∂roll, ∂R/∂pitch, ∂R/∂yaw applied to d
    Rx = m3(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr)
    Ry = m3(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp)
    Rz = m3(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0)
    dRx = m3(0.0, 0.0, 0.0, 0.0, -sr, -cr, 0.0, cr, -sr)
    dRy = m3(-sp, 0.0, cp, 0.0, 0.0, 0.0, -cp, 0.0, -sp)
    dRz = m3(-sy, -cy, 0.0, cy, -sy, 0.0, 0.0, 0.0, 0.0)
    col_r = mv(Rz, mv(Ry, mv(dRx, d)))
    col_p = mv(Rz, mv(dRy, mv(Rx, d)))
    col_y = mv(dRz, mv(Ry, mv(Rx, d)))
    tp = sp / cp
    sec2 = 1.0 / (cp * cp)
    dTr = m3(0.0, cr * tp, -sr * tp, 0.0, -sr, -cr, 0.0, cr / cp, -sr / cp)
    dTp = m3(0.0, sr * sec2, cr * sec2, 0.0, 0.0, 0.0, 0.0, sr * sp * sec2, cr * sp * sec2)
    er = mv(dTr, w)
    ep = mv(dTp, w)
    for i in range(3):
        F[i, 3] = col_r[i]
        F[i, 4] = col_p[i]
        F[i, 5] = col_y[i]
        F[3 + i, 3] += er[i] * dt
        F[3 + i, 4] += ep[i] * dt
        F[6 + i, 12 + i] = dt
        for j in range(3):
            F[i, 6 + j] = Rot[i, j] * dt
            F[i, 12 + j] = 0.5 * dt * dt * Rot[i, j]
            F[3 + i, 9 + j] = T[i, j] * dt
    if two_d:
        for i in OMNI_TWO_D_STATES:
            for j in range(15):
                F[i, j] = 0.0
    return xn, F


@njit(cache=True)
def _cv2d(x: np.ndarray, dt: float, want_F: bool) -> tuple[np.ndarray, np.ndarray]:
    # x = [x, y, ψ, vx, vy, ψ̇] with (vx, vy) in the body frame
    c = math.cos(x[2])
    s = math.sin(x[2])
    xn = x.copy()
    xn[0] = x[0] + (c * x[3] - s * x[4]) * dt  # p' = p + R(ψ) v_b dt
    xn[1] = x[1] + (s * x[3] + c * x[4]) * dt
    xn[2] = wrap(x[2] + x[5] * dt)  # ψ' = ψ + ψ̇ dt
    if not want_F:
        return xn, np.empty((0, 0))
    F = np.eye(6)
    F[0, 2] = (-s * x[3] - c * x[4]) * dt
    F[0, 3] = c * dt
    F[0, 4] = -s * dt
    F[1, 2] = (c * x[3] - s * x[4]) * dt
    F[1, 3] = s * dt
    F[1, 4] = c * dt
    F[2, 5] = dt
    return xn, F


@njit(cache=True)
def _point_transition(prm: np.ndarray, dt: float) -> np.ndarray:
    """Φ(dt) = exp(A dt) of a point-mass model, A the shift from each derivative to the one
    below it (nilpotent, so the series ends): x_l' = Σ_{m ≥ l} x_m dt^(m−l) / (m−l)!."""
    dim = int(prm[0])
    order = int(prm[1])
    n = dim * order
    F = np.eye(n)
    for lo in range(order):
        c = 1.0
        for k in range(1, order - lo):
            c = c * dt / k
            for a in range(dim):
                F[lo * dim + a, (lo + k) * dim + a] = c
    return F


@njit(cache=True)
def _point_mass(
    prm: np.ndarray, x: np.ndarray, dt: float, want_F: bool
) -> tuple[np.ndarray, np.ndarray]:
    # x = [p, v(, a)], each block one entry per axis, world frame: x' = Φ(dt) x exactly
    F = _point_transition(prm, dt)
    return mv(F, x), (F if want_F else np.empty((0, 0)))


@njit(cache=True)
def _point_Q(prm: np.ndarray, Qc: np.ndarray, dt: float) -> np.ndarray:
    """Q = ∫₀^dt Φ(s) Q_c Φ(s)ᵀ ds exactly, Q_c the white-noise densities driving each state
    (on the highest derivative alone: the textbook continuous white-noise model)."""
    dim = int(prm[0])
    order = int(prm[1])
    n = dim * order
    Q = np.zeros((n, n))
    for i1 in range(n):
        l1 = i1 // dim
        a1 = i1 % dim
        for i2 in range(n):
            l2 = i2 // dim
            a2 = i2 % dim
            acc = 0.0
            for m1 in range(l1, order):
                k1 = m1 - l1
                for m2 in range(l2, order):
                    k2 = m2 - l2
                    q = Qc[m1 * dim + a1, m2 * dim + a2]
                    if q != 0.0:
                        # ∫ s^k1/k1! s^k2/k2! ds = dt^(k1+k2+1) / (k1! k2! (k1+k2+1))
                        acc += (
                            q
                            * dt ** (k1 + k2 + 1)
                            / (math.gamma(k1 + 1.0) * math.gamma(k2 + 1.0) * (k1 + k2 + 1))
                        )
            Q[i1, i2] = acc
    return Q


@njit(cache=True)
def _unicycle2d(x: np.ndarray, dt: float, want_F: bool) -> tuple[np.ndarray, np.ndarray]:
    # x = [x, y, ψ, v, ψ̇]; heading at mid-interval
    pm = x[2] + 0.5 * x[4] * dt
    c = math.cos(pm)
    s = math.sin(pm)
    xn = x.copy()
    xn[0] = x[0] + x[3] * c * dt  # x' = x + v cos(ψ + ½ψ̇dt) dt
    xn[1] = x[1] + x[3] * s * dt
    xn[2] = wrap(x[2] + x[4] * dt)
    if not want_F:
        return xn, np.empty((0, 0))
    F = np.eye(5)
    F[0, 2] = -x[3] * s * dt
    F[0, 3] = c * dt
    F[0, 4] = -0.5 * dt * dt * x[3] * s
    F[1, 2] = x[3] * c * dt
    F[1, 3] = s * dt
    F[1, 4] = 0.5 * dt * dt * x[3] * c
    F[2, 4] = dt
    return xn, F


@njit(cache=True)
def base_id(mid: int) -> int:
    """The base model's id of an augmented model's (the id itself otherwise)."""
    return mid - MOTION_AUGMENTED if mid >= MOTION_AUGMENTED else mid


@njit(cache=True)
def augmented_sizes(prm: np.ndarray) -> tuple[int, int, int]:
    """(nb_x, nb_dx, k) of an augmented model: base state and error sizes, extra states."""
    n = prm.size
    return int(prm[n - 3]), int(prm[n - 2]), int(prm[n - 1])


@njit(cache=True)
def motion_f(
    mid: int, prm: np.ndarray, x: np.ndarray, u: np.ndarray, dt: float, want_F: bool
) -> tuple[np.ndarray, np.ndarray]:
    """x' = f(x, u, dt) and (if ``want_F``) F = ∂(f(x ⊞ δx) ⊟ f(x))/∂δx."""
    if mid < MOTION_AUGMENTED:
        return _motion_f_base(mid, prm, x, u, dt, want_F)
    # augmented: the base on the head (its kernels read only the leading entries of prm), the
    # random-walk tail held: x_tail' = x_tail, F = blockdiag(F_base, I)
    nb_x, nb_dx, k = augmented_sizes(prm)
    xh, Fh = _motion_f_base(mid - MOTION_AUGMENTED, prm, x[0:nb_x].copy(), u, dt, want_F)
    xn = x.copy()
    put(xn[0:nb_x], xh)
    if not want_F:
        return xn, Fh
    F = np.eye(nb_dx + k)
    for i in range(nb_dx):
        for j in range(nb_dx):
            F[i, j] = Fh[i, j]
    return xn, F


@njit(cache=True)
def _motion_f_base(
    mid: int, prm: np.ndarray, x: np.ndarray, u: np.ndarray, dt: float, want_F: bool
) -> tuple[np.ndarray, np.ndarray]:
    if mid == MOTION_PLANAR_IMU:
        return _planar_imu(x, u, dt, want_F)
    if mid == MOTION_IMU3D:
        return _imu3d(prm, x, u, dt, want_F)
    if mid == MOTION_OMNI3D:
        return _omni3d(prm, x, dt, want_F)
    if mid == MOTION_CV2D:
        return _cv2d(x, dt, want_F)
    if mid == MOTION_UNICYCLE2D:
        return _unicycle2d(x, dt, want_F)
    if MOTION_POINT_FIRST <= mid <= MOTION_POINT_LAST:
        return _point_mass(prm, x, dt, want_F)
    # MOTION_LINEAR: x' = F x + B u
    F, B = linear_matrices(prm)
    xn = mv(F, x)
    if B.shape[1] > 0:
        xn = lin2(xn, 1.0, mv(B, u), 1.0)
    return xn, F


@njit(cache=True)
def motion_Q(
    mid: int, prm: np.ndarray, Qc: np.ndarray, x: np.ndarray, u: np.ndarray, dt: float
) -> np.ndarray:
    """Discrete process noise Q of one step of length dt (error-state dimension)."""
    if mid < MOTION_AUGMENTED:
        return _motion_Q_base(mid, prm, Qc, x, u, dt)
    # augmented: Q = blockdiag(Q_base, diag(σ² dt)), σ the random-walk densities [unit/√s]
    nb_x, nb_dx, k = augmented_sizes(prm)
    Qh = _motion_Q_base(mid - MOTION_AUGMENTED, prm, Qc, x[0:nb_x].copy(), u, dt)
    Q = np.zeros((nb_dx + k, nb_dx + k))
    for i in range(nb_dx):
        for j in range(nb_dx):
            Q[i, j] = Qh[i, j]
    base = prm.size - 3 - k
    for i in range(k):
        s = prm[base + i]
        Q[nb_dx + i, nb_dx + i] = s * s * dt
    return Q


@njit(cache=True)
def _motion_Q_base(
    mid: int, prm: np.ndarray, Qc: np.ndarray, x: np.ndarray, u: np.ndarray, dt: float
) -> np.ndarray:
    if mid == MOTION_LINEAR:
        return Qc.copy()  # given per step
    if mid == MOTION_IMU3D:
        # from noise densities: σ_a [m/s²/√Hz], σ_g [rad/s/√Hz], bias random walks σ_ba, σ_bg
        sa2 = prm[1] * prm[1]
        sg2 = prm[2] * prm[2]
        sba2 = prm[3] * prm[3]
        sbg2 = prm[4] * prm[4]
        Q = np.zeros((15, 15))
        for i in range(3):
            Q[i, i] = sa2 * dt * dt * dt / 3.0  # ∫ (t)² σ_a² dt
            Q[i, 3 + i] = sa2 * dt * dt / 2.0
            Q[3 + i, i] = sa2 * dt * dt / 2.0
            Q[3 + i, 3 + i] = sa2 * dt
            Q[6 + i, 6 + i] = sg2 * dt
            Q[9 + i, 9 + i] = sba2 * dt
            Q[12 + i, 12 + i] = sbg2 * dt
        return Q
    if MOTION_POINT_FIRST <= mid <= MOTION_POINT_LAST:
        return _point_Q(prm, Qc, dt)
    Q = mlin2(Qc, dt, Qc, 0.0)  # Q = Q_c dt (robot_localization's convention)
    if mid == MOTION_OMNI3D and prm[0] != 0.0:
        for i in OMNI_TWO_D_STATES:
            for j in range(15):
                Q[i, j] = 0.0
                Q[j, i] = 0.0
            Q[i, i] = TWO_D_VARIANCE
    return Q


@njit(cache=True)
def _wrap_indices(mid: int) -> tuple[int, int]:
    """Range [lo, hi) of the angle components of a vector-state model (hi = lo if none): the
    table's ``angle_range`` (a branch per model: read from a global constant instead, the
    kernels calling this one were compiled anew in every process; tests check the two agree)."""
    mid = base_id(mid)
    if mid == MOTION_PLANAR_IMU:
        return 4, 5
    if mid == MOTION_OMNI3D:
        return 3, 6
    if mid in (MOTION_CV2D, MOTION_UNICYCLE2D):
        return 2, 3
    return 0, 0


@njit(cache=True)
def boxplus(mid: int, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """x ⊞ δx: vector addition, angles wrapped, quaternion q ⊗ Exp(δθ).

    An augmented model's tail (after the base's entries) is a vector: for imu3d it continues
    the bias block, otherwise the whole state is a vector whose angles are the base's."""
    if base_id(mid) == MOTION_IMU3D:
        xn = np.empty(x.size)
        put(xn[0:6], lin2(x[0:6], 1.0, dx[0:6], 1.0))
        q = quat_mul(x[6:10], quat_exp(dx[6:9]))
        put(xn[6:10], vscale(q, 1.0 / math.sqrt(dot(q, q))))
        put(xn[10:], lin2(x[10:], 1.0, dx[9:], 1.0))
        return xn
    xn = lin2(x, 1.0, dx, 1.0)
    lo, hi = _wrap_indices(mid)
    for i in range(lo, hi):
        xn[i] = wrap(xn[i])
    return xn


@njit(cache=True)
def reset_covariance(mid: int, dx: np.ndarray, P: np.ndarray) -> np.ndarray:
    """The error-state reset after ``x ⊞ δx``: P ← G P Gᵀ with G = I − ½[δθ×] on the
    orientation block (imu3d's quaternion; an error δθ about the old nominal becomes one about
    the new, δθ⁺ ≈ δθ − δθ̂ − ½ δθ̂ × δθ); every other model's P is returned as it is."""
    if base_id(mid) != MOTION_IMU3D:
        return P
    n = P.shape[0]
    G = np.eye(3)
    Sk = skew(dx[6:9])
    for i in range(3):
        for j in range(3):
            G[i, j] -= 0.5 * Sk[i, j]
    A = P.copy()  # rows 6..8: G P
    for i in range(3):
        for c in range(n):
            acc = 0.0
            for j in range(3):
                acc += G[i, j] * P[6 + j, c]
            A[6 + i, c] = acc
    B = A.copy()  # columns 6..8: (G P) Gᵀ
    for r in range(n):
        for i in range(3):
            acc = 0.0
            for j in range(3):
                acc += A[r, 6 + j] * G[i, j]
            B[r, 6 + i] = acc
    for i in range(n):  # symmetric to the last bit
        for j in range(i):
            v = 0.5 * (B[i, j] + B[j, i])
            B[i, j] = v
            B[j, i] = v
    return B


@njit(cache=True)
def boxminus(mid: int, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """x1 ⊟ x2 (so that x2 ⊞ (x1 ⊟ x2) = x1): angles wrapped, quaternion Log(q2⁻¹ ⊗ q1)."""
    if base_id(mid) == MOTION_IMU3D:
        d = np.empty(x1.size - 1)
        put(d[0:6], lin2(x1[0:6], 1.0, x2[0:6], -1.0))
        put(d[6:9], quat_log(quat_mul(quat_conj(x2[6:10]), x1[6:10])))
        put(d[9:], lin2(x1[10:], 1.0, x2[10:], -1.0))
        return d
    d = lin2(x1, 1.0, x2, -1.0)
    lo, hi = _wrap_indices(mid)
    for i in range(lo, hi):
        d[i] = wrap(d[i])
    return d


# ---------------------------------------------------------------------------------------------
# kinematics: what a rigid-body sensor sees, from any motion model's state


@njit(cache=True)
def kinematics(
    mid: int, x: np.ndarray, ndx: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Body kinematics of the state and its Jacobian.

    Returns p_world (3), R_world_body (3, 3), v_body (3), ω_body (3), a_body (3) and
    J = ∂(p, δθ, v_b, ω_b, a_b)/∂δx, shape (15, ndx). Quantities a model does not hold are zero
    with zero rows (the Python layer refuses masks that would need them). An augmented model's
    are its base's, with zero columns for the extra states.
    """
    mid = base_id(mid)
    p = np.zeros(3)
    vb = np.zeros(3)
    wb = np.zeros(3)
    ab = np.zeros(3)
    J = np.zeros((K_SIZE, ndx))
    if mid == MOTION_IMU3D:
        put(p, x[0:3])
        R = matrix_from_quat(x[6:10])
        vb = mtv(R, x[3:6])  # v_b = Rᵀ v_w
        Sv = skew(vb)
        for i in range(3):
            J[K_P + i, i] = 1.0
            J[K_TH + i, 6 + i] = 1.0
            for j in range(3):
                J[K_V + i, 3 + j] = R[j, i]
                J[K_V + i, 6 + j] = Sv[i, j]  # (R Exp(δθ))ᵀ v = v_b + [v_b×] δθ
        return p, R, vb, wb, ab, J
    if mid == MOTION_OMNI3D:
        put(p, x[0:3])
        R = matrix_from_rpy(x[3], x[4], x[5])
        E = euler_rate_to_body(x[3], x[4])
        put(vb, x[6:9])
        put(wb, x[9:12])
        put(ab, x[12:15])
        for i in range(3):
            J[K_P + i, i] = 1.0
            J[K_V + i, 6 + i] = 1.0
            J[K_W + i, 9 + i] = 1.0
            J[K_A + i, 12 + i] = 1.0
            for j in range(3):
                J[K_TH + i, 3 + j] = E[i, j]  # δθ_body = E(roll, pitch) δrpy
        return p, R, vb, wb, ab, J
    if mid == MOTION_PLANAR_IMU:
        p[0] = x[0]
        p[1] = x[1]
        R = rot_z(x[4])
        c = R[0, 0]
        s = R[1, 0]
        vb[0] = c * x[2] + s * x[3]  # v_b = R(ψ)ᵀ v_w
        vb[1] = -s * x[2] + c * x[3]
        J[K_P, 0] = 1.0
        J[K_P + 1, 1] = 1.0
        J[K_TH + 2, 4] = 1.0
        J[K_V, 2] = c
        J[K_V, 3] = s
        J[K_V, 4] = vb[1]
        J[K_V + 1, 2] = -s
        J[K_V + 1, 3] = c
        J[K_V + 1, 4] = -vb[0]
        return p, R, vb, wb, ab, J
    if mid in (MOTION_CV2D, MOTION_UNICYCLE2D):
        p[0] = x[0]
        p[1] = x[1]
        R = rot_z(x[2])
        J[K_P, 0] = 1.0
        J[K_P + 1, 1] = 1.0
        J[K_TH + 2, 2] = 1.0
        if mid == MOTION_CV2D:
            vb[0] = x[3]
            vb[1] = x[4]
            wb[2] = x[5]
            J[K_V, 3] = 1.0
            J[K_V + 1, 4] = 1.0
            J[K_W + 2, 5] = 1.0
        else:
            vb[0] = x[3]
            wb[2] = x[4]
            J[K_V, 3] = 1.0
            J[K_W + 2, 4] = 1.0
        return p, R, vb, wb, ab, J
    if MOTION_POINT_FIRST <= mid <= MOTION_POINT_LAST:
        # no orientation: the body axes are the world's, so v_b and a_b are the world-frame
        # derivatives the state holds; the ids run cv2d, ca2d, cv3d, ca3d
        dim = 2 if mid - MOTION_POINT_FIRST < 2 else 3
        order = 2 if (mid - MOTION_POINT_FIRST) % 2 == 0 else 3
        for a in range(dim):
            p[a] = x[a]
            vb[a] = x[dim + a]
            J[K_P + a, a] = 1.0
            J[K_V + a, dim + a] = 1.0
            if order == 3:
                ab[a] = x[2 * dim + a]
                J[K_A + a, 2 * dim + a] = 1.0
        return p, np.eye(3), vb, wb, ab, J
    return p, np.eye(3), vb, wb, ab, J
