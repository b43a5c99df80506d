"""The models' compiled building blocks: ids and parameter layouts, loop helpers for small
dense algebra, and the SO(3) helpers (see :mod:`vind.models.kernels`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vind.layouts import MOTION_AUGMENTED_OFFSET, MOTION_LAYOUTS, MOTION_LINEAR_KERNEL_ID

# ---------------------------------------------------------------------------------------------
# model ids (stable numbers: they are baked into the cached kernels), from the layout table

MOTION_LINEAR = MOTION_LINEAR_KERNEL_ID
MOTION_PLANAR_IMU = MOTION_LAYOUTS["planar_imu"].kernel_id
MOTION_IMU3D = MOTION_LAYOUTS["imu3d"].kernel_id
MOTION_OMNI3D = MOTION_LAYOUTS["omni3d"].kernel_id
MOTION_CV2D = MOTION_LAYOUTS["cv2d"].kernel_id
MOTION_UNICYCLE2D = MOTION_LAYOUTS["unicycle2d"].kernel_id
#: the point-mass models (constant velocity / acceleration, 2D / 3D) share one kernel, their
#: ``prm`` being (dim, order); these bound their ids
MOTION_POINT_FIRST = MOTION_LAYOUTS["point_cv2d"].kernel_id
MOTION_POINT_LAST = MOTION_LAYOUTS["point_ca3d"].kernel_id
#: offset of an augmented model's id: ``base id + MOTION_AUGMENTED`` is the base model with k
#: random-walk states appended to x and δx (calibration states, e.g. a range scale and bias).
#: Its ``prm`` is the base's followed by the k random-walk densities σ and (nb_x, nb_dx, k);
#: its ``Qc`` is the base's. F = blockdiag(F_base, I), Q = blockdiag(Q_base, diag(σ² dt)), ⊞/⊟
#: are the base's on the head and vector arithmetic on the tail, and the kinematics are the
#: base's with zero Jacobian columns for the extra states.
MOTION_AUGMENTED = MOTION_AUGMENTED_OFFSET

MEAS_LINEAR = 0
MEAS_POSE = 1
MEAS_TWIST = 2
MEAS_ACCEL = 3
MEAS_RANGE = 4

# layout of a measurement model's integer parameters ``iprm``
IP_KIND = 0  # MEAS_*
IP_IS3D = 1  # 1 for the 3D messages
IP_DIM = 2  # number of covariance components of the message (3 or 6; m for linear)
IP_MASK = 3  # configured mask, bit i = component i
IP_GRAVITY_REMOVED = 4  # accelerometer: 1 if the message has gravity removed
IP_NX = 5  # linear: number of state entries (columns of H)
IP_RANGE_SCALE_X = 6  # range: index in x of an estimated scale state (-1: fixed scale)
IP_RANGE_SCALE_DX = 7  # range: its index in δx
IP_RANGE_BIAS_X = 8  # range: index in x of an estimated bias state (-1: fixed bias)
IP_RANGE_BIAS_DX = 9  # range: its index in δx
IP_YAW_OFFSET_X = 10  # pose: index in x of an estimated heading-reference offset (-1: fixed)
IP_YAW_OFFSET_DX = 11  # pose: its index in δx
IP_SIZE = 12

# layout of a measurement model's float parameters ``fprm`` (rigid-body kinds)
FP_R_BS = 0  # 9 entries, R_body_sensor row-major
FP_T_BS = 9  # 3 entries, t_body_sensor [m]
FP_GRAVITY = 12  # g [m/s²]
FP_BEACON = 13  # range: beacon position in the world frame [m], 3 entries
FP_RANGE_SCALE = 16  # range: the fixed scale when only the bias is estimated
FP_RANGE_BIAS = 17  # range: the fixed bias [m] when only the scale is estimated
FP_YAW_OFFSET = 18  # pose: the fixed heading-reference offset [rad] (when not estimated)
FP_SIZE = 19

# rows of the kinematic Jacobian J = ∂k/∂δx returned by ``kinematics``
K_P = 0  # position of the body origin in the world frame (3)
K_TH = 3  # orientation perturbation δθ, body frame (3)
K_V = 6  # body-frame linear velocity (3)
K_W = 9  # body-frame angular velocity (3)
K_A = 12  # body-frame linear acceleration (3)
K_SIZE = 15

# two_d mode of the omni model: these states are held at zero with this tiny variance
TWO_D_VARIANCE = 1e-9
OMNI_TWO_D_STATES = (2, 3, 4, 8, 9, 10, 14)

# status codes returned by the filter kernels
OK = 0
P_NOT_PD = 1
S_NOT_PD = 2

_PI = math.pi
_TWO_PI = 2.0 * math.pi


# ---------------------------------------------------------------------------------------------
# element-wise helpers: explicit loops instead of numpy array expressions, each of which numba
# compiles into a kernel of its own (~0.1 s of cold compile per expression)


@njit(cache=True)
def lin2(a: np.ndarray, sa: float, b: np.ndarray, sb: float) -> np.ndarray:
    """sa a + sb b (1-D)."""
    out = np.empty(a.size)
    for i in range(a.size):
        out[i] = sa * a[i] + sb * b[i]
    return out


@njit(cache=True)
def lin3(
    a: np.ndarray, sa: float, b: np.ndarray, sb: float, c: np.ndarray, sc: float
) -> np.ndarray:
    """sa a + sb b + sc c (1-D)."""
    out = np.empty(a.size)
    for i in range(a.size):
        out[i] = sa * a[i] + sb * b[i] + sc * c[i]
    return out


@njit(cache=True)
def vscale(a: np.ndarray, s: float) -> np.ndarray:
    """s a (1-D)."""
    out = np.empty(a.size)
    for i in range(a.size):
        out[i] = s * a[i]
    return out


@njit(cache=True)
def mlin2(A: np.ndarray, sa: float, B: np.ndarray, sb: float) -> np.ndarray:
    """sa A + sb B (2-D, any layout; C-contiguous result)."""
    n, m = A.shape
    out = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            out[i, j] = sa * A[i, j] + sb * B[i, j]
    return out


@njit(cache=True)
def mlin3(
    A: np.ndarray, sa: float, B: np.ndarray, sb: float, C: np.ndarray, sc: float
) -> np.ndarray:
    """sa A + sb B + sc C (2-D)."""
    n, m = A.shape
    out = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            out[i, j] = sa * A[i, j] + sb * B[i, j] + sc * C[i, j]
    return out


@njit(cache=True)
def put(dst: np.ndarray, src: np.ndarray) -> None:
    """dst[:] = src element by element (pass a view: ``put(x[3:6], v)``). A slice assignment
    would compile numba's shape-mismatch error path, seconds of string formatting code."""
    for i in range(src.size):
        dst[i] = src[i]


@njit(cache=True)
def dot(a: np.ndarray, b: np.ndarray) -> float:
    """aᵀ b."""
    acc = 0.0
    for i in range(a.size):
        acc += a[i] * b[i]
    return acc


@njit(cache=True)
def mv(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """A v."""
    n, k = A.shape
    out = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for j in range(k):
            acc += A[i, j] * v[j]
        out[i] = acc
    return out


@njit(cache=True)
def mtv(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Aᵀ v."""
    n, k = A.shape
    out = np.zeros(k)
    for i in range(n):
        vi = v[i]
        for j in range(k):
            out[j] += A[i, j] * vi
    return out


@njit(cache=True)
def mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A B by loops, skipping zeros of A (small and sparse products: BLAS call overhead and
    the allocation dominate below ~10x10)."""
    n, k = A.shape
    m = B.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for q in range(k):
            a = A[i, q]
            if a != 0.0:
                for j in range(m):
                    out[i, j] += a * B[q, j]
    return out


@njit(cache=True)
def mtm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Aᵀ B."""
    k, n = A.shape
    m = B.shape[1]
    out = np.zeros((n, m))
    for q in range(k):
        for i in range(n):
            a = A[q, i]
            if a != 0.0:
                for j in range(m):
                    out[i, j] += a * B[q, j]
    return out


@njit(cache=True)
def mmt(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A Bᵀ."""
    n, k = A.shape
    m = B.shape[0]
    out = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for q in range(k):
                acc += A[i, q] * B[j, q]
            out[i, j] = acc
    return out


@njit(cache=True)
def sandwich(A: np.ndarray, P: np.ndarray) -> np.ndarray:
    """A P Aᵀ skipping the zeros of A (F and I − K H are sparse: identity plus a few terms)."""
    n, k = A.shape
    AP = mm(A, P)
    out = np.zeros((n, n))
    for j in range(n):
        for q in range(k):
            a = A[j, q]
            if a != 0.0:
                for i in range(n):
                    out[i, j] += AP[i, q] * a
    return out


@njit(cache=True)
def unflatten(a: np.ndarray, start: int, n: int, m: int) -> np.ndarray:
    """(n, m) matrix from a[start : start + n m], row-major (no reshape: its error path alone
    costs seconds of compile). Callers pass the ints through ``int()``: a literal argument
    would compile a specialisation per value."""
    out = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            out[i, j] = a[start + i * m + j]
    return out


@njit(cache=True)
def eye_plus(a: float, K: np.ndarray, b: float, K2: np.ndarray) -> np.ndarray:
    """I + a K + b K2 (3x3)."""
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = a * K[i, j] + b * K2[i, j] + (1.0 if i == j else 0.0)
    return out


# ---------------------------------------------------------------------------------------------
# scalar and SO(3) helpers


@njit(cache=True)
def m3(
    a00: float,
    a01: float,
    a02: float,
    a10: float,
    a11: float,
    a12: float,
    a20: float,
    a21: float,
    a22: float,
) -> np.ndarray:
    """A 3x3 matrix from its entries, row by row (``np.array`` of nested lists builds typed
    lists first inside a kernel)."""
    A = np.empty((3, 3))
    A[0, 0] = a00
    A[0, 1] = a01
    A[0, 2] = a02
    A[1, 0] = a10
    A[1, 1] = a11
    A[1, 2] = a12
    A[2, 0] = a20
    A[2, 1] = a21
    A[2, 2] = a22
    return A


@njit(cache=True)
def wrap(a: float) -> float:
    """Angle wrapped to [-π, π)."""
    return a - _TWO_PI * math.floor((a + _PI) / _TWO_PI)


@njit(cache=True)
def skew(v: np.ndarray) -> np.ndarray:
    """[v×] such that [v×] w = v × w."""
    S = np.zeros((3, 3))
    S[0, 1] = -v[2]
    S[0, 2] = v[1]
    S[1, 0] = v[2]
    S[1, 2] = -v[0]
    S[2, 0] = -v[1]
    S[2, 1] = v[0]
    return S


@njit(cache=True)
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    c = np.empty(3)
    c[0] = a[1] * b[2] - a[2] * b[1]
    c[1] = a[2] * b[0] - a[0] * b[2]
    c[2] = a[0] * b[1] - a[1] * b[0]
    return c


@njit(cache=True)
def so3_exp(phi: np.ndarray) -> np.ndarray:
    """Rotation matrix Exp(φ) (Rodrigues), series near φ = 0."""
    th2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
    if th2 < 1e-16:
        a = 1.0 - th2 / 6.0
        b = 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / th2
    K = skew(phi)
    return eye_plus(a, K, b, mm(K, K))


@njit(cache=True)
def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """q_wxyz of a rotation matrix (Shepperd's method), w ≥ 0."""
    q = np.empty(4)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q[0] = 0.25 * s
        q[1] = (R[2, 1] - R[1, 2]) / s
        q[2] = (R[0, 2] - R[2, 0]) / s
        q[3] = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q[0] = (R[2, 1] - R[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (R[0, 1] + R[1, 0]) / s
        q[3] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q[0] = (R[0, 2] - R[2, 0]) / s
        q[1] = (R[0, 1] + R[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q[0] = (R[1, 0] - R[0, 1]) / s
        q[1] = (R[0, 2] + R[2, 0]) / s
        q[2] = (R[1, 2] + R[2, 1]) / s
        q[3] = 0.25 * s
    if q[0] < 0.0:
        return vscale(q, -1.0 / math.sqrt(dot(q, q)))
    return vscale(q, 1.0 / math.sqrt(dot(q, q)))


@njit(cache=True)
def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vector φ of a unit q_wxyz (|φ| ≤ π), series near the identity."""
    w = q[0]
    v = q[1:4].copy()
    if w < 0.0:
        w = -w
        v = vscale(v, -1.0)
    n = math.sqrt(dot(v, v))
    if n < 1e-8:
        # φ = 2 atan2(n, w) v / n ≈ 2 v / w (1 - n²/(3 w²))
        return vscale(v, (2.0 / w) * (1.0 - n * n / (3.0 * w * w)))
    return vscale(v, 2.0 * math.atan2(n, w) / n)


@njit(cache=True)
def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector φ with Exp(φ) = R, robust up to and at |φ| = π (through q)."""
    return quat_log(quat_from_matrix(R))


@njit(cache=True)
def quat_exp(phi: np.ndarray) -> np.ndarray:
    """q_wxyz of the rotation vector φ."""
    th2 = dot(phi, phi)
    q = np.empty(4)
    if th2 < 1e-16:
        q[0] = 1.0 - th2 / 8.0
        s = 0.5 - th2 / 48.0
    else:
        th = math.sqrt(th2)
        q[0] = math.cos(0.5 * th)
        s = math.sin(0.5 * th) / th
    q[1] = s * phi[0]
    q[2] = s * phi[1]
    q[3] = s * phi[2]
    return q


@njit(cache=True)
def quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p ⊗ q (w,x,y,z)."""
    r = np.empty(4)
    r[0] = p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3]
    r[1] = p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2]
    r[2] = p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1]
    r[3] = p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0]
    return r


@njit(cache=True)
def quat_conj(q: np.ndarray) -> np.ndarray:
    r = vscale(q, -1.0)
    r[0] = q[0]
    return r


@njit(cache=True)
def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """R(q) of a q_wxyz (normalised first)."""
    n = math.sqrt(dot(q, q))
    w = q[0] / n
    x = q[1] / n
    y = q[2] / n
    z = q[3] / n
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return R


@njit(cache=True)
def so3_jr(phi: np.ndarray) -> np.ndarray:
    """Right Jacobian J_r(φ): Exp(φ + δ) ≈ Exp(φ) Exp(J_r(φ) δ)."""
    th2 = dot(phi, phi)
    K = skew(phi)
    if th2 < 1e-12:
        return eye_plus(-0.5, K, 1.0 / 6.0, mm(K, K))
    th = math.sqrt(th2)
    return eye_plus(-(1.0 - math.cos(th)) / th2, K, (th - math.sin(th)) / (th2 * th), mm(K, K))


@njit(cache=True)
def so3_jl_inv(phi: np.ndarray) -> np.ndarray:
    """Inverse left Jacobian J_l⁻¹(φ): Log(Exp(δ) Exp(φ)) ≈ φ + J_l⁻¹(φ) δ."""
    th2 = dot(phi, phi)
    K = skew(phi)
    if th2 < 1e-12:
        return eye_plus(-0.5, K, 1.0 / 12.0, mm(K, K))
    th = math.sqrt(th2)
    c = 1.0 / th2 - (1.0 + math.cos(th)) / (2.0 * th * math.sin(th))
    return eye_plus(-0.5, K, c, mm(K, K))


@njit(cache=True)
def matrix_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (ROS fixed-axis roll, pitch, yaw)."""
    cr = math.cos(roll)
    sr = math.sin(roll)
    cp = math.cos(pitch)
    sp = math.sin(pitch)
    cy = math.cos(yaw)
    sy = math.sin(yaw)
    R = np.empty((3, 3))
    R[0, 0] = cy * cp
    R[0, 1] = cy * sp * sr - sy * cr
    R[0, 2] = cy * sp * cr + sy * sr
    R[1, 0] = sy * cp
    R[1, 1] = sy * sp * sr + cy * cr
    R[1, 2] = sy * sp * cr - cy * sr
    R[2, 0] = -sp
    R[2, 1] = cp * sr
    R[2, 2] = cp * cr
    return R


@njit(cache=True)
def rpy_from_matrix(R: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    out = np.empty(3)
    out[0] = math.atan2(R[2, 1], R[2, 2])
    out[1] = math.asin(min(1.0, max(-1.0, -R[2, 0])))
    out[2] = math.atan2(R[1, 0], R[0, 0])
    return out


@njit(cache=True)
def euler_rate_to_body(roll: float, pitch: float) -> np.ndarray:
    """E with ω_body = E [roll̇, pitcḣ, yaẇ]ᵀ; also δθ_body = E δ(rpy)."""
    cr = math.cos(roll)
    sr = math.sin(roll)
    cp = math.cos(pitch)
    sp = math.sin(pitch)
    E = np.zeros((3, 3))
    E[0, 0] = 1.0
    E[0, 2] = -sp
    E[1, 1] = cr
    E[1, 2] = sr * cp
    E[2, 1] = -sr
    E[2, 2] = cr * cp
    return E


@njit(cache=True)
def body_to_euler_rate(roll: float, pitch: float) -> np.ndarray:
    """T = E⁻¹: [roll̇, pitcḣ, yaẇ]ᵀ = T ω_body (robot_localization's transfer-function block)."""
    cr = math.cos(roll)
    sr = math.sin(roll)
    cp = math.cos(pitch)
    tp = math.tan(pitch)
    T = np.zeros((3, 3))
    T[0, 0] = 1.0
    T[0, 1] = sr * tp
    T[0, 2] = cr * tp
    T[1, 1] = cr
    T[1, 2] = -sr
    T[2, 1] = sr / cp
    T[2, 2] = cr / cp
    return T


@njit(cache=True)
def rot_z(yaw: float) -> np.ndarray:
    c = math.cos(yaw)
    s = math.sin(yaw)
    R = np.eye(3)
    R[0, 0] = c
    R[0, 1] = -s
    R[1, 0] = s
    R[1, 1] = c
    return R
