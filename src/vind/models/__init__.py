"""Motion and measurement models for the filter bank (pure math: numpy and numba).

A model is configuration (a kernel id, parameter arrays, names); the mathematics lives in
numba kernels shared by every filter of :mod:`vind.filters`.
"""

from __future__ import annotations

from vind.models.measurement import (
    MEASUREMENT_MODELS,
    Accel2DMeasurement,
    Accel3DMeasurement,
    LinearMeasurement,
    MaskLike,
    MeasurementModel,
    Pose2DMeasurement,
    Pose3DMeasurement,
    RangeMeasurement,
    Twist2DMeasurement,
    Twist3DMeasurement,
    mask_bits,
    measurement_model_from_name,
)
from vind.models.motion import (
    KINEMATIC_QUANTITIES,
    MOTION_MODELS,
    Augmented,
    Cv2D,
    Imu3D,
    LinearMotionModel,
    MotionModel,
    Omni3D,
    PlanarImu,
    Unicycle2D,
    motion_model_from_name,
)

__all__ = [
    "KINEMATIC_QUANTITIES",
    "MEASUREMENT_MODELS",
    "MOTION_MODELS",
    "Accel2DMeasurement",
    "Accel3DMeasurement",
    "Augmented",
    "Cv2D",
    "Imu3D",
    "LinearMeasurement",
    "LinearMotionModel",
    "MaskLike",
    "MeasurementModel",
    "MotionModel",
    "Omni3D",
    "PlanarImu",
    "Pose2DMeasurement",
    "Pose3DMeasurement",
    "RangeMeasurement",
    "Twist2DMeasurement",
    "Twist3DMeasurement",
    "Unicycle2D",
    "mask_bits",
    "measurement_model_from_name",
    "motion_model_from_name",
]
