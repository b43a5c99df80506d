"""The KF on the point-mass models: FilterPy's KalmanFilter with the same Φ(dt), Q(dt) and H
gives the same beliefs, and so does the EKF (on a linear model its equations are the KF's)."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter as FilterPyKF

from vind.errors import EstimationError
from vind.filters import ExtendedKalmanFilter, KalmanFilter, belief_from
from vind.models import (
    PointCa3D,
    PointCv2D,
    Pose2DMeasurement,
    Pose3DMeasurement,
    RangeMeasurement,
    Twist3DMeasurement,
)


def test_kf_on_point_cv2d_equals_filterpy_with_random_steps() -> None:
    motion = PointCv2D(Qc=[0.0, 0.0, 0.3, 0.3])
    meas = Pose2DMeasurement(motion, mask=[True, True, False])
    rng = np.random.default_rng(7)
    x0 = np.array([1.0, -2.0, 0.3, 0.1])
    P0 = np.diag([0.5, 0.5, 0.2, 0.2])
    R = np.diag([0.04, 0.09, 1.0])
    ours = belief_from(motion, x0, P0)
    ref = FilterPyKF(dim_x=4, dim_z=2)
    ref.x = x0.copy()
    ref.P = P0.copy()
    ref.H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    ref.R = R[:2, :2]
    kf = KalmanFilter()
    for _ in range(200):
        dt = float(rng.uniform(0.005, 0.3))  # asynchronous arrivals: a new Φ and Q each step
        z = rng.normal(size=2) * 0.3 + ref.x[:2]
        ours = kf.predict(ours, motion, None, dt)
        ref.F = motion.transition_matrix(dt)
        ref.Q = motion.Q(ours.x, None, dt)
        ref.predict()
        ours = kf.update(ours, meas, [z[0], z[1], 0.0], R).belief
        ref.update(z)
        np.testing.assert_allclose(ours.x, ref.x, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(ours.P, ref.P, rtol=1e-9, atol=1e-12)


def test_point_cv2d_noise_is_the_white_noise_acceleration_model() -> None:
    # the textbook discrete form of a continuous white-noise acceleration of density q
    q, dt = 0.7, 0.25
    Q = PointCv2D(Qc=[0.0, 0.0, q, q]).Q(np.zeros(4), None, dt)
    one_axis = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    np.testing.assert_allclose(Q[np.ix_([0, 2], [0, 2])], one_axis, rtol=1e-14)
    np.testing.assert_allclose(Q[np.ix_([1, 3], [1, 3])], one_axis, rtol=1e-14)
    assert Q[0, 1] == Q[0, 3] == 0.0


def test_kf_equals_ekf_on_point_ca3d_with_pose_and_world_velocity() -> None:
    motion = PointCa3D()
    pose = Pose3DMeasurement(motion, mask=[True] * 3 + [False] * 3, t_body_sensor=[0.1, 0, 0.2])
    vel = Twist3DMeasurement(motion, mask=[True] * 3 + [False] * 3)
    rng = np.random.default_rng(2)
    b_kf = b_ekf = belief_from(motion, np.zeros(9), np.eye(9))
    kf, ekf = KalmanFilter(), ExtendedKalmanFilter()
    for i in range(60):
        dt = float(rng.uniform(0.01, 0.1))
        b_kf = kf.predict(b_kf, motion, None, dt)
        b_ekf = ekf.predict(b_ekf, motion, None, dt)
        if i % 2:
            z = [*rng.normal(size=3), 1.0, 0.0, 0.0, 0.0]
            R = np.eye(6) * 0.01
            b_kf = kf.update(b_kf, pose, z, R).belief
            b_ekf = ekf.update(b_ekf, pose, z, R).belief
        else:
            z = [*rng.normal(size=3), 0.0, 0.0, 0.0]
            R = np.eye(6) * 0.04
            b_kf = kf.update(b_kf, vel, z, R).belief
            b_ekf = ekf.update(b_ekf, vel, z, R).belief
        np.testing.assert_array_equal(b_kf.x, b_ekf.x)
        np.testing.assert_array_equal(b_kf.P, b_ekf.P)


def test_kf_refuses_what_is_not_linear_on_a_point_mass() -> None:
    motion = PointCv2D()
    ranges = RangeMeasurement(motion, [1.0, 2.0, 0.0])
    b = belief_from(motion, np.zeros(4), np.eye(4))
    with pytest.raises(EstimationError, match="range is a nonlinear"):
        KalmanFilter().update(b, ranges, [1.0], [[0.01]])
    # a point mass has no heading: a Pose2D's yaw cannot be asked for
    with pytest.raises(EstimationError, match="cannot predict yaw"):
        Pose2DMeasurement(motion, mask=[True, True, True])
