"""Simulated IMUs: known answers, strapdown consistency, delays, noise statistics, messages."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.typing import NDArray

from vind.errors import ConfigError
from vind.geometry import matrix_from_quat, so3_exp, so3_log
from vind.msg import MessageKind, to_proto, validate_proto
from vind.sim import (
    EulerTrajectory,
    Harmonics,
    ImuSensor,
    Mounting,
    arduimu_v3,
    drone_path_3d,
    pioneer_lab_path,
    xsens_mti30,
)
from vind.sim.sensors.imu import DEG, MICRO_G
from vind.sim.trajectory import GRAVITY_M_S2, GRAVITY_W_M_S2

F = NDArray[np.float64]


def _ideal_imu(rate_hz: float = 1000.0, mounting: Mounting | None = None) -> ImuSensor:
    return ImuSensor(name="imu", rate_hz=rate_hz, mounting=mounting or Mounting())


def _still(yaw_rate: float = 0.0) -> EulerTrajectory:
    zero = Harmonics()
    return EulerTrajectory(zero, zero, Harmonics(1.0), Harmonics(0.3, yaw_rate), zero, zero, 0, 10)


def test_at_rest_the_accelerometer_reads_minus_gravity() -> None:
    s = _ideal_imu(100.0).sample(_still(), 0.0, 1.0, np.random.default_rng(0))
    np.testing.assert_allclose(s.accel_m_s2, np.tile([0, 0, GRAVITY_M_S2], (100, 1)), atol=1e-12)
    np.testing.assert_allclose(s.gyro_rad_s, 0.0, atol=1e-15)
    upside_down = _ideal_imu(100.0, Mounting.from_euler_zyx_deg(roll_deg=180.0))
    s = upside_down.sample(_still(), 0.0, 1.0, np.random.default_rng(0))
    np.testing.assert_allclose(s.accel_m_s2[0], [0, 0, -GRAVITY_M_S2], atol=1e-12)


def test_lever_arm_and_rotated_mounting_known_answer() -> None:
    # body spinning at 2 rad/s about z; IMU 0.5 m ahead, yawed +90° (sensor x = body y)
    w = 2.0
    imu = _ideal_imu(100.0, Mounting.from_euler_zyx_deg((0.5, 0.0, 0.0), yaw_deg=90.0))
    gyro, accel = imu.ideal(_still(yaw_rate=w), np.array([1.0]))
    np.testing.assert_allclose(gyro, [[0, 0, w]], atol=1e-12)
    # centripetal −ω² r along body x = along sensor −y … so +ω² r along sensor y
    np.testing.assert_allclose(accel, [[0.0, w * w * 0.5, GRAVITY_M_S2]], atol=1e-12)


def _strapdown(gyro: F, accel: F, dt: float, R0: F, v0: F, p0: F) -> tuple[F, F, F]:
    """Integrate sensor-frame rate and specific force (trapezoid + coning term)."""
    R, v, p = R0.copy(), v0.copy(), p0.copy()
    a_prev = R @ accel[0] + GRAVITY_W_M_S2
    for k in range(len(gyro) - 1):
        phi = 0.5 * dt * (gyro[k] + gyro[k + 1]) + dt * dt / 12.0 * np.cross(gyro[k], gyro[k + 1])
        R = R @ so3_exp(phi)
        a = R @ accel[k + 1] + GRAVITY_W_M_S2
        v_next = v + 0.5 * dt * (a_prev + a)
        p = p + 0.5 * dt * (v + v_next) + dt * dt / 12.0 * (a_prev - a)
        v, a_prev = v_next, a
    return R, v, p


def test_integrating_noise_free_imu_reproduces_the_trajectory() -> None:
    traj = drone_path_3d(20.0, seed=2)
    mount = Mounting.from_euler_zyx_deg((0.12, -0.05, 0.08), 30.0, -10.0, 170.0)
    imu = _ideal_imu(1000.0, mount)
    t0, t1 = 5.0, 8.0
    s = imu.sample(traj, t0, t1 + 1e-6, np.random.default_rng(0))
    st = traj.evaluate([t0, s.t_s[-1]])
    p, v, _ = st.point(mount.t)
    R = matrix_from_quat(st.q_wxyz) @ mount.R
    R_end, v_end, p_end = _strapdown(s.gyro_rad_s, s.accel_m_s2, 1e-3, R[0], v[0], p[0])
    assert np.linalg.norm(so3_log(R[1].T @ R_end)) < 1e-5
    assert np.linalg.norm(v_end - v[1]) < 2e-4
    assert np.linalg.norm(p_end - p[1]) < 2e-4  # metres after 3 s at several m/s²


def test_delay_shifts_the_time_of_validity() -> None:
    traj = drone_path_3d(10.0, seed=1)
    d = 0.037
    imu = replace(_ideal_imu(200.0), delay_s=d)
    s = imu.sample(traj, 2.0, 3.0, np.random.default_rng(0))
    assert s.stamps_ns[0] == 2_000_000_000 and s.stamps_ns[1] == 2_005_000_000
    np.testing.assert_allclose(s.t_s, s.stamps_ns * 1e-9 - d)
    gyro, accel = imu.ideal(traj, s.stamps_ns * 1e-9 - d)
    np.testing.assert_allclose(s.gyro_rad_s, gyro)
    np.testing.assert_allclose(s.accel_m_s2, accel)
    assert imu.truth().time_offset_s == -d


def test_noise_and_bias_statistics_match_the_configuration() -> None:
    traj = pioneer_lab_path(60.0, seed=0)
    imu = replace(arduimu_v3(rate_hz=200.0), gyro_bias_walk=1e-3, accel_bias_walk=1e-2)
    s = imu.sample(traj, 0.0, 60.0, np.random.default_rng(11))
    gyro, accel = imu.ideal(traj, s.t_s)
    n = len(s)
    for meas, ideal, bias, sigma, b0 in (
        (s.gyro_rad_s, gyro, s.gyro_bias_rad_s, imu.gyro_sigma_rad_s, imu.gyro_bias_rad_s),
        (s.accel_m_s2, accel, s.accel_bias_m_s2, imu.accel_sigma_m_s2, imu.accel_bias_m_s2),
    ):
        white = meas - ideal - bias
        np.testing.assert_allclose(white.std(axis=0), sigma, rtol=4.0 / np.sqrt(2 * n))
        np.testing.assert_allclose(white.mean(axis=0), 0.0, atol=4.0 * sigma / np.sqrt(n))
        np.testing.assert_array_equal(bias[0], b0)
    dt = 1.0 / imu.rate_hz
    for bias, walk in ((s.gyro_bias_rad_s, 1e-3), (s.accel_bias_m_s2, 1e-2)):
        np.testing.assert_allclose(
            np.diff(bias, axis=0).std(axis=0), walk * np.sqrt(dt), rtol=4.0 / np.sqrt(2 * n)
        )


def test_constant_bias_without_walk() -> None:
    imu = replace(xsens_mti30(), gyro_bias_walk=0.0, accel_bias_walk=0.0)
    s = imu.sample(_still(), 0.0, 5.0, np.random.default_rng(3))
    np.testing.assert_array_equal(s.gyro_bias_rad_s, np.tile(imu.gyro_bias_rad_s, (len(s), 1)))
    np.testing.assert_allclose(
        s.accel_m_s2.mean(axis=0) - [0, 0, GRAVITY_M_S2],
        imu.accel_bias_m_s2,
        atol=4 * imu.accel_sigma_m_s2 / np.sqrt(len(s)),
    )


def test_preset_figures() -> None:
    x, a = xsens_mti30(), arduimu_v3()
    assert x.rate_hz == a.rate_hz == 100.0
    assert x.gyro_noise_density == pytest.approx(0.01 * DEG)
    assert x.accel_noise_density == pytest.approx(60 * MICRO_G)
    assert a.gyro_noise_density == pytest.approx(0.05 * DEG)
    assert a.accel_noise_density == pytest.approx(400 * MICRO_G)
    assert a.gyro_sigma_rad_s == pytest.approx(0.05 * DEG * 10.0)  # density · √100 Hz
    assert np.abs(a.accel_bias_m_s2).max() == pytest.approx(0.06)
    assert np.abs(a.gyro_bias_rad_s).max() == pytest.approx(0.5 * DEG)
    assert np.abs(x.gyro_bias_rad_s).max() < np.abs(a.gyro_bias_rad_s).max() / 5


def test_messages_layout_and_validity() -> None:
    imu = xsens_mti30("xs")
    rng = np.random.default_rng(0)
    msgs = imu.generate(pioneer_lab_path(10.0, 0), 0.0, 2.0, rng)
    assert len(msgs) == 2 * 200
    gyro, accel = msgs[0::2], msgs[1::2]
    assert all(m.kind is MessageKind.TWIST3D and m.mask == 0b111000 for m in gyro)
    assert all(m.kind is MessageKind.ACCEL3D and m.mask == 0b000111 for m in accel)
    assert [m.stamp_ns for m in gyro] == [m.stamp_ns for m in accel]
    assert [m.seq for m in msgs] == list(range(len(msgs)))
    assert np.isnan(gyro[0].values[:3]).all() and np.isfinite(gyro[0].values[3:]).all()
    assert np.isnan(accel[0].values[3:]).all()
    assert accel[0].values[2] == pytest.approx(GRAVITY_M_S2, abs=0.1)
    assert gyro[0].covariance[3, 3] == pytest.approx(imu.gyro_sigma_rad_s**2)
    assert gyro[0].covariance[0, 0] == 0.0
    assert {m.frame_id for m in msgs} == {m.source_id for m in msgs} == {"xs"}
    for m in msgs[::37]:
        validate_proto(to_proto(m))
    again = imu.messages(imu.sample(pioneer_lab_path(10.0, 0), 0.0, 2.0, np.random.default_rng(0)))
    assert all(a.equals(b) for a, b in zip(msgs, again, strict=True))


def test_planar_view_of_a_level_imu() -> None:
    traj = pioneer_lab_path(30.0, 4)
    imu = _ideal_imu(100.0)
    s = imu.sample(traj, 0.0, 30.0, np.random.default_rng(0))
    p = s.planar()
    st = traj.evaluate(s.t_s)
    yaw = st.yaw_rad
    # forward and lateral (centripetal) acceleration of a non-holonomic robot
    a_fwd = np.cos(yaw) * st.accel_m_s2[:, 0] + np.sin(yaw) * st.accel_m_s2[:, 1]
    a_lat = -np.sin(yaw) * st.accel_m_s2[:, 0] + np.cos(yaw) * st.accel_m_s2[:, 1]
    np.testing.assert_allclose(p.ax_m_s2, a_fwd, atol=1e-12)
    np.testing.assert_allclose(p.ay_m_s2, a_lat, atol=1e-12)
    centripetal = st.velocity_body_m_s[:, 0] * st.omega_rad_s[:, 2]  # v ω
    np.testing.assert_allclose(p.ay_m_s2, centripetal, atol=1e-12)
    np.testing.assert_allclose(p.omega_z_rad_s, st.omega_rad_s[:, 2])
    msgs = imu.planar_messages(s)
    assert [m.kind for m in msgs[:2]] == [MessageKind.TWIST2D, MessageKind.ACCEL2D]
    assert msgs[0].mask == 0b100 and msgs[1].mask == 0b011


def test_invalid_configuration_is_named() -> None:
    with pytest.raises(ConfigError, match=r"imu\.gyro_noise_density: expected ≥ 0, got -1"):
        ImuSensor(name="imu", rate_hz=100.0, gyro_noise_density=-1.0)
    with pytest.raises(ConfigError, match=r"imu\.accel_bias_m_s2: expected 3 finite numbers"):
        ImuSensor(name="imu", rate_hz=100.0, accel_bias_m_s2=(0.0, 1.0))  # type: ignore[arg-type]
