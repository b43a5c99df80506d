"""EKF: single steps equal FilterPy's, NIS, gating, masks, manifold state, P stays SPD."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter as FpEKF
from numpy.typing import NDArray

from vind import geometry as geo
from vind.errors import EstimationError
from vind.filters import Belief, ExtendedKalmanFilter, belief_from
from vind.models import (
    Imu3D,
    MeasurementModel,
    MotionModel,
    Omni3D,
    PlanarImu,
    Pose2DMeasurement,
    Pose3DMeasurement,
    Twist3DMeasurement,
)

FloatArray = NDArray[np.float64]


def _filterpy_step(
    motion: MotionModel,
    meas: MeasurementModel,
    b: Belief,
    u: FloatArray | None,
    dt: float,
    z: FloatArray,
    R: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """FilterPy's EKF with Vind's f, F, Q, h and H (the filter algebra is what is compared)."""
    fp = FpEKF(motion.dim_x, R.shape[0])
    fp.x = b.x.copy()
    fp.P = b.P.copy()
    fp.F = motion.F(b.x, u, dt)
    fp.Q = motion.Q(b.x, u, dt)

    def predict_x(u_: object = 0) -> None:
        fp.x = motion.f(fp.x, u, dt)

    fp.predict_x = predict_x
    fp.predict()
    used = meas.linearize(fp.x, z, R)[3]

    def residual(z_: FloatArray, x_: FloatArray) -> FloatArray:
        return meas.linearize(x_, z_, R)[0]

    def hjac(x_: FloatArray) -> FloatArray:
        return meas.linearize(x_, z, R)[1]

    fp.update(z, hjac, lambda x_: x_, R=R[np.ix_(used, used)], residual=residual)
    return motion.boxplus(fp.x, np.zeros(motion.dim_dx)), fp.P


def test_planar_step_equals_filterpy() -> None:
    motion = PlanarImu()
    meas = Pose2DMeasurement(motion, mask=[True, True, False], t_body_sensor=[0.2, 0.1, 0.0])
    b = belief_from(
        motion,
        [1.0, 2.0, 0.3, -0.1, 0.4, 0.01, 0.02, 0.003],
        np.diag([0.3] * 4 + [0.1] + [0.01] * 3),
    )
    u = np.array([0.5, -0.2, 0.1])
    z = np.array([1.1, 1.9, 0.0])
    R = np.diag([0.04, 0.05, 1.0])
    ekf = ExtendedKalmanFilter()
    res = ekf.update(ekf.predict(b, motion, u, 0.05), meas, z, R)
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
    q = geo.quat_from_euler_zyx(0.65, 0.0, 0.4)
    z = np.array([0.2, 0.1, 0.3, *q])
    R = np.diag([0.01] * 3 + [0.003] * 3)
    ekf = ExtendedKalmanFilter()
    res = ekf.update(ekf.predict(b, motion, None, 0.1), meas, z, R)
    x_fp, P_fp = _filterpy_step(motion, meas, b, None, 0.1, z, R)
    np.testing.assert_allclose(res.belief.x, x_fp, atol=1e-12)
    np.testing.assert_allclose(res.belief.P, P_fp, atol=1e-12)


def test_nis_and_innovation() -> None:
    motion = PlanarImu()
    meas = Pose2DMeasurement(motion, mask=[True, True, False])
    P = np.diag([0.5, 0.2] + [0.1] * 6)
    b = belief_from(motion, np.zeros(8), P)
    R = np.diag([0.1, 0.3, 1.0])
    res = ExtendedKalmanFilter().update(b, meas, [1.0, -2.0, 0.0], R)
    np.testing.assert_allclose(res.y, [1.0, -2.0])
    np.testing.assert_allclose(res.S, np.diag([0.6, 0.5]))
    assert res.nis == pytest.approx(1.0 / 0.6 + 4.0 / 0.5)
    np.testing.assert_allclose(res.belief.x[:2], [0.5 / 0.6, -2.0 * 0.2 / 0.5])


def test_gate_rejects_an_outlier() -> None:
    motion = PlanarImu()
    meas = Pose2DMeasurement(motion, mask=[True, True, False])
    b = belief_from(motion, np.zeros(8), np.eye(8) * 0.1)
    R = np.eye(3) * 0.1
    ekf = ExtendedKalmanFilter()
    ok = ekf.update(b, meas, [0.3, -0.2, 0.0], R, nis_gate=13.8)
    assert not ok.gated and not np.array_equal(ok.belief.x, b.x)
    bad = ekf.update(b, meas, [30.0, -20.0, 0.0], R, nis_gate=13.8)
    assert bad.gated
    assert bad.nis == pytest.approx((900 + 400) / 0.2)
    np.testing.assert_array_equal(bad.belief.x, b.x)
    np.testing.assert_array_equal(bad.belief.P, b.P)
    with pytest.raises(EstimationError, match="nis_gate: expected a positive threshold"):
        ekf.update(b, meas, [0.0, 0.0, 0.0], R, nis_gate=-1.0)


def test_message_mask_and_nothing_usable() -> None:
    motion = Omni3D()
    meas = Twist3DMeasurement(motion)
    b = belief_from(motion, np.zeros(15), np.eye(15))
    ekf = ExtendedKalmanFilter()
    res = ekf.update(b, meas, [1.0, 2.0, 3.0, 0.1, 0.2, 0.3], np.eye(6), mask=0b100001)
    np.testing.assert_array_equal(res.used, [0, 5])
    assert res.belief.x[6] > 0.4 and res.belief.x[11] > 0.1 and res.belief.x[7] == 0.0
    none = ekf.update(b, meas, np.full(6, np.nan), np.eye(6))
    assert none.used.size == 0 and none.nis == 0.0
    np.testing.assert_array_equal(none.belief.x, b.x)


def test_read_only_message_arrays_are_accepted() -> None:
    motion = PlanarImu()
    meas = Pose2DMeasurement(motion)
    z = np.array([0.1, 0.2, 0.3])
    R = np.eye(3)
    z.flags.writeable = False
    R.flags.writeable = False
    b = belief_from(motion, np.zeros(8), np.eye(8))
    res = ExtendedKalmanFilter().update(b, meas, z, R)
    assert res.belief.x[0] > 0.0


def test_imu3d_error_state_update_keeps_a_unit_quaternion() -> None:
    motion = Imu3D()
    meas = Pose3DMeasurement(motion)
    b = belief_from(motion, motion.initial_state(), np.eye(15) * 0.1)
    q = geo.quat_from_rotvec([0.2, -0.1, 0.3])
    res = ExtendedKalmanFilter().update(b, meas, [0.0, 0.0, 0.0, *q], np.eye(6) * 1e-4)
    assert np.linalg.norm(res.belief.x[6:10]) == pytest.approx(1.0, abs=1e-12)
    # a precise measurement pulls the orientation almost onto it
    assert geo.rotation_angle_between(res.belief.x[6:10], q) < 1e-3


@pytest.mark.parametrize("model", [PlanarImu(), Imu3D(), Omni3D()], ids=lambda m: m.name)
def test_P_stays_symmetric_positive_definite_over_thousands_of_steps(model: MotionModel) -> None:
    rng = np.random.default_rng(42)
    meas = Pose3DMeasurement(model) if model.dim_x > 8 else Pose2DMeasurement(model)
    ekf = ExtendedKalmanFilter()
    b = belief_from(model, model.initial_state(), np.eye(model.dim_dx))
    for k in range(3000):
        u = None if model.dim_u == 0 else rng.normal(size=model.dim_u)
        b = ekf.predict(b, model, u, 0.01)
        if k % 3 == 0:
            z = rng.normal(scale=0.1, size=meas.value_size)
            if meas.value_size == 7:
                z[3:7] = geo.quat_normalize(
                    np.array([1.0, 0.0, 0.0, 0.0]) + 0.05 * rng.normal(size=4)
                )
            b = ekf.update(b, meas, z, np.eye(meas.dim) * 10.0 ** rng.uniform(-6, 0)).belief
        if k % 100 == 0:
            np.testing.assert_array_equal(b.P, b.P.T)
            assert np.linalg.eigvalsh(b.P).min() > 0.0
