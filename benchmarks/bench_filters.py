"""Vind's EKF/UKF against FilterPy written the fast way, and against a compiled floor, in one run.

Two models, each driven through the same random sequence of inputs and measurements:

* (a) ``planar_imu`` (8 states, IMU input) with a 2D position measurement (Pose2D masked to
  x, y);
* (b) ``omni3d`` (15 states, robot_localization's model) with a full 6-DoF pose (Pose3D).

Three sides per case, the same mathematics on each (benchmarks/README.md, "Filters", says how
each was written and why it is the fair one):

* **FilterPy**: its ``ExtendedKalmanFilter`` (``predict_x`` hook, ``F`` set per step, its own
  ``predict``/``update`` with Joseph form) and ``UnscentedKalmanFilter`` with
  ``MerweScaledSigmaPoints``. The model functions are scalar ``math`` on the state's floats
  (``x.tolist()``), F is robot_localization's analytic transfer-function Jacobian
  (``ekf.cpp``), the pose update's residual is the SO(3) logarithm Vind uses and H its analytic
  Jacobian, computed once per update (the residual reuses what the Jacobian computed). For the
  UKF the measurement is taken in the chart at z (``hx`` → h(x) ⊟ z, with z = 0 passed to
  ``update``), which is what Vind's UKF does.
* **floor**: one ``@njit`` kernel per step doing the same filter with plain dense loops, no
  Python wrapper, no checks, no result objects: what a compiled filter costs at the least when
  one call is made per step from Python.
* **Vind**: the public ``flt.step(belief, motion, u, dt, meas, z, R)``, and its ``step_into``
  (preallocated buffers, the loop form) and ``predict`` + ``update``.

Figures: µs per predict+update step, the median and the best of ``repeats`` interleaved runs
after warm-up, ratios from the same run, and the largest absolute difference of x and P over the
whole run against FilterPy (Vind's ``step``, ``step_into`` and ``predict`` + ``update`` are also
checked to agree bit for bit).

Run: ``.venv/bin/python benchmarks/bench_filters.py``.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter as FpEKF
from filterpy.kalman import MerweScaledSigmaPoints
from filterpy.kalman import UnscentedKalmanFilter as FpUKF
from numba import njit
from numpy.typing import NDArray

from vind.filters import ExtendedKalmanFilter, UnscentedKalmanFilter, belief_from
from vind.filters.base import Belief
from vind.filters.step_kernels import ekf_step_packed
from vind.models import Omni3D, PlanarImu, Pose2DMeasurement, Pose3DMeasurement

FloatArray = NDArray[np.float64]
ALPHA, BETA, KAPPA = 0.5, 2.0, 0.0
MEAN_ITERS = 1  # Vind's UKF takes one pass of the mean for a vector state (any angles)
_TWO_PI = 2.0 * math.pi


def _wrap(a: float) -> float:
    return a - _TWO_PI * math.floor((a + math.pi) / _TWO_PI)


# ---------------------------------------------------------------------------------------------
# FilterPy side: scalar model functions (what a FilterPy user writes when the step matters)


def planar_f(x: FloatArray, u: FloatArray, dt: float) -> FloatArray:
    px, py, vx, vy, psi, bax, bay, br = x.tolist()
    ax, ay, wz = u.tolist()
    w = wz - br
    pm = psi + 0.5 * w * dt
    c, s = math.cos(pm), math.sin(pm)
    abx, aby = ax - bax, ay - bay
    awx, awy = c * abx - s * aby, s * abx + c * aby
    h2 = 0.5 * dt * dt
    return np.array(
        [px + vx * dt + h2 * awx, py + vy * dt + h2 * awy, vx + awx * dt, vy + awy * dt,
         _wrap(psi + w * dt), bax, bay, br]
    )  # fmt: skip


def planar_F(x: FloatArray, u: FloatArray, dt: float) -> FloatArray:
    _, _, _, _, psi, bax, bay, br = x.tolist()
    ax, ay, wz = u.tolist()
    w = wz - br
    pm = psi + 0.5 * w * dt
    c, s = math.cos(pm), math.sin(pm)
    abx, aby = ax - bax, ay - bay
    awx, awy = c * abx - s * aby, s * abx + c * aby
    h2 = 0.5 * dt * dt
    F = np.eye(8)
    F[0, 2] = F[1, 3] = dt
    F[0, 4], F[1, 4], F[2, 4], F[3, 4] = -h2 * awy, h2 * awx, -dt * awy, dt * awx
    F[0, 5], F[0, 6], F[1, 5], F[1, 6] = -h2 * c, h2 * s, -h2 * s, -h2 * c
    F[2, 5], F[2, 6], F[3, 5], F[3, 6] = -dt * c, dt * s, -dt * s, -dt * c
    F[0, 7], F[1, 7] = 0.5 * dt * h2 * awy, -0.5 * dt * h2 * awx
    F[2, 7], F[3, 7], F[4, 7] = 0.5 * dt * dt * awy, -0.5 * dt * dt * awx, -dt
    return F


def omni_f(x: FloatArray, dt: float) -> FloatArray:
    """robot_localization's transfer function (ekf.cpp), angles wrapped."""
    px, py, pz, r, p, y, vx, vy, vz, wr, wp, wy, ax, ay, az = x.tolist()
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    tp = sp / cp
    h2 = 0.5 * dt * dt
    dx, dy, dz = vx * dt + h2 * ax, vy * dt + h2 * ay, vz * dt + h2 * az
    return np.array(
        [
            px + cy * cp * dx + (cy * sp * sr - sy * cr) * dy + (cy * sp * cr + sy * sr) * dz,
            py + sy * cp * dx + (sy * sp * sr + cy * cr) * dy + (sy * sp * cr - cy * sr) * dz,
            pz - sp * dx + cp * sr * dy + cp * cr * dz,
            _wrap(r + (wr + sr * tp * wp + cr * tp * wy) * dt),
            _wrap(p + (cr * wp - sr * wy) * dt),
            _wrap(y + (sr / cp * wp + cr / cp * wy) * dt),
            vx + ax * dt, vy + ay * dt, vz + az * dt,
            wr, wp, wy, ax, ay, az,
        ]
    )  # fmt: skip


def omni_F(x: FloatArray, dt: float) -> FloatArray:
    """robot_localization's analytic transfer-function Jacobian (ekf.cpp), entry by entry."""
    _, _, _, r, p, y, vx, vy, vz, _, wp, wy, ax, ay, az = x.tolist()
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    tp = sp / cp
    sec2 = 1.0 / (cp * cp)
    h2 = 0.5 * dt * dt
    dx, dy, dz = vx * dt + h2 * ax, vy * dt + h2 * ay, vz * dt + h2 * az
    R00, R01, R02 = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R10, R11, R12 = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R20, R21, R22 = -sp, cp * sr, cp * cr
    F = np.eye(15)
    # position rows: R dt on v, ½ R dt² on a, and ∂(R d)/∂(roll, pitch, yaw)
    F[0, 6:9] = R00 * dt, R01 * dt, R02 * dt
    F[1, 6:9] = R10 * dt, R11 * dt, R12 * dt
    F[2, 6:9] = R20 * dt, R21 * dt, R22 * dt
    F[0, 12:15] = R00 * h2, R01 * h2, R02 * h2
    F[1, 12:15] = R10 * h2, R11 * h2, R12 * h2
    F[2, 12:15] = R20 * h2, R21 * h2, R22 * h2
    # ∂R/∂roll: columns 1, 2 of R turn into each other
    F[0, 3] = R02 * dy - R01 * dz
    F[1, 3] = R12 * dy - R11 * dz
    F[2, 3] = R22 * dy - R21 * dz
    # ∂R/∂pitch = Rz(yaw) ∂Ry(pitch) Rx(roll)
    w0, w2 = dx, sr * dy + cr * dz
    a0, a2 = -sp * w0 + cp * w2, -cp * w0 - sp * w2
    F[0, 4], F[1, 4], F[2, 4] = cy * a0, sy * a0, a2
    # ∂R/∂yaw d = e_z × (R d)
    F[0, 5] = -(R10 * dx + R11 * dy + R12 * dz)
    F[1, 5] = R00 * dx + R01 * dy + R02 * dz
    # Euler-rate rows
    F[3, 3] = 1.0 + (cr * tp * wp - sr * tp * wy) * dt
    F[3, 4] = (sr * sec2 * wp + cr * sec2 * wy) * dt
    F[4, 3] = (-sr * wp - cr * wy) * dt
    F[5, 3] = (cr / cp * wp - sr / cp * wy) * dt
    F[5, 4] = (sr * sp * sec2 * wp + cr * sp * sec2 * wy) * dt
    F[3, 9:12] = dt, sr * tp * dt, cr * tp * dt
    F[4, 10:12] = cr * dt, -sr * dt
    F[5, 10:12] = sr / cp * dt, cr / cp * dt
    F[6, 12] = F[7, 13] = F[8, 14] = dt
    return F


def _rpy_quat(r: float, p: float, y: float) -> tuple[float, float, float, float]:
    """q_wxyz of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(0.5 * r), math.sin(0.5 * r)
    cp, sp = math.cos(0.5 * p), math.sin(0.5 * p)
    cy, sy = math.cos(0.5 * y), math.sin(0.5 * y)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def _rot_residual(r: float, p: float, y: float, z: list[float]) -> tuple[float, float, float]:
    """Log(R(rpy)ᵀ R(q_z)) through the quaternion conj(q_x) ⊗ q_z."""
    aw, ax, ay, az = _rpy_quat(r, p, y)
    n = math.sqrt(z[3] * z[3] + z[4] * z[4] + z[5] * z[5] + z[6] * z[6])
    bw, bx, by, bz = z[3] / n, z[4] / n, z[5] / n, z[6] / n
    w = aw * bw + ax * bx + ay * by + az * bz
    vx = aw * bx - ax * bw - ay * bz + az * by
    vy = aw * by + ax * bz - ay * bw - az * bx
    vz = aw * bz - ax * by + ay * bx - az * bw
    if w < 0.0:
        w, vx, vy, vz = -w, -vx, -vy, -vz
    nv = math.sqrt(vx * vx + vy * vy + vz * vz)
    k = 2.0 / w if nv < 1e-8 else 2.0 * math.atan2(nv, w) / nv
    return k * vx, k * vy, k * vz


class PoseUpdate:
    """A 6-DoF pose update of the omni state for FilterPy's EKF: ``H`` (its HJacobian)
    computes the residual [z_p − p, Log(R(x)ᵀ R(z))] and H = [I, J_l⁻¹(y) E(roll, pitch)]
    together; ``residual`` hands back what ``H`` computed for the same step."""

    def __init__(self) -> None:
        self.y = np.zeros(6)

    def H(self, x: FloatArray, z: FloatArray) -> FloatArray:
        px, py, pz, r, p, yw = x.tolist()[0:6]
        zl = z.tolist()
        f0, f1, f2 = _rot_residual(r, p, yw, zl)
        self.y = np.array([zl[0] - px, zl[1] - py, zl[2] - pz, f0, f1, f2])
        th2 = f0 * f0 + f1 * f1 + f2 * f2
        if th2 < 1e-12:
            c = 1.0 / 12.0
        else:
            th = math.sqrt(th2)
            c = 1.0 / th2 - (1.0 + math.cos(th)) / (2.0 * th * math.sin(th))
        # J_l⁻¹ = I − ½[φ×] + c [φ×]², [φ×]² = φ φᵀ − θ² I
        d = 1.0 - c * th2
        m00, m11, m22 = d + c * f0 * f0, d + c * f1 * f1, d + c * f2 * f2
        m01, m02, m12 = c * f0 * f1, c * f0 * f2, c * f1 * f2
        j01, j02, j12 = m01 + 0.5 * f2, m02 - 0.5 * f1, m12 + 0.5 * f0
        j10, j20, j21 = m01 - 0.5 * f2, m02 + 0.5 * f1, m12 - 0.5 * f0
        cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
        # E = [[1, 0, −sp], [0, cr, sr cp], [0, −sr, cr cp]]
        e12, e22 = sr * cp, cr * cp
        H = np.zeros((6, 15))
        H[0, 0] = H[1, 1] = H[2, 2] = 1.0
        H[3, 3:6] = m00, j01 * cr - j02 * sr, -m00 * sp + j01 * e12 + j02 * e22
        H[4, 3:6] = j10, m11 * cr - j12 * sr, -j10 * sp + m11 * e12 + j12 * e22
        H[5, 3:6] = j20, j21 * cr - m22 * sr, -j20 * sp + j21 * e12 + m22 * e22
        return H

    def residual(self, z: FloatArray, hx: FloatArray) -> FloatArray:
        return self.y


def pose_chart(x: FloatArray, zmeas: FloatArray) -> FloatArray:
    """h(x) ⊟ z of the pose measurement: [p − z_p, −Log(R(x)ᵀ R(z))] (FilterPy's UKF ``hx``)."""
    px, py, pz, r, p, yw = x.tolist()[0:6]
    zl = zmeas.tolist()
    f0, f1, f2 = _rot_residual(r, p, yw, zl)
    return np.array([px - zl[0], py - zl[1], pz - zl[2], -f0, -f1, -f2])


def _angle_fns(
    angles: tuple[int, ...],
) -> tuple[
    Callable[[FloatArray, FloatArray], FloatArray],
    Callable[[FloatArray, FloatArray], FloatArray],
    Callable[[FloatArray, FloatArray], FloatArray],
]:
    """FilterPy's UKF hooks for angle states: residual_x, state_add, x_mean_fn (the weighted
    mean in the chart at the first sigma point, iterated as Vind's)."""
    idx = list(angles)

    def residual_x(a: FloatArray, b: FloatArray) -> FloatArray:
        d = a - b
        for i in idx:  # scalar wraps: cheaper than fancy indexing for a few angles
            d[i] = _wrap(float(d[i]))
        return d

    def state_add(a: FloatArray, b: FloatArray) -> FloatArray:
        s = a + b
        for i in idx:
            s[i] = _wrap(float(s[i]))
        return s

    def x_mean(sigmas: FloatArray, Wm: FloatArray) -> FloatArray:
        ref: FloatArray = sigmas[0]
        for _ in range(MEAN_ITERS):
            d = sigmas - ref
            d[:, idx] = (d[:, idx] + np.pi) % (2 * np.pi) - np.pi
            ref = state_add(ref, Wm @ d)
        return ref

    return residual_x, state_add, x_mean


# ---------------------------------------------------------------------------------------------
# the floor: one compiled kernel per step, plain dense loops, no wrapper

PLANAR, OMNI = 0, 1


@njit(cache=True)
def _fwrap(a: float) -> float:
    return a - _TWO_PI * math.floor((a + math.pi) / _TWO_PI)


@njit(cache=True)
def _floor_f(model: int, x: np.ndarray, u: np.ndarray, dt: float, xn: np.ndarray,
             F: np.ndarray, want_F: bool) -> None:  # fmt: skip
    """x' = f(x, u, dt) into xn and, if want_F, the analytic F into F (both models)."""
    h2 = 0.5 * dt * dt
    for i in range(x.size):
        xn[i] = x[i]
    if model == PLANAR:
        w = u[2] - x[7]
        pm = x[4] + 0.5 * w * dt
        c = math.cos(pm)
        s = math.sin(pm)
        abx = u[0] - x[5]
        aby = u[1] - x[6]
        awx = c * abx - s * aby
        awy = s * abx + c * aby
        xn[0] = x[0] + x[2] * dt + h2 * awx
        xn[1] = x[1] + x[3] * dt + h2 * awy
        xn[2] = x[2] + awx * dt
        xn[3] = x[3] + awy * dt
        xn[4] = _fwrap(x[4] + w * dt)
        if want_F:
            for i in range(8):
                for j in range(8):
                    F[i, j] = 1.0 if i == j else 0.0
            F[0, 2] = dt
            F[1, 3] = dt
            F[0, 4] = -h2 * awy
            F[1, 4] = h2 * awx
            F[2, 4] = -dt * awy
            F[3, 4] = dt * awx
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
        return
    r = x[3]
    p = x[4]
    y = x[5]
    cr = math.cos(r)
    sr = math.sin(r)
    cp = math.cos(p)
    sp = math.sin(p)
    cy = math.cos(y)
    sy = math.sin(y)
    tp = sp / cp
    wr = x[9]
    wp = x[10]
    wy = x[11]
    dx = x[6] * dt + h2 * x[12]
    dy = x[7] * dt + h2 * x[13]
    dz = x[8] * dt + h2 * x[14]
    R00 = cy * cp
    R01 = cy * sp * sr - sy * cr
    R02 = cy * sp * cr + sy * sr
    R10 = sy * cp
    R11 = sy * sp * sr + cy * cr
    R12 = sy * sp * cr - cy * sr
    R20 = -sp
    R21 = cp * sr
    R22 = cp * cr
    xn[0] = x[0] + R00 * dx + R01 * dy + R02 * dz
    xn[1] = x[1] + R10 * dx + R11 * dy + R12 * dz
    xn[2] = x[2] + R20 * dx + R21 * dy + R22 * dz
    xn[3] = _fwrap(r + (wr + sr * tp * wp + cr * tp * wy) * dt)
    xn[4] = _fwrap(p + (cr * wp - sr * wy) * dt)
    xn[5] = _fwrap(y + (sr / cp * wp + cr / cp * wy) * dt)
    xn[6] = x[6] + x[12] * dt
    xn[7] = x[7] + x[13] * dt
    xn[8] = x[8] + x[14] * dt
    if not want_F:
        return
    for i in range(15):
        for j in range(15):
            F[i, j] = 1.0 if i == j else 0.0
    F[0, 6] = R00 * dt
    F[0, 7] = R01 * dt
    F[0, 8] = R02 * dt
    F[1, 6] = R10 * dt
    F[1, 7] = R11 * dt
    F[1, 8] = R12 * dt
    F[2, 6] = R20 * dt
    F[2, 7] = R21 * dt
    F[2, 8] = R22 * dt
    F[0, 12] = R00 * h2
    F[0, 13] = R01 * h2
    F[0, 14] = R02 * h2
    F[1, 12] = R10 * h2
    F[1, 13] = R11 * h2
    F[1, 14] = R12 * h2
    F[2, 12] = R20 * h2
    F[2, 13] = R21 * h2
    F[2, 14] = R22 * h2
    F[0, 3] = R02 * dy - R01 * dz
    F[1, 3] = R12 * dy - R11 * dz
    F[2, 3] = R22 * dy - R21 * dz
    w2 = sr * dy + cr * dz
    a0 = -sp * dx + cp * w2
    a2 = -cp * dx - sp * w2
    F[0, 4] = cy * a0
    F[1, 4] = sy * a0
    F[2, 4] = a2
    F[0, 5] = -(R10 * dx + R11 * dy + R12 * dz)
    F[1, 5] = R00 * dx + R01 * dy + R02 * dz
    sec2 = 1.0 / (cp * cp)
    F[3, 3] = 1.0 + (cr * tp * wp - sr * tp * wy) * dt
    F[3, 4] = (sr * sec2 * wp + cr * sec2 * wy) * dt
    F[4, 3] = (-sr * wp - cr * wy) * dt
    F[5, 3] = (cr / cp * wp - sr / cp * wy) * dt
    F[5, 4] = (sr * sp * sec2 * wp + cr * sp * sec2 * wy) * dt
    F[3, 9] = dt
    F[3, 10] = sr * tp * dt
    F[3, 11] = cr * tp * dt
    F[4, 10] = cr * dt
    F[4, 11] = -sr * dt
    F[5, 10] = sr / cp * dt
    F[5, 11] = cr / cp * dt
    F[6, 12] = dt
    F[7, 13] = dt
    F[8, 14] = dt


@njit(cache=True)
def _floor_rot_residual(r: float, p: float, y: float, z: np.ndarray, out: np.ndarray) -> None:
    cr = math.cos(0.5 * r)
    sr = math.sin(0.5 * r)
    cp = math.cos(0.5 * p)
    sp = math.sin(0.5 * p)
    cy = math.cos(0.5 * y)
    sy = math.sin(0.5 * y)
    aw = cr * cp * cy + sr * sp * sy
    ax = sr * cp * cy - cr * sp * sy
    ay = cr * sp * cy + sr * cp * sy
    az = cr * cp * sy - sr * sp * cy
    n = math.sqrt(z[3] * z[3] + z[4] * z[4] + z[5] * z[5] + z[6] * z[6])
    bw = z[3] / n
    bx = z[4] / n
    by = z[5] / n
    bz = z[6] / n
    w = aw * bw + ax * bx + ay * by + az * bz
    vx = aw * bx - ax * bw - ay * bz + az * by
    vy = aw * by + ax * bz - ay * bw - az * bx
    vz = aw * bz - ax * by + ay * bx - az * bw
    if w < 0.0:
        w = -w
        vx = -vx
        vy = -vy
        vz = -vz
    nv = math.sqrt(vx * vx + vy * vy + vz * vz)
    k = 2.0 / w if nv < 1e-8 else 2.0 * math.atan2(nv, w) / nv
    out[0] = k * vx
    out[1] = k * vy
    out[2] = k * vz


@njit(cache=True)
def _floor_residual(model: int, x: np.ndarray, z: np.ndarray, y: np.ndarray, H: np.ndarray,
                    want_H: bool) -> None:  # fmt: skip
    """y = z ⊟ h(x) and, if want_H, H = −∂y/∂x (planar: position; omni: 6-DoF pose)."""
    if model == PLANAR:
        y[0] = z[0] - x[0]
        y[1] = z[1] - x[1]
        if want_H:
            for i in range(2):
                for j in range(8):
                    H[i, j] = 0.0
            H[0, 0] = 1.0
            H[1, 1] = 1.0
        return
    for i in range(3):
        y[i] = z[i] - x[i]
    _floor_rot_residual(x[3], x[4], x[5], z, y[3:6])
    if not want_H:
        return
    f0 = y[3]
    f1 = y[4]
    f2 = y[5]
    th2 = f0 * f0 + f1 * f1 + f2 * f2
    if th2 < 1e-12:
        c = 1.0 / 12.0
    else:
        th = math.sqrt(th2)
        c = 1.0 / th2 - (1.0 + math.cos(th)) / (2.0 * th * math.sin(th))
    J = np.empty((3, 3))  # J_l⁻¹(φ) = I − ½[φ×] + c (φ φᵀ − θ² I)
    for i in range(3):
        for j in range(3):
            J[i, j] = c * y[3 + i] * y[3 + j] + ((1.0 - c * th2) if i == j else 0.0)
    J[0, 1] += 0.5 * f2
    J[0, 2] -= 0.5 * f1
    J[1, 2] += 0.5 * f0
    J[1, 0] -= 0.5 * f2
    J[2, 0] += 0.5 * f1
    J[2, 1] -= 0.5 * f0
    cr = math.cos(x[3])
    sr = math.sin(x[3])
    cp = math.cos(x[4])
    sp = math.sin(x[4])
    E = np.zeros((3, 3))
    E[0, 0] = 1.0
    E[0, 2] = -sp
    E[1, 1] = cr
    E[1, 2] = sr * cp
    E[2, 1] = -sr
    E[2, 2] = cr * cp
    for i in range(6):
        for j in range(15):
            H[i, j] = 0.0
    for i in range(3):
        H[i, i] = 1.0
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += J[i, k] * E[k, j]
            H[3 + i, 3 + j] = acc


@njit(cache=True)
def _floor_chol(A: np.ndarray, L: np.ndarray) -> bool:
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@njit(cache=True)
def _floor_gain(L: np.ndarray, Pxz: np.ndarray, K: np.ndarray) -> None:
    """K = P_xz S⁻¹ with S = L Lᵀ (row by row: S Kᵢᵀ = P_xz,iᵀ)."""
    n, m = Pxz.shape
    for r in range(n):
        for i in range(m):
            s = Pxz[r, i]
            for j in range(i):
                s -= L[i, j] * K[r, j]
            K[r, i] = s / L[i, i]
        for i in range(m - 1, -1, -1):
            s = K[r, i]
            for j in range(i + 1, m):
                s -= L[j, i] * K[r, j]
            K[r, i] = s / L[i, i]


@njit(cache=True)
def _floor_wrap_state(model: int, x: np.ndarray) -> None:
    if model == PLANAR:
        x[4] = _fwrap(x[4])
    else:
        for i in range(3, 6):
            x[i] = _fwrap(x[i])


@njit(cache=True)
def floor_ekf_step(model: int, x: np.ndarray, P: np.ndarray, u: np.ndarray, dt: float,
                   Q: np.ndarray, z: np.ndarray, R: np.ndarray, xo: np.ndarray,
                   Po: np.ndarray) -> float:  # fmt: skip
    """One EKF step into (xo, Po): P = F P Fᵀ + Q, then the update with Joseph form, dense."""
    n = x.size
    m = R.shape[0]
    xp = np.empty(n)
    F = np.empty((n, n))
    _floor_f(model, x, u, dt, xp, F, True)
    FP = np.zeros((n, n))
    for i in range(n):
        for k in range(n):
            a = F[i, k]
            if a != 0.0:  # F is the identity plus a few blocks
                for j in range(n):
                    FP[i, j] += a * P[k, j]
    Pp = np.empty((n, n))
    for i in range(n):
        for j in range(i + 1):
            acc = 0.0
            for k in range(n):
                if F[j, k] != 0.0:
                    acc += FP[i, k] * F[j, k]
            v = acc + 0.5 * (Q[i, j] + Q[j, i])
            Pp[i, j] = v
            Pp[j, i] = v
    y = np.empty(m)
    H = np.empty((m, n))
    _floor_residual(model, xp, z, y, H, True)
    PHt = np.zeros((n, m))
    for k in range(n):
        for r in range(m):
            h = H[r, k]
            if h != 0.0:  # H observes a few columns
                for i in range(n):
                    PHt[i, r] += Pp[i, k] * h
    S = np.empty((m, m))
    for r in range(m):
        for s in range(m):
            acc = R[r, s]
            for k in range(n):
                if H[r, k] != 0.0:
                    acc += H[r, k] * PHt[k, s]
            S[r, s] = acc
    L = np.empty((m, m))
    if not _floor_chol(S, L):
        return math.nan
    K = np.empty((n, m))
    _floor_gain(L, PHt, K)
    for i in range(n):
        acc = 0.0
        for r in range(m):
            acc += K[i, r] * y[r]
        xo[i] = xp[i] + acc
    _floor_wrap_state(model, xo)
    A = np.empty((n, n))  # I − K H
    for i in range(n):
        for j in range(n):
            acc = 1.0 if i == j else 0.0
            for r in range(m):
                acc -= K[i, r] * H[r, j]
            A[i, j] = acc
    AP = np.zeros((n, n))
    for i in range(n):
        for k in range(n):
            a = A[i, k]
            if a != 0.0:  # I − K H: zero outside the identity and the observed columns
                for j in range(n):
                    AP[i, j] += a * Pp[k, j]
    KR = np.zeros((n, m))
    for i in range(n):
        for k in range(m):
            a = K[i, k]
            for j in range(m):
                KR[i, j] += a * R[k, j]
    for i in range(n):
        for j in range(i + 1):
            acc = 0.0
            for k in range(n):
                if A[j, k] != 0.0:
                    acc += AP[i, k] * A[j, k]
            for k in range(m):
                acc += KR[i, k] * K[j, k]
            Po[i, j] = acc
            Po[j, i] = acc
    return 0.0


@njit(cache=True)
def _floor_minus(model: int, a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    for i in range(a.size):
        out[i] = a[i] - b[i]
    _floor_wrap_state(model, out)


@njit(cache=True)
def floor_ukf_step(model: int, x: np.ndarray, P: np.ndarray, u: np.ndarray, dt: float,
                   Q: np.ndarray, z: np.ndarray, R: np.ndarray, Wm: np.ndarray,
                   Wc: np.ndarray, gamma: float, xo: np.ndarray,
                   Po: np.ndarray) -> float:  # fmt: skip
    """One UKF step into (xo, Po): Merwe sigma points, the mean in the chart at the first
    propagated point (MEAN_ITERS passes), measurement in the chart at z, P − K S Kᵀ."""
    n = x.size
    m = R.shape[0]
    N = 2 * n + 1
    dummy = np.empty((0, 0))
    L = np.empty((n, n))
    if not _floor_chol(P, L):
        return math.nan
    X = np.empty((N, n))
    Y = np.empty((N, n))
    for i in range(N):
        for j in range(n):
            X[i, j] = x[j]
    for k in range(n):
        for j in range(n):
            d = gamma * L[j, k]
            X[1 + k, j] += d
            X[1 + n + k, j] -= d
        _floor_wrap_state(model, X[1 + k])
        _floor_wrap_state(model, X[1 + n + k])
    for i in range(N):
        _floor_f(model, X[i], u, dt, Y[i], dummy, False)
    xm = Y[0].copy()
    d = np.empty(n)
    for _ in range(MEAN_ITERS):
        macc = np.zeros(n)
        for i in range(N):
            _floor_minus(model, Y[i], xm, d)
            for j in range(n):
                macc[j] += Wm[i] * d[j]
        for j in range(n):
            xm[j] += macc[j]
        _floor_wrap_state(model, xm)
    D = np.empty((N, n))
    for i in range(N):
        _floor_minus(model, Y[i], xm, D[i])
    Pp = np.empty((n, n))
    for a in range(n):
        for b in range(a + 1):
            acc = 0.5 * (Q[a, b] + Q[b, a])
            for i in range(N):
                acc += Wc[i] * D[i, a] * D[i, b]
            Pp[a, b] = acc
            Pp[b, a] = acc
    # update: sigma points of the prediction, each one's residual in the chart at z
    if not _floor_chol(Pp, L):
        return math.nan
    for i in range(N):
        for j in range(n):
            X[i, j] = xm[j]
    for k in range(n):
        for j in range(n):
            dd = gamma * L[j, k]
            X[1 + k, j] += dd
            X[1 + n + k, j] -= dd
        _floor_wrap_state(model, X[1 + k])
        _floor_wrap_state(model, X[1 + n + k])
    E = np.empty((N, m))
    for i in range(N):
        _floor_residual(model, X[i], z, E[i], dummy, False)
    yv = np.zeros(m)
    for i in range(N):
        for r in range(m):
            yv[r] += Wm[i] * E[i, r]
    for i in range(N):
        for r in range(m):
            E[i, r] -= yv[r]  # −(h(χᵢ) − ẑ)
        _floor_minus(model, X[i], xm, D[i])
    S = np.empty((m, m))
    for r in range(m):
        for s in range(r + 1):
            acc = 0.5 * (R[r, s] + R[s, r])
            for i in range(N):
                acc += Wc[i] * E[i, r] * E[i, s]
            S[r, s] = acc
            S[s, r] = acc
    Pxz = np.zeros((n, m))
    for i in range(N):
        for a in range(n):
            w = -Wc[i] * D[i, a]
            for r in range(m):
                Pxz[a, r] += w * E[i, r]
    Ls = np.empty((m, m))
    if not _floor_chol(S, Ls):
        return math.nan
    K = np.empty((n, m))
    _floor_gain(Ls, Pxz, K)
    for a in range(n):
        acc = 0.0
        for r in range(m):
            acc += K[a, r] * yv[r]
        xo[a] = xm[a] + acc
    _floor_wrap_state(model, xo)
    for a in range(n):  # P − K S Kᵀ = P − K P_xzᵀ
        for b in range(a + 1):
            acc = 0.0
            for r in range(m):
                acc += K[a, r] * Pxz[b, r]
            v = Pp[a, b] - acc
            Po[a, b] = v
            Po[b, a] = v
    return 0.0


# ---------------------------------------------------------------------------------------------
# the scenarios


def _planar_data(steps: int, seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    dt = 0.01
    us = np.column_stack(
        [rng.normal(0.2, 0.5, steps), rng.normal(0.0, 0.5, steps), rng.normal(0.1, 0.2, steps)]
    )
    zs = np.cumsum(rng.normal(0, 0.01, (steps, 2)), axis=0) + 0.05 * rng.normal(size=(steps, 2))
    x0 = np.array([0.0, 0.0, 0.5, 0.1, 0.3, 0.01, -0.02, 0.005])
    P0 = np.diag([0.5, 0.5, 0.2, 0.2, 0.1, 0.01, 0.01, 0.001])
    Qc = 1e-2 * np.eye(8)
    R = np.diag([0.05**2, 0.05**2])
    return {"dt": dt, "us": us, "zs": zs, "x0": x0, "P0": P0, "Qc": Qc, "R": R}


def _omni_data(steps: int, seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    dt = 0.02
    x0 = np.zeros(15)
    x0[3:6] = [0.05, -0.1, 0.4]
    x0[6:9] = [0.5, 0.05, 0.0]
    x0[9:12] = [0.01, -0.02, 0.1]
    P0 = np.diag([0.1] * 3 + [0.02] * 3 + [0.1] * 3 + [0.02] * 3 + [0.05] * 3)
    Qc = np.diag(
        [0.05, 0.05, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025, 0.04, 0.01, 0.01, 0.02, 0.01, 0.01,
         0.015]
    )  # fmt: skip
    zs = []
    x = x0.copy()
    from scipy.spatial.transform import Rotation

    for _ in range(steps):
        x = omni_f(x, dt)
        p = x[0:3] + 0.05 * rng.normal(size=3)
        q_xyzw = Rotation.from_euler("ZYX", [x[5], x[4], x[3]]).as_quat()
        dq = Rotation.from_rotvec(0.02 * rng.normal(size=3))
        q_xyzw = (Rotation.from_quat(q_xyzw) * dq).as_quat()
        zs.append(np.concatenate([p, [q_xyzw[3], *q_xyzw[:3]]]))
    R = np.diag([0.05**2] * 3 + [0.02**2] * 3)
    return {"dt": dt, "zs": np.array(zs), "x0": x0, "P0": P0, "Qc": Qc, "R": R}


History = list[tuple[FloatArray, FloatArray]]


def _race(fns: dict[str, Callable[[], object]], steps: int, repeats: int) -> dict[str, Any]:
    """µs/step of each (median and best of ``repeats``), the runs interleaved so that load
    swings hit all alike, and each trial's ratio of every entry to ``filterpy`` and ``floor``."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t = time.perf_counter()
            fn()
            times[name].append((time.perf_counter() - t) / steps * 1e6)
    out: dict[str, Any] = {}
    for name, ts in times.items():
        out[f"{name}_us"] = statistics.median(ts)
        out[f"{name}_best_us"] = min(ts)
        for ref in ("filterpy", "floor"):
            if ref in times and name != ref:
                paired = [a / b for a, b in zip(ts, times[ref], strict=True)]
                out[f"{name}_per_{ref}"] = statistics.median(paired)
                out[f"{name}_per_{ref}_best"] = min(ts) / min(times[ref])
    return out


def _maxdiff(a: History, b: History, angles: tuple[int, ...]) -> float:
    m = 0.0
    for (xa, Pa), (xb, Pb) in zip(a, b, strict=True):
        d = xa - xb
        for i in angles:
            d[i] = _wrap(d[i])
        m = max(m, float(np.abs(d).max()), float(np.abs(Pa - Pb).max()))
    return m


def _same(a: History, b: History, what: str) -> None:
    """Two of Vind's ways to run a step give the same beliefs, bit for bit."""
    for (xa, Pa), (xb, Pb) in zip(a, b, strict=True):
        if not (np.array_equal(xa, xb) and np.array_equal(Pa, Pb)):
            raise AssertionError(f"{what} differs from step")


def _vind_runs(
    flt: Any, motion: Any, meas: Any, b0: Belief, us: list[Any], dt: float, zs: Any, R: Any
) -> dict[str, Callable[[], History]]:
    """Vind's three ways through the same steps: ``step``, ``step_into``, predict + update."""
    steps = len(us)

    def step() -> History:
        b: Belief = b0
        hist: History = []
        for k in range(steps):
            b = flt.step(b, motion, us[k], dt, meas, zs[k], R).belief
            hist.append(b)
        return hist

    def step_into() -> History:
        buf = flt.step_buffers(motion, meas, b0)
        x, P = buf.x, buf.P
        hist: History = []
        for k in range(steps):
            flt.step_into(buf, us[k], dt, zs[k], R)
            hist.append((x.copy(), P.copy()))
        return hist

    def predict_update() -> History:
        b: Belief = b0
        hist: History = []
        for k in range(steps):
            b = flt.predict(b, motion, us[k], dt)
            b = flt.update(b, meas, zs[k], R).belief
            hist.append(b)
        return hist

    return {"vind": step, "vind_into": step_into, "vind_pu": predict_update}


def _floor_run(
    kernel: Callable[..., float], args: tuple[Any, ...], model: int, x0: FloatArray,
    P0: FloatArray, us: FloatArray, dt: float, Q: FloatArray, zs: FloatArray, R: FloatArray,
) -> Callable[[], History]:  # fmt: skip
    steps = zs.shape[0]

    def run() -> History:
        x, P = x0.copy(), P0.copy()
        hist: History = []
        for k in range(steps):
            xo, Po = np.empty_like(x), np.empty_like(P)
            kernel(model, x, P, us[k], dt, Q, zs[k], R, *args, xo, Po)
            hist.append((xo, Po))
            x, P = xo, Po
        return hist

    return run


def _case(
    key: str, fns: dict[str, Callable[[], History]], angles: tuple[int, ...], steps: int,
    repeats: int,
) -> dict[str, float]:  # fmt: skip
    ref = fns["vind"]()
    _same(ref, fns["vind_into"](), "step_into")
    _same(ref, fns["vind_pu"](), "predict + update")
    out = {
        f"{key}_maxdiff": _maxdiff(ref, fns["filterpy"](), angles),
        f"{key}_floor_maxdiff": _maxdiff(fns["floor"](), fns["filterpy"](), angles),
    }
    for name, v in _race(dict(fns), steps, repeats).items():
        out[f"{key}_{name}"] = v
    return out


def _weights(n: int) -> tuple[FloatArray, FloatArray, float]:
    lam = ALPHA * ALPHA * (n + KAPPA) - n
    Wm = np.full(2 * n + 1, 0.5 / (n + lam))
    Wc = Wm.copy()
    Wm[0] = lam / (n + lam)
    Wc[0] = lam / (n + lam) + (1.0 - ALPHA * ALPHA + BETA)
    return Wm, Wc, math.sqrt(n + lam)


def bench_planar(steps: int = 100, repeats: int = 9, seed: int = 1) -> dict[str, float]:
    d = _planar_data(steps, seed)
    dt, us, zs, R = d["dt"], d["us"], d["zs"], d["R"]
    motion = PlanarImu(Qc=d["Qc"])
    gnss = Pose2DMeasurement(motion, mask=[True, True, False])
    R3 = np.eye(3)
    R3[0:2, 0:2] = R
    zs3 = np.column_stack([zs, np.zeros(steps)])
    b0 = belief_from(motion, d["x0"], d["P0"])
    Q = d["Qc"] * dt
    H = np.zeros((2, 8))
    H[0, 0] = H[1, 1] = 1.0
    ulist = list(us)
    out: dict[str, float] = {}

    def fp_ekf() -> History:
        f = FpEKF(8, 2, 3)

        def predict_x(u: FloatArray) -> None:  # FilterPy's hook for a nonlinear f
            f.x = planar_f(f.x, u, dt)

        def hjac(x: FloatArray) -> FloatArray:
            return H

        def hx(x: FloatArray) -> FloatArray:
            return x[0:2]

        f.predict_x = predict_x
        f.x = d["x0"].copy()
        f.P = d["P0"].copy()
        f.Q = Q
        hist: History = []
        for k in range(steps):
            f.F = planar_F(f.x, us[k], dt)
            f.predict(u=us[k])
            f.update(zs[k], hjac, hx, R=R)
            hist.append((f.x, f.P))
        return hist

    ekf = ExtendedKalmanFilter()
    fns: dict[str, Callable[[], History]] = {
        "filterpy": fp_ekf,
        "floor": _floor_run(floor_ekf_step, (), PLANAR, d["x0"], d["P0"], us, dt, Q, zs, R),
        **_vind_runs(ekf, motion, gnss, b0, ulist, dt, zs3, R3),
    }
    out.update(_case("planar_ekf", fns, (4,), steps, repeats))

    residual_x, state_add, x_mean = _angle_fns((4,))

    def fp_ukf() -> History:
        pts = MerweScaledSigmaPoints(8, ALPHA, BETA, KAPPA, subtract=residual_x)
        f = FpUKF(
            8, 2, dt, hx=lambda x: x[0:2], fx=lambda x, dt, u: planar_f(x, u, dt), points=pts,
            residual_x=residual_x, x_mean_fn=x_mean, state_add=state_add,
        )  # fmt: skip
        f.x = d["x0"].copy()
        f.P = d["P0"].copy()
        f.Q = Q
        hist: History = []
        for k in range(steps):
            f.predict(dt=dt, u=us[k])
            f.update(zs[k], R=R)
            hist.append((f.x.copy(), f.P.copy()))
        return hist

    ukf = UnscentedKalmanFilter(ALPHA, BETA, KAPPA)
    wargs = _weights(8)
    fns = {
        "filterpy": fp_ukf,
        "floor": _floor_run(floor_ukf_step, wargs, PLANAR, d["x0"], d["P0"], us, dt, Q, zs, R),
        **_vind_runs(ukf, motion, gnss, b0, ulist, dt, zs3, R3),
    }
    out.update(_case("planar_ukf", fns, (4,), steps, repeats))
    return out


def bench_omni(steps: int = 100, repeats: int = 9, seed: int = 2) -> dict[str, float]:
    d = _omni_data(steps, seed)
    dt, zs, R = d["dt"], d["zs"], d["R"]
    motion = Omni3D(Qc=d["Qc"])
    pose = Pose3DMeasurement(motion)
    b0 = belief_from(motion, d["x0"], d["P0"])
    Q = d["Qc"] * dt
    angles = (3, 4, 5)
    none_u: list[Any] = [None] * steps
    no_u = np.zeros((steps, 0))
    out: dict[str, float] = {}

    def fp_ekf() -> History:
        f = FpEKF(15, 6)
        upd = PoseUpdate()

        def predict_x(u: object = 0) -> None:
            f.x = omni_f(f.x, dt)

        def hx(x: FloatArray) -> FloatArray:
            return x  # unused: the residual is the one H computed

        f.predict_x = predict_x
        f.x = d["x0"].copy()
        f.P = d["P0"].copy()
        f.Q = Q
        hist: History = []
        for k in range(steps):
            f.F = omni_F(f.x, dt)
            f.predict()
            f.update(zs[k], upd.H, hx, R=R, args=(zs[k],), residual=upd.residual)
            x = f.x
            x[3], x[4], x[5] = _wrap(x[3]), _wrap(x[4]), _wrap(x[5])
            hist.append((x, f.P))
        return hist

    ekf = ExtendedKalmanFilter()
    fns: dict[str, Callable[[], History]] = {
        "filterpy": fp_ekf,
        "floor": _floor_run(floor_ekf_step, (), OMNI, d["x0"], d["P0"], no_u, dt, Q, zs, R),
        **_vind_runs(ekf, motion, pose, b0, none_u, dt, zs, R),
    }
    out.update(_case("omni_ekf", fns, angles, steps, repeats))

    residual_x, state_add, x_mean = _angle_fns(angles)

    def fp_ukf() -> History:
        pts = MerweScaledSigmaPoints(15, ALPHA, BETA, KAPPA, subtract=residual_x)
        f = FpUKF(
            15, 6, dt, hx=pose_chart, fx=omni_f, points=pts,
            residual_x=residual_x, x_mean_fn=x_mean, state_add=state_add,
        )  # fmt: skip
        f.x = d["x0"].copy()
        f.P = d["P0"].copy()
        f.Q = Q
        hist: History = []
        zero = np.zeros(6)
        for k in range(steps):
            f.predict(dt=dt)
            f.update(zero, R=R, zmeas=zs[k])
            hist.append((f.x.copy(), f.P.copy()))
        return hist

    ukf = UnscentedKalmanFilter(ALPHA, BETA, KAPPA)
    wargs = _weights(15)
    fns = {
        "filterpy": fp_ukf,
        "floor": _floor_run(floor_ukf_step, wargs, OMNI, d["x0"], d["P0"], no_u, dt, Q, zs, R),
        **_vind_runs(ukf, motion, pose, b0, none_u, dt, zs, R),
    }
    out.update(_case("omni_ukf", fns, angles, steps, repeats))
    return out


@njit(cache=True)
def _kernel_loop(which: int, ints: np.ndarray, floats: np.ndarray, work: np.ndarray,
                 x0: np.ndarray, P0: np.ndarray, Q: np.ndarray, zs: np.ndarray,
                 R: np.ndarray, dt: float) -> float:  # fmt: skip
    """The omni EKF's steps inside one compiled loop, no Python per step: which = 0, Vind's
    kernel (``ekf_step_packed``, what ``step_into`` calls); 1, the floor's."""
    u = np.zeros(0)
    x = x0.copy()
    P = P0.copy()
    xo = np.empty_like(x)
    Po = np.empty_like(P)
    for k in range(zs.shape[0]):
        if which == 0:
            ekf_step_packed(ints, floats, work, u, dt, zs[k], R, -1, math.inf)
        else:
            floor_ekf_step(OMNI, x, P, u, dt, Q, zs[k], R, xo, Po)
            x, P = xo, Po
    return float(work[0] + x[0])


def breakdown(steps: int = 100, repeats: int = 15) -> dict[str, float]:
    """Where the omni EKF step's time goes: the compiled arithmetic alone (Vind's kernel and the
    floor's, each in a compiled loop), the rest of ``step_into``/``step`` (numba dispatch and the
    Python wrapper), µs per step, median of interleaved trials."""
    d = _omni_data(steps, 2)
    motion = Omni3D(Qc=d["Qc"])
    pose = Pose3DMeasurement(motion)
    b0 = belief_from(motion, d["x0"], d["P0"])
    ekf = ExtendedKalmanFilter()
    buf = ekf.step_buffers(motion, pose, b0)
    dt, zs, R, Q = d["dt"], d["zs"], d["R"], d["Qc"] * d["dt"]
    args = (buf.ints, buf.floats, buf.work, d["x0"], d["P0"], Q, zs, R, dt)
    runs = _vind_runs(ekf, motion, pose, b0, [None] * steps, dt, zs, R)

    def vind_kernel() -> None:
        buf.x[:] = b0.x
        buf.P[:] = b0.P
        _kernel_loop(0, *args)

    def floor_kernel() -> None:
        _kernel_loop(1, *args)

    vind_kernel()
    floor_kernel()
    t = _race(
        {"vind_kernel": vind_kernel, "floor_kernel": floor_kernel, "vind_into": runs["vind_into"],
         "vind": runs["vind"]}, steps, repeats,
    )  # fmt: skip
    return {k: v for k, v in t.items() if k.endswith("_us") and not k.endswith("best_us")}


CASES = ("planar_ekf", "planar_ukf", "omni_ekf", "omni_ukf")
TARGETS = {"ekf": (0.15, 2.0), "ukf": (0.08, math.nan)}  # (× FilterPy, × floor)


def run(steps: int = 100, repeats: int = 9) -> dict[str, float]:
    """All figures: µs/step (median, best) of each side, ratios (paired median, of the bests)
    and the max abs difference against FilterPy."""
    out: dict[str, float] = {}
    out.update(bench_planar(steps, repeats))
    out.update(bench_omni(steps, repeats))
    return out


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--breakdown", action="store_true", help="where the omni EKF step goes")
    a = ap.parse_args()
    t = time.perf_counter()
    if a.breakdown:
        for k, v in breakdown(a.steps, a.repeats).items():
            print(f"{k:20s} {v:8.2f} µs/step (median)")
        return
    res = run(a.steps, a.repeats)
    print("µs per step, median of the trials (best in brackets); ratios: median of the paired")
    print("trial ratios (ratio of the bests in brackets)")
    head = ("case", "filterpy", "floor", "vind step", "step_into", "p+u", "vind/fp", "target",
            "vind/floor", "into/fp", "into/floor", "max|Δ|")  # fmt: skip
    print("{:11s} {:>14s} {:>12s} {:>12s} {:>12s} {:>12s} {:>13s} {:>6s} {:>12s} {:>13s} "
          "{:>12s} {:>8s}".format(*head))  # fmt: skip
    for k in CASES:
        tf = TARGETS[k.split("_")[1]][0]

        def us(n: str, k: str = k) -> str:
            return f"{res[f'{k}_{n}_us']:.1f} ({res[f'{k}_{n}_best_us']:.1f})"

        def ratio(n: str, ref: str, k: str = k) -> str:
            return f"{res[f'{k}_{n}_per_{ref}']:.3f} ({res[f'{k}_{n}_per_{ref}_best']:.3f})"

        print(
            f"{k:11s} {us('filterpy'):>14s} {us('floor'):>12s} {us('vind'):>12s} "
            f"{us('vind_into'):>12s} {us('vind_pu'):>12s} {ratio('vind', 'filterpy'):>13s} "
            f"{tf:6.2f} {ratio('vind', 'floor'):>12s} {ratio('vind_into', 'filterpy'):>13s} "
            f"{ratio('vind_into', 'floor'):>12s} {res[k + '_maxdiff']:8.1e}"
        )
    print(f"targets: EKF ≤ {TARGETS['ekf'][0]} FilterPy and ≤ {TARGETS['ekf'][1]} floor; "
          f"UKF ≤ {TARGETS['ukf'][0]} FilterPy")  # fmt: skip
    diffs = ", ".join(f"{k} {res[k + '_floor_maxdiff']:.1e}" for k in CASES)
    print(f"floor vs FilterPy max|Δ|: {diffs}")
    print(f"(total {time.perf_counter() - t:.1f} s including numba warm-up)")


if __name__ == "__main__":
    main()
