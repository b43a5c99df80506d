"""Vind's EKF/UKF against FilterPy's, side by side in one run.

Two models, each driven through the same random sequence of inputs and measurements:

* (a) ``planar_imu`` (8 states, IMU input) with a 2D position measurement (Pose2D masked to
  x, y);
* (b) ``omni3d`` (15 states, robot_localization's model) with a full 6-DoF pose (Pose3D).

FilterPy gets plain numpy implementations of the same f, F, h, H written here (independently of
Vind's kernels, so equal results also cross-check the models), with what its API needs for
angles: ``residual_x``/``x_mean_fn``/``state_add`` wrapping the angle states, and for (b) the
orientation residual as a rotation vector. For FilterPy's UKF the measurement function returns
the measurement in the local chart at z (``hx`` → h(x) ⊟ z, with z = 0 passed to ``update``),
which is what Vind's UKF does internally; its covariance update is P − K S Kᵀ while Vind's is
the equivalent Joseph form, so the two agree to rounding.

Figures: µs per predict+update step (best of ``repeats`` after warm-up), the ratio
Vind/FilterPy, and the largest absolute difference of x and P over the whole run.

Run: ``.venv/bin/python benchmarks/bench_filters.py``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter as FpEKF
from filterpy.kalman import MerweScaledSigmaPoints
from filterpy.kalman import UnscentedKalmanFilter as FpUKF
from numpy.typing import NDArray

from vind.filters import ExtendedKalmanFilter, UnscentedKalmanFilter, belief_from
from vind.filters.base import Belief
from vind.models import Omni3D, PlanarImu, Pose2DMeasurement, Pose3DMeasurement

FloatArray = NDArray[np.float64]
ALPHA, BETA, KAPPA = 0.5, 2.0, 0.0


def _wrap(a: float) -> float:
    return float(a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi)))


# ---------------------------------------------------------------------------------------------
# numpy reference models (what a FilterPy user writes)


def planar_f(x: FloatArray, u: FloatArray, dt: float) -> FloatArray:
    w = u[2] - x[7]
    pm = x[4] + 0.5 * w * dt
    c, s = math.cos(pm), math.sin(pm)
    ab = u[:2] - x[5:7]
    aw = np.array([c * ab[0] - s * ab[1], s * ab[0] + c * ab[1]])
    xn = x.copy()
    xn[0:2] = x[0:2] + x[2:4] * dt + 0.5 * dt * dt * aw
    xn[2:4] = x[2:4] + aw * dt
    xn[4] = _wrap(x[4] + w * dt)
    return xn


def planar_F(x: FloatArray, u: FloatArray, dt: float) -> FloatArray:
    w = u[2] - x[7]
    pm = x[4] + 0.5 * w * dt
    c, s = math.cos(pm), math.sin(pm)
    ab = u[:2] - x[5:7]
    aw = np.array([c * ab[0] - s * ab[1], s * ab[0] + c * ab[1]])
    daw_dpsi = np.array([-aw[1], aw[0]])
    daw_db = -np.array([[c, -s], [s, c]])
    h2 = 0.5 * dt * dt
    F = np.eye(8)
    F[0:2, 2:4] = dt * np.eye(2)
    F[0:2, 4] = h2 * daw_dpsi
    F[2:4, 4] = dt * daw_dpsi
    F[0:2, 5:7] = h2 * daw_db
    F[2:4, 5:7] = dt * daw_db
    F[0:2, 7] = -0.5 * dt * h2 * daw_dpsi
    F[2:4, 7] = -0.5 * dt * dt * daw_dpsi
    F[4, 7] = -dt
    return F


def rpy_matrix(r: float, p: float, y: float) -> FloatArray:
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    out: FloatArray = Rz @ Ry @ Rx
    return out


def euler_T(r: float, p: float) -> FloatArray:
    cr, sr, cp, tp = math.cos(r), math.sin(r), math.cos(p), math.tan(p)
    return np.array([[1.0, sr * tp, cr * tp], [0.0, cr, -sr], [0.0, sr / cp, cr / cp]])


def omni_f(x: FloatArray, dt: float) -> FloatArray:
    R = rpy_matrix(x[3], x[4], x[5])
    xn = x.copy()
    xn[0:3] = x[0:3] + R @ (x[6:9] * dt + 0.5 * dt * dt * x[12:15])
    xn[3:6] = x[3:6] + euler_T(x[3], x[4]) @ x[9:12] * dt
    xn[6:9] = x[6:9] + x[12:15] * dt
    for i in (3, 4, 5):
        xn[i] = _wrap(xn[i])
    return xn


def omni_F(x: FloatArray, dt: float, eps: float = 1e-6) -> FloatArray:
    """Analytic where simple, central differences for the rotation terms (as users often do)."""
    F = np.eye(15)
    R = rpy_matrix(x[3], x[4], x[5])
    T = euler_T(x[3], x[4])
    F[0:3, 6:9] = R * dt
    F[0:3, 12:15] = 0.5 * dt * dt * R
    F[3:6, 9:12] = T * dt
    F[6:9, 12:15] = dt * np.eye(3)
    d = x[6:9] * dt + 0.5 * dt * dt * x[12:15]
    for k in (3, 4, 5):
        e = np.zeros(3)
        e[k - 3] = eps
        rp, rm = x[3:6] + e, x[3:6] - e
        F[0:3, k] = (rpy_matrix(*rp) @ d - rpy_matrix(*rm) @ d) / (2 * eps)
        if k < 5:
            F[3:6, k] += (euler_T(rp[0], rp[1]) - euler_T(rm[0], rm[1])) @ x[9:12] * dt / (2 * eps)
    return F


def so3_log(R: FloatArray) -> FloatArray:
    c = min(1.0, max(-1.0, (np.trace(R) - 1.0) / 2.0))
    th = math.acos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-7:
        return 0.5 * w
    return th / (2.0 * math.sin(th)) * w


def skew(v: FloatArray) -> FloatArray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def jl_inv(phi: FloatArray) -> FloatArray:
    th = float(np.linalg.norm(phi))
    K = skew(phi)
    if th < 1e-6:
        return np.eye(3) - 0.5 * K + K @ K / 12.0
    c = 1.0 / th**2 - (1.0 + math.cos(th)) / (2.0 * th * math.sin(th))
    return np.eye(3) - 0.5 * K + c * K @ K


def matrix_from_quat(q: FloatArray) -> FloatArray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def pose_residual(z: FloatArray, x: FloatArray) -> FloatArray:
    """z ⊟ h(x) for a Pose3D z = [p, q_wxyz] of the omni state: [z_p − p, Log(R(x)ᵀ R(z))]."""
    Rh = rpy_matrix(x[3], x[4], x[5])
    return np.concatenate([z[0:3] - x[0:3], so3_log(Rh.T @ matrix_from_quat(z[3:7]))])


def pose_H(x: FloatArray, z: FloatArray) -> FloatArray:
    """−∂(z ⊟ h(x))/∂x: identity on position, J_l⁻¹(y) E(roll, pitch) on the angles."""
    cr, sr, cp, sp = math.cos(x[3]), math.sin(x[3]), math.cos(x[4]), math.sin(x[4])
    E = np.array([[1.0, 0.0, -sp], [0.0, cr, sr * cp], [0.0, -sr, cr * cp]])
    y = pose_residual(z, x)
    H = np.zeros((6, 15))
    H[0:3, 0:3] = np.eye(3)
    H[3:6, 3:6] = jl_inv(y[3:6]) @ E
    return H


def _angle_fns(
    angles: tuple[int, ...],
) -> tuple[
    Callable[[FloatArray, FloatArray], FloatArray],
    Callable[[FloatArray, FloatArray], FloatArray],
    Callable[[FloatArray, FloatArray], FloatArray],
]:
    idx = list(angles)

    def residual_x(a: FloatArray, b: FloatArray) -> FloatArray:
        d = a - b
        d[idx] = (d[idx] + np.pi) % (2 * np.pi) - np.pi
        return d

    def state_add(a: FloatArray, b: FloatArray) -> FloatArray:
        s = a + b
        s[idx] = (s[idx] + np.pi) % (2 * np.pi) - np.pi
        return s

    def x_mean(sigmas: FloatArray, Wm: FloatArray) -> FloatArray:
        ref = sigmas[0]
        d = sigmas - ref
        d[:, idx] = (d[:, idx] + np.pi) % (2 * np.pi) - np.pi
        return state_add(ref, Wm @ d)

    return residual_x, state_add, x_mean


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
        [
            0.05,
            0.05,
            0.06,
            0.03,
            0.03,
            0.06,
            0.025,
            0.025,
            0.04,
            0.01,
            0.01,
            0.02,
            0.01,
            0.01,
            0.015,
        ]
    )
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


def _race(*fns: Callable[[], object], steps: int, repeats: int) -> list[float]:
    """Best µs/step of each, the runs interleaved so that load swings hit all alike."""
    best = [math.inf] * len(fns)
    for _ in range(repeats):
        for i, fn in enumerate(fns):
            t = time.perf_counter()
            fn()
            best[i] = min(best[i], time.perf_counter() - t)
    return [b / steps * 1e6 for b in best]


def _maxdiff(
    a: list[tuple[FloatArray, FloatArray]],
    b: list[tuple[FloatArray, FloatArray]],
    angles: tuple[int, ...],
) -> float:
    m = 0.0
    for (xa, Pa), (xb, Pb) in zip(a, b, strict=True):
        d = xa - xb
        for i in angles:
            d[i] = _wrap(d[i])
        m = max(m, float(np.abs(d).max()), float(np.abs(Pa - Pb).max()))
    return m


def _same(a: list[tuple[FloatArray, FloatArray]], b: list[tuple[FloatArray, FloatArray]]) -> None:
    """Vind's one-call step and its predict + update give the same beliefs, bit for bit."""
    for (xa, Pa), (xb, Pb) in zip(a, b, strict=True):
        if not (np.array_equal(xa, xb) and np.array_equal(Pa, Pb)):
            raise AssertionError("step differs from predict + update")


def bench_planar(steps: int = 200, repeats: int = 5, seed: int = 1) -> dict[str, float]:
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
    out: dict[str, float] = {}

    # --- EKF
    ekf = ExtendedKalmanFilter()

    def vind_ekf() -> list[tuple[FloatArray, FloatArray]]:
        b: Belief = b0
        hist = []
        for k in range(steps):
            b = ekf.step(b, motion, us[k], dt, gnss, zs3[k], R3).belief
            hist.append((b.x, b.P))
        return hist

    def vind_ekf_pu() -> list[tuple[FloatArray, FloatArray]]:
        b: Belief = b0
        hist = []
        for k in range(steps):
            b = ekf.predict(b, motion, us[k], dt)
            b = ekf.update(b, gnss, zs3[k], R3).belief
            hist.append((b.x, b.P))
        return hist

    def fp_ekf() -> list[tuple[FloatArray, FloatArray]]:
        f = FpEKF(8, 2, 3)

        def predict_x(u: FloatArray) -> None:  # FilterPy's hook for a nonlinear f
            f.x = planar_f(f.x, u, dt)

        f.predict_x = predict_x
        f.x = d["x0"].copy()
        f.P = d["P0"].copy()
        f.Q = Q
        hist = []
        for k in range(steps):
            f.F = planar_F(f.x, us[k], dt)
            f.predict(u=us[k])
            f.update(zs[k], lambda x: H, lambda x: x[0:2], R=R)
            hist.append((f.x.copy(), f.P.copy()))
        return hist

    _same(vind_ekf(), vind_ekf_pu())
    out["planar_ekf_maxdiff"] = _maxdiff(vind_ekf(), fp_ekf(), (4,))
    (
        out["planar_ekf_vind_us"],
        out["planar_ekf_filterpy_us"],
        out["planar_ekf_vind_pu_us"],
    ) = _race(vind_ekf, fp_ekf, vind_ekf_pu, steps=steps, repeats=repeats)

    # --- UKF
    ukf = UnscentedKalmanFilter(ALPHA, BETA, KAPPA)
    residual_x, state_add, x_mean = _angle_fns((4,))

    def vind_ukf() -> list[tuple[FloatArray, FloatArray]]:
        b: Belief = b0
        hist = []
        for k in range(steps):
            b = ukf.step(b, motion, us[k], dt, gnss, zs3[k], R3).belief
            hist.append((b.x, b.P))
        return hist

    def vind_ukf_pu() -> list[tuple[FloatArray, FloatArray]]:
        b: Belief = b0
        hist = []
        for k in range(steps):
            b = ukf.predict(b, motion, us[k], dt)
            b = ukf.update(b, gnss, zs3[k], R3).belief
            hist.append((b.x, b.P))
        return hist

    def fp_ukf() -> list[tuple[FloatArray, FloatArray]]:
        pts = MerweScaledSigmaPoints(8, ALPHA, BETA, KAPPA, subtract=residual_x)
        f = FpUKF(
            8, 2, dt, hx=lambda x: x[0:2], fx=lambda x, dt, u: planar_f(x, u, dt), points=pts,
            residual_x=residual_x, x_mean_fn=x_mean, state_add=state_add,
        )  # fmt: skip
        f.x = d["x0"].copy()
        f.P = d["P0"].copy()
        f.Q = Q
        hist = []
        for k in range(steps):
            f.predict(dt=dt, u=us[k])
            f.update(zs[k], R=R)
            hist.append((f.x.copy(), f.P.copy()))
        return hist

    _same(vind_ukf(), vind_ukf_pu())
    out["planar_ukf_maxdiff"] = _maxdiff(vind_ukf(), fp_ukf(), (4,))
    (
        out["planar_ukf_vind_us"],
        out["planar_ukf_filterpy_us"],
        out["planar_ukf_vind_pu_us"],
    ) = _race(vind_ukf, fp_ukf, vind_ukf_pu, steps=steps, repeats=repeats)
    return out


def bench_omni(steps: int = 200, repeats: int = 5, seed: int = 2) -> dict[str, float]:
    d = _omni_data(steps, seed)
    dt, zs, R = d["dt"], d["zs"], d["R"]
    motion = Omni3D(Qc=d["Qc"])
    pose = Pose3DMeasurement(motion)
    b0 = belief_from(motion, d["x0"], d["P0"])
    Q = d["Qc"] * dt
    angles = (3, 4, 5)
    out: dict[str, float] = {}

    ekf = ExtendedKalmanFilter()

    def vind_ekf() -> list[tuple[FloatArray, FloatArray]]:
        b: Belief = b0
        hist = []
        for k in range(steps):
            b = ekf.step(b, motion, None, dt, pose, zs[k], R).belief
            hist.append((b.x, b.P))
        return hist

    def vind_ekf_pu() -> list[tuple[FloatArray, FloatArray]]:
        b: Belief = b0
        hist = []
        for k in range(steps):
            b = ekf.predict(b, motion, None, dt)
            b = ekf.update(b, pose, zs[k], R).belief
            hist.append((b.x, b.P))
        return hist

    residual_x, state_add, x_mean = _angle_fns(angles)

    def fp_ekf() -> list[tuple[FloatArray, FloatArray]]:
        f = FpEKF(15, 6)

        def predict_x(u: object = 0) -> None:
            f.x = omni_f(f.x, dt)

        f.predict_x = predict_x
        f.x = d["x0"].copy()
        f.P = d["P0"].copy()
        f.Q = Q
        hist = []
        for k in range(steps):
            f.F = omni_F(f.x, dt)
            f.predict()
            z = zs[k]
            f.update(
                z,
                pose_H,
                lambda x: x,
                R=R,
                args=(z,),
                residual=pose_residual,
            )
            f.x = state_add(f.x, np.zeros(15))
            hist.append((f.x.copy(), f.P.copy()))
        return hist

    _same(vind_ekf(), vind_ekf_pu())
    out["omni_ekf_maxdiff"] = _maxdiff(vind_ekf(), fp_ekf(), angles)
    (
        out["omni_ekf_vind_us"],
        out["omni_ekf_filterpy_us"],
        out["omni_ekf_vind_pu_us"],
    ) = _race(vind_ekf, fp_ekf, vind_ekf_pu, steps=steps, repeats=repeats)

    ukf = UnscentedKalmanFilter(ALPHA, BETA, KAPPA)

    def vind_ukf() -> list[tuple[FloatArray, FloatArray]]:
        b: Belief = b0
        hist = []
        for k in range(steps):
            b = ukf.step(b, motion, None, dt, pose, zs[k], R).belief
            hist.append((b.x, b.P))
        return hist

    def vind_ukf_pu() -> list[tuple[FloatArray, FloatArray]]:
        b: Belief = b0
        hist = []
        for k in range(steps):
            b = ukf.predict(b, motion, None, dt)
            b = ukf.update(b, pose, zs[k], R).belief
            hist.append((b.x, b.P))
        return hist

    def hx_chart(x: FloatArray, zmeas: FloatArray) -> FloatArray:
        return -pose_residual(zmeas, x)  # h(x) ⊟ z: the measurement in the chart at z

    def fp_ukf() -> list[tuple[FloatArray, FloatArray]]:
        pts = MerweScaledSigmaPoints(15, ALPHA, BETA, KAPPA, subtract=residual_x)
        f = FpUKF(
            15, 6, dt, hx=hx_chart, fx=omni_f, points=pts,
            residual_x=residual_x, x_mean_fn=x_mean, state_add=state_add,
        )  # fmt: skip
        f.x = d["x0"].copy()
        f.P = d["P0"].copy()
        f.Q = Q
        hist = []
        zero = np.zeros(6)
        for k in range(steps):
            f.predict(dt=dt)
            f.update(zero, R=R, zmeas=zs[k])
            hist.append((f.x.copy(), f.P.copy()))
        return hist

    _same(vind_ukf(), vind_ukf_pu())
    out["omni_ukf_maxdiff"] = _maxdiff(vind_ukf(), fp_ukf(), angles)
    (
        out["omni_ukf_vind_us"],
        out["omni_ukf_filterpy_us"],
        out["omni_ukf_vind_pu_us"],
    ) = _race(vind_ukf, fp_ukf, vind_ukf_pu, steps=steps, repeats=repeats)
    return out


def run(steps: int = 100, repeats: int = 9) -> dict[str, float]:
    """All figures: µs/step for each library, ratio Vind/FilterPy and max abs difference."""
    out: dict[str, float] = {}
    out.update(bench_planar(steps, repeats))
    out.update(bench_omni(steps, repeats))
    for model in ("planar", "omni"):
        for flt in ("ekf", "ukf"):
            k = f"{model}_{flt}"
            out[f"{k}_ratio"] = out[f"{k}_vind_us"] / out[f"{k}_filterpy_us"]
            out[f"{k}_pu_ratio"] = out[f"{k}_vind_pu_us"] / out[f"{k}_filterpy_us"]
    return out


def main() -> None:
    t = time.perf_counter()
    res = run()
    targets = {"ekf": 0.2, "ukf": 0.1}
    head = ("case", "vind µs", "filterpy µs", "ratio", "target", "max |Δ|", "p+u µs", "p+u ratio")
    print("{:12s} {:>9s} {:>12s} {:>7s} {:>7s} {:>9s} {:>8s} {:>10s}".format(*head))
    for model in ("planar", "omni"):
        for flt in ("ekf", "ukf"):
            k = f"{model}_{flt}"
            print(
                f"{k:12s} {res[k + '_vind_us']:9.1f} {res[k + '_filterpy_us']:12.1f} "
                f"{res[k + '_ratio']:7.3f} {targets[flt]:7.2f} {res[k + '_maxdiff']:9.1e} "
                f"{res[k + '_vind_pu_us']:8.1f} {res[k + '_pu_ratio']:10.3f}"
            )
    print(f"(total {time.perf_counter() - t:.1f} s including numba warm-up)")


if __name__ == "__main__":
    main()
