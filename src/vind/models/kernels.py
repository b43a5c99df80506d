"""Numba kernels of the motion and measurement models (the hot path of every filter).

Everything here is ``@njit(cache=True)``, typed on float64 C-contiguous arrays and int64
scalars only, so that one compiled specialisation serves every model: a model is selected by
an integer id (``MOTION_*``, ``MEAS_*``) that a branch inside the kernel dispatches on, and
carries its parameters as plain arrays. Jitted functions passed as first-class arguments
instead would go through numba's dispatcher at every call and never be cached across processes
(numba keys the cache on the dispatcher object); an integer id is a plain branch. The ids come
from the layout table (:mod:`vind.layouts`).

Compile-time notes (cold cache): numba array expressions (``a + b * c`` on arrays) each become
a kernel of their own, and ``reshape`` drags in string formatting for its error path, so the
code below uses small loop helpers instead; ``inline="always"`` compiles slower than plain
calls. Boolean flags are passed as ``bool(1)``/``bool(0)``: a literal ``True``
argument compiles a separate specialisation of the callee.

Conventions (see ``docs/estimation.md``):

* Quaternions are ``q_wxyz`` (w first), Hamilton product, ``R(q)`` maps body to world.
* Orientation perturbations are on the right, in the body frame: ``R' = R Exp(δθ)``.
* Euler angles are ROS/robot_localization's: ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
* The small SO(3) helpers below duplicate ``vind.geometry`` inside nopython code; the unit tests
  check them against ``vind.geometry`` and ``scipy.spatial.transform.Rotation``.
"""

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
IP_SIZE = 10

# layout of a measurement model's float parameters ``fprm`` (rigid-body kinds)
FP_R_BS = 0  # 9 entries, R_body_sensor row-major
FP_T_BS = 9  # 3 entries, t_body_sensor [m]
FP_GRAVITY = 12  # g [m/s²]
FP_BEACON = 13  # range: beacon position in the world frame [m], 3 entries
FP_RANGE_SCALE = 16  # range: the fixed scale when only the bias is estimated
FP_RANGE_BIAS = 17  # range: the fixed bias [m] when only the scale is estimated
FP_SIZE = 18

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
    d = lin2(v, dt, a, 0.5 * dt * dt)
    xn = x.copy()
    put(xn[0:3], lin2(x[0:3], 1.0, mv(Rot, d), 1.0))  # p' = p + R(rpy) (v dt + ½ a dt²)
    put(xn[3:6], lin2(x[3:6], 1.0, mv(T, w), dt))  # rpy' = rpy + T(roll, pitch) ω dt
    put(xn[6:9], lin2(v, 1.0, a, dt))  # v' = v + a dt
    for i in range(3, 6):
        xn[i] = wrap(xn[i])
    two_d = prm[0] != 0.0
    if two_d:
        for i in OMNI_TWO_D_STATES:
            xn[i] = 0.0
    if not want_F:
        return xn, np.empty((0, 0))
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
    return p, np.eye(3), vb, wb, ab, J


# ---------------------------------------------------------------------------------------------
# measurement models


@njit(cache=True)
def _component_index3(is3d: int, i: int) -> int:
    """Index in the 6-component 3D layout of component i of the message."""
    if is3d == 1:
        return i
    if i == 2:
        return 5  # 2D: (x, y, yaw) → (x, y, ·, ·, ·, yaw)
    return i


@njit(cache=True)
def meas_select(iprm: np.ndarray, z: np.ndarray, R: np.ndarray, mask_bits: int) -> np.ndarray:
    """Message components used: in the mask and with finite value and covariance row."""
    kind = iprm[IP_KIND]
    dim = iprm[IP_DIM]
    bits = mask_bits & iprm[IP_MASK]
    cand = np.zeros(dim, dtype=np.bool_)
    q_ok = True
    if kind == MEAS_POSE and iprm[IP_IS3D] == 1:
        for k in range(3, 7):
            if not np.isfinite(z[k]):
                q_ok = False
    for i in range(dim):
        if (bits >> i) & 1 == 0:
            continue
        if kind == MEAS_POSE and iprm[IP_IS3D] == 1 and i >= 3:
            ok = q_ok
        else:
            ok = bool(np.isfinite(z[i]))
        cand[i] = ok
    n = 0
    used = np.empty(dim, dtype=np.int64)
    for i in range(dim):
        if not cand[i]:
            continue
        ok = True
        for j in range(dim):
            if cand[j] and not np.isfinite(R[i, j]):
                ok = False
        if ok:
            used[n] = i
            n += 1
    return used[:n].copy()


@njit(cache=True)
def meas_residual(
    mid: int,
    ndx: int,
    iprm: np.ndarray,
    fprm: np.ndarray,
    x: np.ndarray,
    z: np.ndarray,
    used: np.ndarray,
    want_H: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """Innovation y = z ⊟ h(x) on the used components and H = −∂y/∂δx (y ≈ y₀ − H δx)."""
    kind = iprm[IP_KIND]
    m = used.size
    y = np.empty(m)
    if kind == MEAS_LINEAR:
        nx = iprm[IP_NX]
        Hl = unflatten(fprm, int(0), iprm[IP_DIM], nx)  # noqa: UP018, RUF046
        hx = mv(Hl, x)  # h = H x
        H = np.zeros((m, ndx)) if want_H else np.empty((0, 0))
        for r in range(m):
            y[r] = z[used[r]] - hx[used[r]]
            if want_H:
                put(H[r], Hl[used[r]])
        return y, H
    p, Rwb, vb, wb, ab, J = kinematics(mid, x, ndx)
    Rbs = unflatten(fprm, int(FP_R_BS), int(3), int(3))  # noqa: UP018, RUF046
    t = fprm[FP_T_BS : FP_T_BS + 3].copy()
    is3d = iprm[IP_IS3D]
    e = np.zeros(6)  # full residual in the 3D component layout
    D = np.zeros((6, K_SIZE))  # −∂e/∂k on the kinematic quantities (k = p, δθ, v, ω, a)
    if kind == MEAS_RANGE:
        d = lin3(p, 1.0, mv(Rwb, t), 1.0, fprm[FP_BEACON : FP_BEACON + 3], -1.0)
        rng = math.sqrt(dot(d, d))
        si = iprm[IP_RANGE_SCALE_X]
        bi = iprm[IP_RANGE_BIAS_X]
        estimated = si >= 0 or bi >= 0 or fprm[FP_RANGE_SCALE] != 1.0 or fprm[FP_RANGE_BIAS] != 0.0
        sc = 1.0
        if estimated:  # h = s ‖p + R t − b‖ + bias, s and bias states or fixed values
            sc = x[si] if si >= 0 else fprm[FP_RANGE_SCALE]
            bias = x[bi] if bi >= 0 else fprm[FP_RANGE_BIAS]
            e[0] = z[0] - (sc * rng + bias)
        else:
            e[0] = z[0] - rng  # h = ‖p + R t − b‖
        uvec = vscale(d, sc / max(rng, 1e-12))
        G = mm(Rwb, skew(vscale(t, -1.0)))
        gu = mtv(G, uvec)
        for j in range(3):
            D[0, K_P + j] = uvec[j]
            D[0, K_TH + j] = gu[j]
        y[0] = e[0]
        D1 = np.zeros((1, K_SIZE))
        put(D1[0], D[0])
        H = mm(D1, J) if want_H else np.empty((0, 0))
        if want_H and estimated:
            if si >= 0:
                H[0, iprm[IP_RANGE_SCALE_DX]] += rng  # ∂h/∂s = ‖·‖
            if bi >= 0:
                H[0, iprm[IP_RANGE_BIAS_DX]] += 1.0  # ∂h/∂bias = 1
        return y, H
    RbsT = np.ascontiguousarray(Rbs.T)
    if kind == MEAS_POSE:
        ps = lin2(p, 1.0, mv(Rwb, t), 1.0)  # p_sensor = p + R_wb t_bs
        G = mm(Rwb, skew(vscale(t, -1.0)))  # ∂p_sensor/∂δθ
        for i in range(3):
            e[i] = (z[i] if (is3d == 1 or i < 2) else 0.0) - ps[i]
            D[i, K_P + i] = 1.0
            for j in range(3):
                D[i, K_TH + j] = G[i, j]
        need_rot = False
        for r in range(m):
            if used[r] >= (3 if is3d == 1 else 2):
                need_rot = True
        Rws = mm(Rwb, Rbs)
        if not need_rot:
            pass  # position only: the orientation rows are never selected
        elif is3d == 1:
            Rz = matrix_from_quat(z[3:7])
            phi = so3_log(mtm(Rws, Rz))  # y_rot = Log(R_hᵀ R_z), sensor frame
            put(e[3:6], phi)
            A = mm(so3_jl_inv(phi), RbsT)  # H_rot = J_l⁻¹(y) R_bsᵀ
            for i in range(3):
                for j in range(3):
                    D[3 + i, K_TH + j] = A[i, j]
        else:
            r00 = Rws[0, 0]
            r10 = Rws[1, 0]
            den = r00 * r00 + r10 * r10
            e[5] = wrap(z[2] - math.atan2(r10, r00))  # y_yaw = wrap(z − yaw(R_ws))
            # ∂yaw/∂δθ_s from R_ws Exp(δθ_s), δθ_s = R_bsᵀ δθ
            gvec = np.empty(3)
            for k in range(3):
                ek = np.zeros(3)
                ek[k] = 1.0
                M = mm(Rws, skew(ek))
                gvec[k] = (r00 * M[1, 0] - r10 * M[0, 0]) / den
            gb = mv(Rbs, gvec)
            for j in range(3):
                D[5, K_TH + j] = gb[j]
    elif kind == MEAS_TWIST:
        vs = mv(RbsT, lin2(vb, 1.0, cross(wb, t), 1.0))  # v_s = R_bsᵀ (v_b + ω × t)
        ws = mv(RbsT, wb)  # ω_s = R_bsᵀ ω
        A = mm(RbsT, skew(vscale(t, -1.0)))
        for i in range(3):
            for j in range(3):
                D[i, K_V + j] = RbsT[i, j]
                D[i, K_W + j] = A[i, j]
                D[3 + i, K_W + j] = RbsT[i, j]
        for i in range(3):
            e[i] = vs[i]
            e[3 + i] = ws[i]
        for i in range(6):
            e[i] = -e[i]
        if is3d == 1:
            for i in range(6):
                e[i] += z[i]
        else:
            e[0] += z[0]
            e[1] += z[1]
            e[5] += z[2]
    elif kind == MEAS_ACCEL:
        wt = cross(wb, t)
        ac = lin2(
            ab, 1.0, cross(wb, wt), 1.0
        )  # a_sensor_origin = a + ω × (ω × t) (no angular acceleration)
        Gw = mlin2(skew(wt), -1.0, mm(skew(wb), skew(t)), -1.0)  # ∂(ω × (ω × t))/∂ω
        B = np.zeros((3, 3))
        if iprm[IP_GRAVITY_REMOVED] == 0:
            g_w = np.zeros(3)
            g_w[2] = -fprm[FP_GRAVITY]
            gb = mtv(Rwb, g_w)
            ac = lin2(ac, 1.0, gb, -1.0)  # specific force f = a − R_wbᵀ g_w
            B = skew(vscale(gb, -1.0))  # ∂(−R_wbᵀ g_w)/∂δθ
        As = mv(RbsT, ac)
        A1 = mm(RbsT, Gw)
        A2 = mm(RbsT, B)
        for i in range(3):
            e[i] = -As[i]
            for j in range(3):
                D[i, K_A + j] = RbsT[i, j]
                D[i, K_W + j] = A1[i, j]
                D[i, K_TH + j] = A2[i, j]
        if is3d == 1:
            for i in range(3):
                e[i] += z[i]
        else:
            e[0] += z[0]
            e[1] += z[1]
    H = np.zeros((m, ndx)) if want_H else np.empty((0, 0))
    if want_H:
        Dsel = np.zeros((m, K_SIZE))
        for r in range(m):
            put(Dsel[r], D[_component_index3(is3d, used[r])])
        H = mm(Dsel, J)
    for r in range(m):
        y[r] = e[_component_index3(is3d, used[r])]
    return y, H


@njit(cache=True)
def meas_noise(R: np.ndarray, used: np.ndarray) -> np.ndarray:
    """R reduced to the used components (symmetrised)."""
    m = used.size
    Ru = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            Ru[i, j] = 0.5 * (R[used[i], used[j]] + R[used[j], used[i]])
    return Ru
