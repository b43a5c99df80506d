"""Motion and measurement models for the filter bank (pure math: numpy and numba).

A model is configuration (a kernel id, parameter arrays, names); the mathematics lives in
numba kernels shared by every filter of :mod:`vind.filters`.
"""

from __future__ import annotations

from vind.models.measurement import (
    MEASUREMENT_CLASSES,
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
    measurement_class,
    measurement_model_from_name,
)
from vind.models.motion import (
    KINEMATIC_QUANTITIES,
    Augmented,
    Cv2D,
    Imu3D,
    LinearMotionModel,
    MotionModel,
    Omni3D,
    PlanarImu,
    PointCa2D,
    PointCa3D,
    PointCv2D,
    PointCv3D,
    PointMass,
    Unicycle2D,
)
from vind.models.registry import (
    MOTION_MODEL_REGISTRY,
    ModelParameter,
    MotionModelRegistry,
    MotionModelSpec,
    motion_model_from_name,
    motion_model_spec,
    register_motion_model,
)

__all__ = [
    "KINEMATIC_QUANTITIES",
    "MEASUREMENT_CLASSES",
    "MEASUREMENT_MODELS",
    "MOTION_MODEL_REGISTRY",
    "Accel2DMeasurement",
    "Accel3DMeasurement",
    "Augmented",
    "Cv2D",
    "Imu3D",
    "LinearMeasurement",
    "LinearMotionModel",
    "MaskLike",
    "MeasurementModel",
    "ModelParameter",
    "MotionModel",
    "MotionModelRegistry",
    "MotionModelSpec",
    "Omni3D",
    "PlanarImu",
    "PointCa2D",
    "PointCa3D",
    "PointCv2D",
    "PointCv3D",
    "PointMass",
    "Pose2DMeasurement",
    "Pose3DMeasurement",
    "RangeMeasurement",
    "Twist2DMeasurement",
    "Twist3DMeasurement",
    "Unicycle2D",
    "mask_bits",
    "measurement_class",
    "measurement_model_from_name",
    "motion_model_from_name",
    "motion_model_spec",
    "register_motion_model",
]
