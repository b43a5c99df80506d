"""vind.observers.attitude_producer: IMU gyro and accelerometer messages into orientations."""

from __future__ import annotations

import numpy as np
import pytest

from vind.errors import ConfigError
from vind.geometry import matrix_from_quat, quat_from_euler_zyx
from vind.msg import MessageBatch, MessageKind
from vind.observers.attitude_producer import ATTITUDE_PRODUCERS, AttitudeProducer, attitude_messages


def _imu(
    n: int = 2000, rate_hz: float = 100.0, shake: float = 0.0
) -> tuple[MessageBatch, MessageBatch]:
    rng = np.random.default_rng(1)
    q = quat_from_euler_zyx(0.0, 0.1, -0.2)
    t = np.arange(n, dtype=np.int64) * round(1e9 / rate_hz)
    acc = matrix_from_quat(q).T @ [0.0, 0.0, 9.81] + rng.normal(0.0, 0.02 + shake, (n, 3))
    gyr = rng.normal(0.0, 1e-3, (n, 3))
    nan = np.full((n, 3), np.nan)
    g = MessageBatch.build(
        MessageKind.TWIST3D, t, np.hstack([nan, gyr]), np.zeros((6, 6)), 0b111000
    )
    a = MessageBatch.build(MessageKind.ACCEL3D, t, np.hstack([acc, nan]), np.zeros((6, 6)), 0b111)
    return g, a


@pytest.mark.parametrize("producer", ATTITUDE_PRODUCERS)
def test_pose3d_orientation_with_covariance(producer: str) -> None:
    g, a = _imu()
    out = attitude_messages(AttitudeProducer(producer), g, a, MessageKind.POSE3D)
    assert out.kind is MessageKind.POSE3D and len(out) == len(g)
    assert np.all(out.mask == 0b111000)  # orientation only
    truth = quat_from_euler_zyx(0.0, 0.1, -0.2)
    up_err = np.degrees(
        np.arccos(
            np.clip(matrix_from_quat(out.values[-1, 3:7])[2] @ matrix_from_quat(truth)[2], -1, 1)
        )
    )
    assert up_err < 0.5
    roll_var, head_var = out.covariance[:, 3, 3], out.covariance[:, 5, 5]
    assert np.all(roll_var > 0) and np.all(np.diff(head_var) > 0)  # the heading grows uncertain


def test_disturbance_raises_the_inclination_variance() -> None:
    quiet = attitude_messages(AttitudeProducer("mahony"), *_imu(), MessageKind.POSE3D)
    shaken = attitude_messages(AttitudeProducer("mahony"), *_imu(shake=2.0), MessageKind.POSE3D)
    assert shaken.covariance[-1, 3, 3] > 10 * quiet.covariance[-1, 3, 3]


def test_pose2d_heading_rate_and_initial_yaw() -> None:
    g, a = _imu()
    s = AttitudeProducer("attitude", initial_yaw_rad=0.5, rate_hz=20.0)
    out = attitude_messages(s, g, a, MessageKind.POSE2D)
    assert len(out) == 400  # 100 Hz IMU, 20 Hz out, 20 s
    assert np.all(out.mask == 0b100)
    # the heading is the observer's, turned by the configured initial yaw
    plain = attitude_messages(AttitudeProducer("attitude", rate_hz=20.0), g, a, MessageKind.POSE2D)
    np.testing.assert_allclose(out.values[:, 2] - plain.values[:, 2], 0.5, atol=1e-9)


def test_errors() -> None:
    g, a = _imu(10)
    with pytest.raises(ConfigError, match="expected one of mahony, attitude"):
        AttitudeProducer("madgwick")
    with pytest.raises(ConfigError, match="expected a Pose3D or Pose2D sensor"):
        attitude_messages(AttitudeProducer("mahony"), g, a, MessageKind.TWIST3D)
    with pytest.raises(ConfigError, match="expected Twist3D gyro and Accel3D"):
        attitude_messages(AttitudeProducer("mahony"), a, g, MessageKind.POSE3D)
