"""Every motion model's filter is consistent on simulated data with known truth.

Truth: x' = f(x, u, dt) ⊞ w, w ~ N(0, Q); a pose measurement z = h(x) ⊞ v, v ~ N(0, R), every
step. The time- and run-averaged NEES (x̂ ⊟ x)ᵀ P⁻¹ (x̂ ⊟ x) must lie within the two-sided 95 %
χ² bounds χ²(n M)/M of M independent runs. (The textbook χ²(n M K)/(M K) would treat the K
steps of a run as independent; they are strongly correlated, and a time average of correlated
χ²(n) samples has at most the variance of one, so the M-run bound is the valid one.)
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.stats import chi2

from vind import geometry as geo
from vind.filters import BayesFilter, ExtendedKalmanFilter, UnscentedKalmanFilter, belief_from
from vind.models import (
    Cv2D,
    Imu3D,
    MeasurementModel,
    MotionModel,
    Omni3D,
    PlanarImu,
    Pose2DMeasurement,
    Pose3DMeasurement,
    Unicycle2D,
)

FloatArray = NDArray[np.float64]
RUNS, STEPS, DT = 20, 30, 0.05


def _x0(model: MotionModel) -> FloatArray:
    x = model.initial_state()
    if isinstance(model, PlanarImu):
        x[2:5] = [0.5, 0.2, 0.3]
    elif isinstance(model, Omni3D):
        x[3:12] = [0.05, -0.1, 0.3, 0.8, 0.1, 0.0, 0.0, 0.0, 0.2]
    elif isinstance(model, Cv2D):
        x[2:6] = [0.3, 0.8, 0.1, 0.2]
    elif isinstance(model, Unicycle2D):
        x[2:5] = [0.3, 0.8, 0.2]
    return x


def _input(model: MotionModel, x: FloatArray, rng: np.random.Generator) -> FloatArray | None:
    if isinstance(model, PlanarImu):
        return np.array([0.1, -0.05, 0.2]) + rng.normal(scale=0.1, size=3)
    if isinstance(model, Imu3D):
        f = geo.matrix_from_quat(x[6:10]).T @ np.array([0.0, 0.0, model.gravity_m_s2])
        return np.concatenate([f + rng.normal(scale=0.2, size=3), rng.normal(scale=0.2, size=3)])
    return None


def _measure(
    meas: MeasurementModel, x: FloatArray, rng: np.random.Generator, LR: FloatArray
) -> FloatArray:
    v = LR @ rng.standard_normal(meas.dim)
    mm = meas.motion_model
    if isinstance(meas, Pose2DMeasurement):
        return np.array([x[0], x[1], x[mm.index("yaw")]]) + v
    if isinstance(mm, Imu3D):
        p, q = x[0:3], x[6:10]
    else:
        p, q = x[0:3], geo.quat_from_euler_zyx(x[5], x[4], x[3])
    return np.concatenate([p + v[0:3], geo.quat_multiply(q, geo.quat_from_rotvec(v[3:6]))])


CASES = [
    ("planar_imu-ekf", PlanarImu(), ExtendedKalmanFilter()),
    ("planar_imu-ukf", PlanarImu(), UnscentedKalmanFilter(alpha=0.5)),
    ("imu3d-ekf", Imu3D(), ExtendedKalmanFilter()),
    ("imu3d-ukf", Imu3D(), UnscentedKalmanFilter(alpha=0.5)),
    ("omni3d-ekf", Omni3D(Qc=np.full(15, 0.01)), ExtendedKalmanFilter()),
    ("omni3d-ukf", Omni3D(Qc=np.full(15, 0.01)), UnscentedKalmanFilter(alpha=0.5)),
    ("cv2d-ekf", Cv2D(), ExtendedKalmanFilter()),
    ("unicycle2d-ekf", Unicycle2D(), ExtendedKalmanFilter()),
]


@pytest.mark.parametrize(("name", "model", "flt"), CASES, ids=[c[0] for c in CASES])
def test_time_averaged_nees_is_within_chi2_bounds(
    name: str, model: MotionModel, flt: BayesFilter
) -> None:
    rng = np.random.default_rng(2024)
    three_d = model.dim_x >= 15
    meas: MeasurementModel = Pose3DMeasurement(model) if three_d else Pose2DMeasurement(model)
    R = np.diag([0.05**2] * 3 + [0.02**2] * 3) if three_d else np.diag([0.05**2, 0.05**2, 0.02**2])
    n = model.dim_dx
    P0 = np.eye(n) * 0.01
    LR = np.linalg.cholesky(R)
    # Q is the same at every step here (constant dt, no state dependence): factor it once
    LQ = np.linalg.cholesky(model.Q(_x0(model), _input(model, _x0(model), rng), DT))
    nees = []
    for _ in range(RUNS):
        x = _x0(model)
        xh = model.boxplus(x, 0.1 * rng.standard_normal(n))
        b = belief_from(model, xh, P0)
        for _ in range(STEPS):
            u = _input(model, x, rng)
            x = model.boxplus(model.f(x, u, DT), LQ @ rng.standard_normal(n))
            b = flt.predict(b, model, u, DT)
            b = flt.update(b, meas, _measure(meas, x, rng, LR), R).belief
            e = model.boxminus(b.x, x)
            nees.append(e @ np.linalg.solve(b.P, e))
    lo, hi = chi2.ppf([0.025, 0.975], df=n * RUNS) / RUNS
    assert lo <= np.mean(nees) <= hi, (
        f"{name}: NEES {np.mean(nees):.2f} outside [{lo:.2f}, {hi:.2f}] (n = {n})"
    )
