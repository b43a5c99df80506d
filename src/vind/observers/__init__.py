"""Measurement producers: attitude observers and position fixes from raw sensor data.

- :mod:`vind.observers.mahony` — Mahony's explicit complementary filter (gyro + accel [+ mag]),
  attitude and gyro bias, with a numba-compiled batch run;
- :mod:`vind.observers.attitude` — an inertial-frame complementary filter (gyro + accel [+ mag])
  with gyro bias, rest detection and magnetic disturbance rejection, after VQF's ideas;
- :mod:`vind.observers.attitude_errors` — BROAD's total / heading / inclination errors;
- :mod:`vind.observers.trilateration` — position from ranges to known beacons (weighted
  Gauss–Newton, covariance, degenerate-geometry flag);
- :mod:`vind.observers.gnss` — WGS-84 geodetic ↔ ECEF ↔ local ENU, with covariances.

Pure mathematics: numpy, scipy and numba only; no I/O.
"""

from vind.observers.attitude import (
    AttitudeFilter,
    AttitudeFilterConfig,
    AttitudeTrajectory,
    attitude_filter_run,
    inclination_covariance,
)
from vind.observers.attitude_errors import AttitudeErrors, attitude_error_angles, attitude_errors
from vind.observers.gnss import (
    WGS84_A_M,
    WGS84_B_M,
    WGS84_E2,
    WGS84_F,
    EnuDatum,
    covariance_ecef_from_enu,
    covariance_enu_from_ecef,
    covariance_enu_from_local_enu,
    ecef_from_enu,
    ecef_from_geodetic,
    enu_from_ecef,
    enu_from_geodetic,
    geodetic_from_ecef,
    geodetic_from_enu,
    rotation_enu_from_ecef,
)
from vind.observers.mahony import (
    MahonyConfig,
    MahonyMode,
    MahonyState,
    MahonyTrajectory,
    attitude_from_accel,
    attitude_from_accel_mag,
    mahony_batch,
    mahony_initial_state,
    mahony_run,
    mahony_update,
)
from vind.observers.trilateration import (
    CovarianceScaling,
    RangeModel,
    TrilaterationResult,
    TrilaterationStatus,
    trilaterate,
    trilaterate_linear,
)

__all__ = [
    "WGS84_A_M",
    "WGS84_B_M",
    "WGS84_E2",
    "WGS84_F",
    "AttitudeErrors",
    "AttitudeFilter",
    "AttitudeFilterConfig",
    "AttitudeTrajectory",
    "CovarianceScaling",
    "EnuDatum",
    "MahonyConfig",
    "MahonyMode",
    "MahonyState",
    "MahonyTrajectory",
    "RangeModel",
    "TrilaterationResult",
    "TrilaterationStatus",
    "attitude_error_angles",
    "attitude_errors",
    "attitude_filter_run",
    "attitude_from_accel",
    "attitude_from_accel_mag",
    "covariance_ecef_from_enu",
    "covariance_enu_from_ecef",
    "covariance_enu_from_local_enu",
    "ecef_from_enu",
    "ecef_from_geodetic",
    "enu_from_ecef",
    "enu_from_geodetic",
    "geodetic_from_ecef",
    "geodetic_from_enu",
    "inclination_covariance",
    "mahony_batch",
    "mahony_initial_state",
    "mahony_run",
    "mahony_update",
    "rotation_enu_from_ecef",
    "trilaterate",
    "trilaterate_linear",
]
