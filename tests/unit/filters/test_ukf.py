"""UKF: single steps equal FilterPy's UnscentedKalmanFilter with MerweScaledSigmaPoints."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import MerweScaledSigmaPoints
from filterpy.kalman import UnscentedKalmanFilter as FpUKF
from numpy.typing import NDArray

from vind import geometry as geo
from vind.errors import EstimationError
from vind.filters import Belief, ExtendedKalmanFilter, UnscentedKalmanFilter, belief_from
from vind.models import (
    Imu3D,
    MeasurementModel,
    MotionModel,
    Omni3D,
    PlanarImu,
    Pose2DMeasurement,
    Pose3DMeasurement,
)

FloatArray = NDArray[np.float64]
ALPHA, BETA, KAPPA = 0.4, 2.0, 0.5


def _filterpy_step(
    motion: MotionModel,
    meas: MeasurementModel,
    b: Belief,
    u: FloatArray | None,
    dt: float,
    z: FloatArray,
    R: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """FilterPy's UKF with Vind's f, Q and h; angles through residual/mean/add functions and
    the measurement in the chart at z (hx returns h(x) ⊟ z, update gets z = 0)."""

    def residual_x(a: FloatArray, c: FloatArray) -> FloatArray:
        return motion.boxminus(a, c)

    def state_add(a: FloatArray, d: FloatArray) -> FloatArray:
        return motion.boxplus(a, d)

    def x_mean(sigmas: FloatArray, Wm: FloatArray) -> FloatArray:
        ref = sigmas[0]
        return motion.boxplus(
            ref, sum(w * motion.boxminus(s, ref) for s, w in zip(sigmas, Wm, strict=True))
        )

    def hx(x: FloatArray) -> FloatArray:
        return -meas.linearize(x, z, R)[0]

    pts = MerweScaledSigmaPoints(
        motion.dim_dx, ALPHA, BETA, KAPPA, subtract=lambda a, c: motion.boxplus(a, -c)
    )
    m = meas.linearize(b.x, z, R)[0].size
    used = meas.linearize(b.x, z, R)[3]
    fp = FpUKF(
        motion.dim_dx, m, dt, hx=hx, fx=lambda x, dt: motion.f(x, u, dt), points=pts,
        residual_x=residual_x, x_mean_fn=x_mean, state_add=state_add,
    )  # fmt: skip
    fp.x = b.x.copy()
    fp.P = b.P.copy()
    fp.Q = motion.Q(b.x, u, dt)
    fp.predict(dt=dt)
    fp.update(np.zeros(m), R=R[np.ix_(used, used)])
    return fp.x, fp.P


def test_planar_step_equals_filterpy() -> None:
    motion = PlanarImu()
    meas = Pose2DMeasurement(motion, t_body_sensor=[0.2, 0.1, 0.0])
    b = belief_from(
        motion,
        [1.0, 2.0, 0.3, -0.1, 0.4, 0.01, 0.02, 0.003],
        np.diag([0.3] * 4 + [0.1] + [0.01] * 3),
    )
    u = np.array([0.5, -0.2, 0.1])
    z = np.array([1.1, 1.9, 0.45])
    R = np.diag([0.04, 0.05, 0.01])
    ukf = UnscentedKalmanFilter(ALPHA, BETA, KAPPA)
    res = ukf.update(ukf.predict(b, motion, u, 0.05), meas, z, R)
    x_fp, P_fp = _filterpy_step(motion, meas, b, u, 0.05, z, R)
    np.testing.assert_allclose(res.belief.x, x_fp, atol=1e-12)
    np.testing.assert_allclose(res.belief.P, P_fp, atol=1e-12)


def test_omni_pose_step_equals_filterpy() -> None:
    motion = Omni3D()
    meas = Pose3DMeasurement(
        motion,
        R_body_sensor=geo.matrix_from_euler_zyx(0.1, 0.2, 0.3),
        t_body_sensor=[0.1, 0.0, 0.3],
    )
    x0 = np.zeros(15)
    x0[3:6] = [0.1, -0.2, 0.5]
    x0[6:12] = [1.0, 0.1, 0.0, 0.02, -0.01, 0.2]
    b = belief_from(motion, x0, np.eye(15) * 0.05)
    z = np.array([0.2, 0.1, 0.3, *geo.quat_from_euler_zyx(0.65, 0.0, 0.4)])
    R = np.diag([0.01] * 3 + [0.003] * 3)
    ukf = UnscentedKalmanFilter(ALPHA, BETA, KAPPA)
    res = ukf.update(ukf.predict(b, motion, None, 0.1), meas, z, R)
    x_fp, P_fp = _filterpy_step(motion, meas, b, None, 0.1, z, R)
    np.testing.assert_allclose(res.belief.x, x_fp, atol=1e-12)
    np.testing.assert_allclose(res.belief.P, P_fp, atol=1e-12)


def test_joseph_form_equals_the_standard_form() -> None:
    """P⁺ = (I − KH)P(I − KH)ᵀ + K(S − HPHᵀ)Kᵀ with H = P_xzᵀP⁻¹ equals P − K S Kᵀ."""
    motion = Omni3D()
    meas = Pose3DMeasurement(motion)
    b = belief_from(motion, np.zeros(15), np.eye(15) * 0.2)
    z = np.array([0.5, -0.3, 0.1, *geo.quat_from_euler_zyx(0.4, 0.2, -0.3)])
    res = UnscentedKalmanFilter(ALPHA, BETA, KAPPA).update(b, meas, z, np.eye(6) * 0.01)
    _, P_fp = _filterpy_step(motion, meas, b, None, 1e-12, z, np.eye(6) * 0.01)
    np.testing.assert_allclose(res.belief.P, P_fp, atol=1e-9)


def test_ukf_is_close_to_ekf_when_nearly_linear() -> None:
    motion = Imu3D()
    meas = Pose3DMeasurement(motion)
    b = belief_from(motion, motion.initial_state(), np.eye(15) * 1e-6)
    u = np.array([0.1, 0.0, 9.80665, 0.0, 0.0, 0.1])
    z = np.array([0.001, 0.0, 0.0, *geo.quat_from_rotvec([0.0, 0.0, 0.002])])
    R = np.eye(6) * 1e-6
    e = ExtendedKalmanFilter()
    ue = UnscentedKalmanFilter()
    be = e.update(e.predict(b, motion, u, 0.01), meas, z, R).belief
    bu = ue.update(ue.predict(b, motion, u, 0.01), meas, z, R).belief
    # they differ by the second-order term the UKF keeps: E[R(δθ)] a ≈ (1 − σ²) a, g dt σ² ≈ 1e-7
    np.testing.assert_allclose(bu.x, be.x, atol=3e-7)
    np.testing.assert_allclose(bu.P, be.P, atol=1e-10)


def test_parameters_are_checked() -> None:
    with pytest.raises(EstimationError, match="alpha: expected > 0"):
        UnscentedKalmanFilter(alpha=0.0)
    with pytest.raises(EstimationError, match="P is not positive definite"):
        motion = PlanarImu()
        UnscentedKalmanFilter().predict(
            Belief(np.zeros(8), -np.eye(8)), motion, [0.0, 0.0, 0.0], 0.1
        )
