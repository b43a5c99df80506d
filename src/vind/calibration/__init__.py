"""Autocalibration: every sensor's extrinsic, time offset and biases from one recording.

A continuous-time uniform B-spline (cumulative on SO(3), plain in R³) represents the body
trajectory; every sensor's prediction at its own shifted time comes from it analytically, and a
Levenberg–Marquardt solver on the block-banded normal equations estimates the spline and the
calibration together (Furgale, Rehder & Siegwart 2013, generalised to any number of pose,
position, twist, gyro and accelerometer sensors). See docs/calibration.md.

Entry point: :func:`calibrate` with one :class:`SensorSeries` per sensor and a
:class:`CalibrationProblem`; the :class:`CalibrationResult` gives the estimates with standard
deviations, the cross-validation curve, residual statistics, warnings and
``to_config_fragment()``.

This package is mathematics on arrays and does no I/O: series from messages, the ``vind
calibrate`` configuration file and the report live in :mod:`vind.calibration.io`.
"""

from vind.calibration.bias_spline import BiasSpline
from vind.calibration.bspline import UniformGrid, basis_matrix, cumulative_basis_matrix
from vind.calibration.pipeline import calibrate
from vind.calibration.problem import (
    CalibrationOptions,
    CalibrationProblem,
    InitialGuess,
    SensorSpec,
)
from vind.calibration.result import (
    BiasCurve,
    CalibrationResult,
    CrossValidationPoint,
    ResidualStats,
    SensorCalibration,
)
from vind.calibration.series import Modality, SensorSeries
from vind.calibration.solver import StepInfo
from vind.calibration.trajectory import SplineTrajectory, TrajectoryEval

__all__ = [
    "BiasCurve",
    "BiasSpline",
    "CalibrationOptions",
    "CalibrationProblem",
    "CalibrationResult",
    "CrossValidationPoint",
    "InitialGuess",
    "Modality",
    "ResidualStats",
    "SensorCalibration",
    "SensorSeries",
    "SensorSpec",
    "SplineTrajectory",
    "StepInfo",
    "TrajectoryEval",
    "UniformGrid",
    "basis_matrix",
    "calibrate",
    "cumulative_basis_matrix",
]
