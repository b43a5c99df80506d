"""Simulated velocity sensors: wheel odometry and the generic Twist3D sensor."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vind.errors import ConfigError
from vind.msg import MessageKind
from vind.sim import (
    EulerTrajectory,
    Harmonics,
    Mounting,
    TwistSensor,
    WheelOdometry,
    drone_path_3d,
    pioneer_lab_path,
    pioneer_odometry,
)


def test_twist_of_an_offset_sensor_on_a_spinning_body() -> None:
    zero = Harmonics()
    spin = EulerTrajectory(zero, zero, zero, Harmonics(0.0, 2.0), zero, zero, 0.0, 10.0)
    sensor = TwistSensor(
        name="vo",
        rate_hz=10.0,
        mounting=Mounting.from_euler_zyx_deg((0.5, 0.0, 0.0), yaw_deg=90.0),
        linear_sigma_m_s=(0.0, 0.0, 0.0),
        angular_sigma_rad_s=(0.0, 0.0, 0.0),
    )
    s = sensor.sample(spin, 0.0, 1.0, np.random.default_rng(0))
    # v = ω × r = (0, 1, 0) in the body = (1, 0, 0) in the sensor frame (yawed +90°)
    np.testing.assert_allclose(s.linear_m_s, np.tile([1.0, 0.0, 0.0], (10, 1)), atol=1e-12)
    np.testing.assert_allclose(s.angular_rad_s, np.tile([0.0, 0.0, 2.0], (10, 1)), atol=1e-12)


def test_twist_mask_publishes_nan_for_unmeasured_components() -> None:
    sensor = TwistSensor(name="vo", rate_hz=20.0, mask=0b100011)
    msgs = sensor.generate(drone_path_3d(5.0, 0), 0.0, 1.0, np.random.default_rng(0))
    m = msgs[0]
    assert m.kind is MessageKind.TWIST3D and m.mask == 0b100011
    assert np.isnan(m.values[[2, 3, 4]]).all() and np.isfinite(m.values[[0, 1, 5]]).all()
    assert m.covariance[2, 2] == 0.0 and m.covariance[0, 0] == pytest.approx(1e-4)
    with pytest.raises(ConfigError, match=r"vo\.mask: expected a bitfield in 1\.\.63"):
        TwistSensor(name="vo", rate_hz=20.0, mask=0)


def test_wheel_odometry_scale_errors_and_noise() -> None:
    traj = pioneer_lab_path(60.0, 2)
    odo = pioneer_odometry()
    exact = replace(odo, vx_sigma_m_s=0.0, yaw_rate_sigma_rad_s=0.0)
    s = exact.sample(traj, 0.0, 60.0, np.random.default_rng(0))
    st = traj.evaluate(s.t_s)
    np.testing.assert_allclose(s.vx_m_s, 1.02 * st.velocity_body_m_s[:, 0], atol=1e-12)
    np.testing.assert_allclose(s.yaw_rate_rad_s, 0.97 * st.omega_rad_s[:, 2], atol=1e-12)
    noisy = odo.sample(traj, 0.0, 60.0, np.random.default_rng(1))
    n = len(noisy)
    np.testing.assert_allclose(
        (noisy.vx_m_s - 1.02 * st.velocity_body_m_s[:, 0]).std(), 0.01, rtol=4 / np.sqrt(2 * n)
    )
    msgs = odo.messages(noisy)
    assert len(msgs) == 600 and odo.rate_hz == 10.0
    assert msgs[0].kind is MessageKind.TWIST2D and msgs[0].mask == 0b101
    assert np.isnan(msgs[0].values[1])
    truth = odo.truth().parameters
    assert truth["vx_scale_error"] == pytest.approx(0.02)
    assert truth["yaw_rate_scale_error"] == pytest.approx(-0.03)


def test_wheel_odometry_rejects_negative_sigma() -> None:
    with pytest.raises(ConfigError, match=r"odom\.vx_sigma_m_s: expected σ ≥ 0"):
        WheelOdometry(name="odom", rate_hz=10.0, vx_sigma_m_s=-0.1)
