"""KF, EKF and UKF agree on a linear-Gaussian model; the KF's own equations."""

from __future__ import annotations

import numpy as np
import pytest

from vind.errors import EstimationError
from vind.filters import (
    BayesFilter,
    Belief,
    ExtendedKalmanFilter,
    KalmanFilter,
    UnscentedKalmanFilter,
    belief_from,
)
from vind.models import Cv2D, LinearMeasurement, LinearMotionModel, Pose2DMeasurement

DT = 0.1
F = np.array([[1, 0, DT, 0], [0, 1, 0, DT], [0, 0, 1, 0], [0, 0, 0, 1.0]])
B = np.array([[0.5 * DT * DT, 0], [0, 0.5 * DT * DT], [DT, 0], [0, DT]])
Q = np.diag([1e-4, 1e-4, 1e-2, 1e-2])
H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
R = np.diag([0.05, 0.08])


def _run(flt: BayesFilter, steps: int = 50) -> list[Belief]:
    motion = LinearMotionModel(F, Q, B)
    meas = LinearMeasurement(motion, H)
    rng = np.random.default_rng(3)
    b = belief_from(motion, [0.0, 1.0, 0.5, -0.2], np.diag([1.0, 1.0, 0.5, 0.5]))
    out = []
    for _ in range(steps):
        b = flt.predict(b, motion, rng.normal(size=2), DT)
        b = flt.update(b, meas, rng.normal(size=2), R).belief
        out.append(b)
    return out


def test_kf_ekf_ukf_agree_on_a_linear_model() -> None:
    kf = _run(KalmanFilter())
    ekf = _run(ExtendedKalmanFilter())
    ukf = _run(UnscentedKalmanFilter(alpha=0.3, beta=2.0, kappa=1.0))
    for a, b, c in zip(kf, ekf, ukf, strict=True):
        np.testing.assert_allclose(b.x, a.x, atol=1e-9)
        np.testing.assert_allclose(b.P, a.P, atol=1e-9)
        np.testing.assert_allclose(c.x, a.x, atol=1e-9)
        np.testing.assert_allclose(c.P, a.P, atol=1e-9)


def test_kf_textbook_step() -> None:
    motion = LinearMotionModel(F, Q, B)
    meas = LinearMeasurement(motion, H)
    x0 = np.array([0.0, 1.0, 0.5, -0.2])
    P0 = np.diag([1.0, 1.0, 0.5, 0.5])
    u = np.array([0.2, -0.1])
    z = np.array([0.1, 0.9])
    b = KalmanFilter().predict(belief_from(motion, x0, P0), motion, u, DT)
    x = F @ x0 + B @ u
    P = F @ P0 @ F.T + Q
    np.testing.assert_allclose(b.x, x)
    np.testing.assert_allclose(b.P, P)
    res = KalmanFilter().update(b, meas, z, R)
    y = z - H @ x
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    np.testing.assert_allclose(res.y, y)
    np.testing.assert_allclose(res.S, S)
    assert res.nis == pytest.approx(y @ np.linalg.solve(S, y))
    np.testing.assert_allclose(res.belief.x, x + K @ y)
    IKH = np.eye(4) - K @ H
    np.testing.assert_allclose(res.belief.P, IKH @ P @ IKH.T + K @ R @ K.T, atol=1e-15)
    assert not res.gated
    np.testing.assert_array_equal(res.used, [0, 1])


def test_filters_satisfy_the_protocol() -> None:
    for flt in (KalmanFilter(), ExtendedKalmanFilter(), UnscentedKalmanFilter()):
        assert isinstance(flt, BayesFilter)


def test_kf_refuses_nonlinear_models() -> None:
    m = Cv2D()
    b = belief_from(m, np.zeros(6), np.eye(6))
    with pytest.raises(
        EstimationError, match="KalmanFilter needs a linear motion model .*, got 'cv2d'"
    ):
        KalmanFilter().predict(b, m, None, 0.1)
    with pytest.raises(EstimationError, match="KalmanFilter needs a linear motion model"):
        KalmanFilter().update(b, Pose2DMeasurement(m), np.zeros(3), np.eye(3))


def test_belief_validation() -> None:
    m = Cv2D()
    with pytest.raises(
        EstimationError, match=r"expected x with 6 values \(x, y, yaw, vx, vy, yaw_rate\), got 3"
    ):
        belief_from(m, np.zeros(3), np.eye(6))
    with pytest.raises(EstimationError, match="not positive definite"):
        belief_from(m, np.zeros(6), -np.eye(6))
    with pytest.raises(EstimationError, match="not symmetric"):
        belief_from(m, np.zeros(6), np.eye(6) + np.triu(np.ones((6, 6)), 1))
    with pytest.raises(EstimationError, match=r"needs x \(6,\), P \(6, 6\)"):
        ExtendedKalmanFilter().predict(Belief(np.zeros(5), np.eye(5)), m, None, 0.1)
    b = belief_from(m, np.zeros(6), np.ones(6))  # a diagonal given as a vector
    np.testing.assert_array_equal(b.P, np.eye(6))
