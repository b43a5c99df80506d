"""Sensor series: construction and problem validation."""

from __future__ import annotations

import numpy as np
import pytest

from vind.calibration import (
    CalibrationOptions,
    CalibrationProblem,
    InitialGuess,
    Modality,
    SensorSeries,
    SensorSpec,
)
from vind.errors import CalibrationError

# the compiled kernels compile once per machine: keep these tests on one xdist worker
pytestmark = pytest.mark.xdist_group("calibration")


def test_build_sorts_and_drops_duplicate_stamps() -> None:
    s = SensorSeries.build(np.array([3, 1, 2, 2]), np.arange(12.0).reshape(4, 3), np.eye(3))
    np.testing.assert_array_equal(s.stamps_ns, [1, 2, 3])
    np.testing.assert_array_equal(s.values[:, 0], [3.0, 6.0, 0.0])
    assert s.covariance.shape == (3, 3, 3) and s.mask is not None and s.mask.all()
    with pytest.raises(CalibrationError, match="integer nanoseconds"):
        SensorSeries.build(np.array([0.5, 1.0]), np.zeros((2, 3)), np.eye(3))
    with pytest.raises(CalibrationError, match=r"expected values of shape \(3, 7\)"):
        s.check(Modality.POSE3D, "mocap")


def test_problem_validation_messages() -> None:
    def problem(**sensors: SensorSpec) -> CalibrationProblem:
        return CalibrationProblem("ref", sensors)

    with pytest.raises(CalibrationError, match="reference: expected one of the sensors"):
        problem(mocap=SensorSpec(Modality.POSE3D)).validate()
    with pytest.raises(CalibrationError, match="expected a sensor that sees rotation"):
        problem(ref=SensorSpec(Modality.POSITION), m=SensorSpec(Modality.POSE3D)).validate()
    with pytest.raises(CalibrationError, match="expected a pose3d sensor, or an IMU"):
        problem(ref=SensorSpec(Modality.GYRO), t=SensorSpec(Modality.TWIST)).validate()
    problem(ref=SensorSpec(Modality.GYRO), a=SensorSpec(Modality.ACCEL, rigid_with="ref"))
    with pytest.raises(CalibrationError, match="not a sensor of the problem"):
        problem(
            ref=SensorSpec(Modality.POSE3D), a=SensorSpec(Modality.ACCEL, rigid_with="imu")
        ).validate()
    with pytest.raises(CalibrationError, match="rigid_with forms a cycle"):
        problem(
            ref=SensorSpec(Modality.POSE3D),
            a=SensorSpec(Modality.GYRO, rigid_with="b"),
            b=SensorSpec(Modality.ACCEL, rigid_with="a"),
        ).validate()
    with pytest.raises(CalibrationError, match="initial.bias: expected 3 values"):
        problem(
            ref=SensorSpec(Modality.POSE3D),
            g=SensorSpec(Modality.GYRO, initial=InitialGuess(bias=(0.0,))),
        ).validate()
    with pytest.raises(CalibrationError, match="noise_std: expected 6 positive values"):
        problem(ref=SensorSpec(Modality.POSE3D, noise_std=(1.0,))).validate()
    with pytest.raises(CalibrationError, match="estimate_world_frame applies to pose3d"):
        problem(
            ref=SensorSpec(Modality.POSE3D), g=SensorSpec(Modality.GYRO, estimate_world_frame=True)
        ).validate()
    with pytest.raises(CalibrationError, match="defines the world frame"):
        problem(ref=SensorSpec(Modality.POSE3D, estimate_world_frame=True)).validate()
    with pytest.raises(CalibrationError, match="spline_order: expected 3"):
        CalibrationOptions(spline_order=8)
    with pytest.raises(CalibrationError, match="knot_spacings_s: expected positive"):
        CalibrationOptions(knot_spacings_s=(0.1, -0.1))
