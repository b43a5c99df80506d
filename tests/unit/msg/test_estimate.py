"""Estimate round trips and validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vind.errors import MessageError
from vind.msg import (
    EstimateData,
    EstimateFlag,
    MessageKind,
    decode_estimate,
    encode_estimate,
    sensor_message,
)


def _estimate(seed: int) -> EstimateData:
    rng = np.random.default_rng(seed)
    names = ("x", "y", "vx", "vy", "yaw", "b_accx", "b_accy", "b_r")
    a = rng.normal(size=(8, 8))
    P = a @ a.T
    pose = sensor_message(
        MessageKind.POSE3D, 7, [1, 2, 0, 1, 0, 0, 0], np.eye(6) * 0.1, mask=0b100011
    )
    twist = sensor_message(MessageKind.TWIST3D, 7, [0.5, 0, 0, 0, 0, 0.1], np.eye(6))
    return EstimateData.build(
        7_000_000_123,
        names,
        rng.normal(size=8),
        names,
        P,
        frame_id="map",
        child_frame_id="base_link",
        filter="ekf0",
        motion_model="planar_imu",
        pose=pose,
        twist=twist,
        status=EstimateFlag.INITIALISED | EstimateFlag.SENSOR_MISSING,
        missing_sensors=("hexamite",),
        measurements_fused=10,
        measurements_rejected=2,
        seq=3,
    )


@pytest.mark.parametrize("seed", range(5))
def test_round_trip_is_exact(seed: int) -> None:
    est = _estimate(seed)
    back = decode_estimate(encode_estimate(est))
    assert back.state_names == est.state_names
    assert np.array_equal(back.state, est.state)
    assert np.array_equal(back.covariance, est.covariance)
    assert back.pose is not None and est.pose is not None and back.pose.equals(est.pose)
    assert back.twist is not None and est.twist is not None and back.twist.equals(est.twist)
    assert back.accel is None
    assert back.status == EstimateFlag.INITIALISED | EstimateFlag.SENSOR_MISSING
    assert back.missing_sensors == ("hexamite",)
    assert (back.measurements_fused, back.measurements_rejected, back.seq) == (10, 2, 3)
    assert (back.frame_id, back.child_frame_id, back.filter) == ("map", "base_link", "ekf0")


def test_state_length_must_match_names() -> None:
    with pytest.raises(MessageError, match=r"Estimate\.state: expected 2 values \(x, y\), got 3"):
        EstimateData.build(0, ("x", "y"), [1, 2, 3], ("x", "y"), np.eye(2))


def test_non_finite_state_rejected() -> None:
    with pytest.raises(MessageError, match=r"Estimate\.state\[1\] \(y\): expected a finite"):
        EstimateData.build(0, ("x", "y"), [1, math.nan], ("x", "y"), np.eye(2))


def test_view_of_wrong_kind_rejected() -> None:
    pose2 = sensor_message(MessageKind.POSE2D, 0, [0, 0, 0], np.eye(3))
    with pytest.raises(MessageError, match=r"Estimate\.pose: expected a Pose3D view, got Pose2D"):
        EstimateData.build(0, ("x",), [1], ("x",), np.eye(1), pose=pose2)


def test_garbage_rejected() -> None:
    with pytest.raises(MessageError, match="Estimate: cannot parse"):
        decode_estimate(b"\x0a\xff")
