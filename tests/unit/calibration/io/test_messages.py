"""Calibration series from messages and batches: the IMU split, pose/position/planar twist."""

from __future__ import annotations

import numpy as np
import pytest

from vind.calibration import Modality
from vind.calibration.io import series_from_batch, series_from_messages
from vind.errors import CalibrationError
from vind.msg import MessageKind, sensor_message
from vind.msg.batch import MessageBatch


def test_imu_stream_splits_into_gyro_and_accel() -> None:
    msgs = []
    for i in range(5):
        msgs.append(
            sensor_message(
                MessageKind.TWIST3D, 10 * i, [np.nan] * 3 + [0.1, 0.2, i], np.eye(6) * 1e-4
            )
        )
        msgs.append(
            sensor_message(
                MessageKind.ACCEL3D, 10 * i, [0.0, 0.0, 9.8 + i] + [np.nan] * 3, np.eye(6) * 1e-2
            )
        )
    gyro = series_from_messages(msgs, "gyro")
    accel = series_from_messages(msgs, Modality.ACCEL)
    np.testing.assert_allclose(gyro.values[:, 2], np.arange(5.0))
    np.testing.assert_allclose(accel.values[:, 2], 9.8 + np.arange(5.0))
    assert gyro.covariance.shape == (5, 3, 3) and gyro.mask is not None and gyro.mask.all()
    with pytest.raises(CalibrationError, match="a pose3d series needs messages of one of Pose3D"):
        series_from_messages(msgs, "pose3d")


def test_pose_position_and_planar_twist_conversions() -> None:
    n = 4
    pose = MessageBatch.build(
        MessageKind.POSE3D, np.arange(n), np.tile([1.0, 2, 3, 1, 0, 0, 0], (n, 1)), np.eye(6)
    )
    assert series_from_batch(pose, "pose3d").values.shape == (n, 7)
    pos = series_from_batch(pose, "position")
    assert pos.values.shape == (n, 3) and pos.covariance.shape == (n, 3, 3)
    tw2 = MessageBatch.build(
        MessageKind.TWIST2D, np.arange(n), np.tile([1.0, 0.1, 0.3], (n, 1)), np.eye(3) * 0.01
    )
    tw = series_from_batch(tw2, "twist")
    np.testing.assert_allclose(tw.values[0], [1.0, 0.1, 0, 0, 0, 0.3])
    assert tw.mask is not None
    np.testing.assert_array_equal(tw.mask[0], [True, True, False, False, False, True])
    with pytest.raises(CalibrationError, match="cannot give a gyro series"):
        series_from_batch(pose, "gyro")
