"""vind.observers.attitude: the inertial-frame attitude filter on synthetic IMU data."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vind.errors import ConfigError, GeometryError
from vind.geometry import FloatArray, matrix_from_quat, quat_from_euler_zyx, rotation_angle_between
from vind.observers import (
    AttitudeFilter,
    AttitudeFilterConfig,
    attitude_filter_run,
    attitude_from_accel_mag,
    inclination_covariance,
)

RATE_HZ = 200.0
DT = 1.0 / RATE_HZ
FIELD_ENU = np.array([0.0, 20.0, -40.0])  # µT: north and down, dip ≈ 63°


def _static(q_wxyz: FloatArray, n: int, bias: FloatArray, seed: int = 0) -> tuple[FloatArray, ...]:
    """A resting IMU at attitude q: gyro = bias + noise, accel = Rᵀ g_up, mag = Rᵀ field."""
    rng = np.random.default_rng(seed)
    R = matrix_from_quat(q_wxyz)
    gyr = bias + rng.normal(0.0, 1e-3, (n, 3))
    acc = R.T @ np.array([0.0, 0.0, 9.81]) + rng.normal(0.0, 0.02, (n, 3))
    mag = R.T @ FIELD_ENU + rng.normal(0.0, 0.2, (n, 3))
    return gyr, acc, np.ascontiguousarray(mag)


def test_static_attitude_and_rest_bias() -> None:
    q_true = quat_from_euler_zyx(0.7, 0.2, -0.3)
    bias = np.array([0.01, -0.02, 0.005])
    gyr, acc, mag = _static(q_true, 4000, bias)
    tr = attitude_filter_run(gyr, acc, DT, mag=mag)
    assert tr.q_wxyz.shape == (4000, 4)
    # the first sample sets the attitude from accelerometer and magnetometer
    assert (
        float(rotation_angle_between(tr.q_wxyz[0], attitude_from_accel_mag(acc[0], mag[0]))) < 1e-9
    )
    # at rest the bias is the gyro's mean, and the attitude stays put
    np.testing.assert_allclose(tr.bias_rad_s[-1], bias, atol=5e-4)
    assert math.degrees(float(rotation_angle_between(tr.q_wxyz[-1], q_true))) < 0.5


def test_gyro_only_heading_without_magnetometer() -> None:
    q_true = quat_from_euler_zyx(1.0, 0.0, 0.0)
    gyr, acc, _ = _static(q_true, 1000, np.zeros(3))
    q = attitude_filter_run(gyr, acc, DT).q_wxyz
    # 6D: the heading starts at zero (the accelerometer cannot see yaw), roll and pitch ≈ 0
    up = matrix_from_quat(q[-1])[2]
    assert math.degrees(math.acos(min(1.0, float(up[2])))) < 0.3
    assert math.degrees(float(rotation_angle_between(q[-1], [1.0, 0.0, 0.0, 0.0]))) < 0.5


def test_live_updates_equal_the_batch() -> None:
    rng = np.random.default_rng(3)
    n = 500
    gyr = rng.normal(0.0, 0.5, (n, 3))
    acc = rng.normal(0.0, 1.0, (n, 3)) + np.array([0.0, 0.0, 9.81])
    mag = rng.normal(0.0, 1.0, (n, 3)) + FIELD_ENU
    f = AttitudeFilter(use_mag=True)
    assert not f.initialised
    live = np.array([f.update(gyr[k], acc[k], DT, mag[k]) for k in range(n)])
    assert f.initialised
    np.testing.assert_array_equal(live, attitude_filter_run(gyr, acc, DT, mag=mag).q_wxyz)
    np.testing.assert_array_equal(f.q_wxyz, live[-1])


def test_non_finite_samples_are_skipped() -> None:
    gyr, acc, mag = _static(quat_from_euler_zyx(0.3, 0.1, 0.1), 200, np.zeros(3))
    f = AttitudeFilter(use_mag=True)
    for k in range(100):
        f.update(gyr[k], acc[k], DT, mag[k])
    before = f.q_wxyz
    f.update([math.nan, 0.0, 0.0], acc[100], DT, mag[100])  # no gyro: nothing happens
    np.testing.assert_array_equal(f.q_wxyz, before)
    q = f.update(gyr[101], [math.nan] * 3, DT, [math.inf] * 3)  # gyro only
    assert np.all(np.isfinite(q))


def test_magnetic_disturbance_is_rejected_then_adopted() -> None:
    q_true = quat_from_euler_zyx(0.4, 0.0, 0.0)
    cfg = AttitudeFilterConfig(mag_new_s=5.0)
    gyr, acc, mag = _static(q_true, 3000, np.zeros(3))
    f = AttitudeFilter(cfg, use_mag=True)
    for k in range(3000):
        f.update(gyr[k], acc[k], DT, mag[k])
    heading_before = f.q_wxyz
    # a magnet nearby: the field turns 40° and doubles
    R = matrix_from_quat(q_true)
    disturbed = R.T @ (2.0 * matrix_from_quat(quat_from_euler_zyx(0.7, 0.0, 0.0)) @ FIELD_ENU)
    for k in range(400):  # 2 s: rejected, the heading holds
        f.update(gyr[k], acc[k], DT, disturbed)
    assert f.mag_disturbed
    assert math.degrees(float(rotation_angle_between(f.q_wxyz, heading_before))) < 0.2
    for k in range(1400):  # 7 s in all, longer than mag_new_s: the new field is the reference
        f.update(gyr[k], acc[k], DT, disturbed)
    assert not f.mag_disturbed


def test_config_errors_name_the_field() -> None:
    with pytest.raises(ConfigError, match=r"AttitudeFilterConfig.tau_acc_s: expected a finite"):
        AttitudeFilterConfig(tau_acc_s=0.0)
    with pytest.raises(ConfigError, match=r"k_bias_1_s: expected a finite number >= 0"):
        AttitudeFilterConfig(k_bias_1_s=-1.0)
    with pytest.raises(GeometryError, match="dt_s: expected a non-negative interval"):
        AttitudeFilter(use_mag=False).update([0, 0, 0], [0, 0, 9.81], -0.1)
    with pytest.raises(GeometryError, match="expected 3 real numbers"):
        AttitudeFilter(use_mag=False).update([0, 0], [0, 0, 9.81], 0.01)
    with pytest.raises(GeometryError, match="accel_m_s2: expected 3 rows"):
        attitude_filter_run(np.zeros((3, 3)), np.zeros((2, 3)) + 9.81, DT)
    with pytest.raises(GeometryError, match="dt_s: expected a sample period"):
        attitude_filter_run(np.zeros((3, 3)), np.zeros((3, 3)) + 9.81)


def test_inclination_covariance_formula() -> None:
    v = inclination_covariance(0.5, 1e-3, np.array([0.0, 4.0]), 0.01, 9.81)
    np.testing.assert_allclose(v[0], 1e-6 / 1.0)
    np.testing.assert_allclose(v[1], 1e-6 + 0.5 * 4.0 * 0.01 / (2 * 9.81**2))
    with pytest.raises(GeometryError, match="expected positive numbers"):
        inclination_covariance(0.0, 1e-3, 1.0, 0.01)
