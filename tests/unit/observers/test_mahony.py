"""Tests of vind.observers.mahony: equality with ahrs, convergence, bias, edge cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ahrs.common.orientation import acc2q, am2q
from ahrs.filters import Mahony

from vind.errors import ConfigError, GeometryError
from vind.geometry import (
    matrix_from_quat,
    quat_conjugate,
    quat_from_euler_zyx,
    quat_from_rotvec,
    quat_multiply,
    quat_rotate,
    rotation_angle_between,
)
from vind.geometry.checks import FloatArray
from vind.observers import (
    MahonyConfig,
    MahonyState,
    attitude_from_accel,
    attitude_from_accel_mag,
    mahony_batch,
    mahony_initial_state,
    mahony_run,
    mahony_update,
)

G = 9.81
MAG_WORLD = np.array([0.0, 20.0, -40.0])  # ENU, µT: north and down, as in Berlin


def random_imu(n: int, seed: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    rng = np.random.default_rng(seed)
    gyr = rng.normal(scale=0.7, size=(n, 3))
    acc = rng.normal(scale=1.0, size=(n, 3)) + np.array([0.5, -0.3, G])
    mag = rng.normal(scale=5.0, size=(n, 3)) + np.array([3.0, 20.0, -40.0])
    return gyr, acc, mag


def same_rotation(p: FloatArray, q: FloatArray, atol: float) -> None:
    err = np.minimum(np.abs(p - q).max(axis=-1), np.abs(p + q).max(axis=-1))
    assert float(err.max()) <= atol, f"max difference {float(err.max()):.3g} > {atol:g}"


def simulate(
    n: int,
    dt: float,
    omega_body: FloatArray,
    bias: FloatArray,
    q0: FloatArray,
    seed: int,
    gyro_noise: float = 0.002,
    acc_noise: float = 0.02,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Constant body rate: q_k = q0 ⊗ exp(ω k dt). Returns q_true, gyro, accel, mag."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)[:, None]
    q_true = quat_multiply(q0, quat_from_rotvec(k * dt * omega_body))
    up_body = quat_rotate(quat_conjugate(q_true), np.array([0.0, 0.0, 1.0]))
    mag_body = quat_rotate(quat_conjugate(q_true), MAG_WORLD)
    gyr = omega_body + bias + rng.normal(scale=gyro_noise, size=(n, 3))
    acc = G * up_body + rng.normal(scale=acc_noise, size=(n, 3))
    mag = mag_body + rng.normal(scale=0.3, size=(n, 3))
    return q_true, gyr, acc, mag


# --- equality with ahrs -----------------------------------------------------------------------


@pytest.mark.parametrize("with_mag", [False, True])
@pytest.mark.parametrize("given_q0", [False, True])
def test_ahrs_mode_equals_ahrs(with_mag: bool, given_q0: bool) -> None:
    gyr, acc, mag = random_imu(3000, seed=11)
    q0 = quat_from_euler_zyx(0.3, -0.2, 0.1)
    b0 = np.array([0.01, -0.02, 0.005])
    cfg = MahonyConfig(
        kp=0.8,
        ki=0.25,
        q0_wxyz=tuple(q0) if given_q0 else None,
        bias0_rad_s=tuple(b0),
        mode="ahrs",
    )
    ref = Mahony(
        gyr=gyr,
        acc=acc,
        mag=mag if with_mag else None,
        Dt=0.005,
        k_P=0.8,
        k_I=0.25,
        q0=q0 if given_q0 else None,
        b0=b0.copy(),
    )
    run = mahony_run(gyr, acc, 0.005, mag=mag if with_mag else None, config=cfg)
    same_rotation(run.q_wxyz, ref.Q, atol=1e-9)
    np.testing.assert_allclose(run.bias_rad_s[-1], ref.b, atol=1e-9)


def test_ahrs_mode_quirks_match_ahrs() -> None:
    """Zero gyro readings, zero accelerometer and zero magnetometer samples, as ahrs does them."""
    gyr, acc, mag = random_imu(600, seed=12)
    gyr[100:120] = 0.0  # ahrs: state frozen
    acc[200:220] = 0.0  # ahrs: no correction and no bias compensation
    mag[300:320] = 0.0  # ahrs: falls back to gyro + accel
    cfg = MahonyConfig(kp=1.0, ki=0.3, mode="ahrs")
    ref = Mahony(gyr=gyr, acc=acc, mag=mag, frequency=200.0, k_P=1.0, k_I=0.3)
    same_rotation(mahony_batch(gyr, acc, 1 / 200.0, mag=mag, config=cfg), ref.Q, atol=1e-9)


def test_update_equals_batch_and_ahrs_update() -> None:
    gyr, acc, mag = random_imu(200, seed=13)
    for with_mag in (False, True):
        for mode in ("ahrs", "exact"):
            cfg = MahonyConfig(kp=0.5, ki=0.1, mode=mode, dt_s=0.01)
            m = mag if with_mag else None
            run = mahony_run(gyr, acc, mag=m, config=cfg)
            state = mahony_initial_state(cfg, acc[0], mag[0] if with_mag else None)
            for k in range(1, len(gyr)):
                state = mahony_update(
                    state, gyr[k], acc[k], mag=None if m is None else m[k], config=cfg
                )
            np.testing.assert_allclose(state.q_wxyz, run.q_wxyz[-1], atol=1e-15)
            np.testing.assert_allclose(state.bias_rad_s, run.bias_rad_s[-1], atol=1e-15)
            np.testing.assert_allclose(run.final_state.q_wxyz, state.q_wxyz, atol=1e-15)
    # one step against ahrs's own updateIMU
    ref = Mahony(k_P=0.5, k_I=0.1, Dt=0.01)
    q_ref = ref.updateIMU(np.array([1.0, 0.0, 0.0, 0.0]), gyr[1], acc[1])
    cfg = MahonyConfig(kp=0.5, ki=0.1, mode="ahrs")
    s = mahony_update(MahonyState(np.array([1.0, 0.0, 0.0, 0.0])), gyr[1], acc[1], 0.01, config=cfg)
    np.testing.assert_allclose(s.q_wxyz, q_ref, atol=1e-15)
    np.testing.assert_allclose(s.bias_rad_s, ref.b, atol=1e-15)


def test_initial_attitude_equals_ahrs() -> None:
    _, acc, mag = random_imu(50, seed=14)
    for a, m in zip(acc, mag, strict=True):
        np.testing.assert_allclose(attitude_from_accel(a), acc2q(a.copy()), atol=1e-14)
        same_rotation(attitude_from_accel_mag(a, m), am2q(a.copy(), m.copy()), atol=1e-12)
    # the accel-only attitude explains the reading: Rᵀ e_z ∥ a
    q = attitude_from_accel(acc)
    up = matrix_from_quat(q)[:, 2, :]
    np.testing.assert_allclose(up, acc / np.linalg.norm(acc, axis=1, keepdims=True), atol=1e-14)
    # with a magnetometer the field's horizontal part points north (+y) in the world
    q = attitude_from_accel_mag(acc[0], mag[0])
    h = quat_rotate(q, mag[0])
    assert abs(h[0]) < 1e-12 and h[1] > 0.0


# --- behaviour ---------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["exact", "ahrs"])
def test_converges_and_estimates_gyro_bias(mode: str) -> None:
    dt = 0.01
    bias = np.array([0.03, -0.04, 0.02])
    q0 = quat_from_euler_zyx(0.5, 0.2, -0.3)
    omega = np.array([0.3, -0.2, 0.5])
    q_true, gyr, acc, mag = simulate(12000, dt, omega, bias, q0, seed=21)
    cfg = MahonyConfig(kp=1.0, ki=0.1, q0_wxyz=(1.0, 0.0, 0.0, 0.0), mode=mode)  # type: ignore[arg-type]
    run = mahony_run(gyr, acc, dt, mag=mag, config=cfg)
    late = slice(6000, None)
    np.testing.assert_allclose(run.bias_rad_s[late].mean(axis=0), bias, atol=3e-3)
    err = np.degrees(rotation_angle_between(run.q_wxyz[late], q_true[late]))
    assert float(err.max()) < 1.0
    # gyro + accel only: inclination converges; the rotation about a tilted axis makes the
    # whole bias observable too
    run = mahony_run(gyr, acc, dt, config=cfg)
    up_est = matrix_from_quat(run.q_wxyz[late])[:, 2, :]
    up_true = matrix_from_quat(q_true[late])[:, 2, :]
    incl = np.degrees(np.arccos(np.clip(np.sum(up_est * up_true, axis=1), -1.0, 1.0)))
    assert float(incl.max()) < 1.0
    np.testing.assert_allclose(run.bias_rad_s[late].mean(axis=0), bias, atol=5e-3)


def test_static_converges_to_gravity() -> None:
    dt = 0.01
    q_true = quat_from_euler_zyx(1.0, 0.4, -0.6)
    up_body = quat_rotate(quat_conjugate(q_true), np.array([0.0, 0.0, 1.0]))
    n = 3000
    acc = np.tile(G * up_body, (n, 1))
    gyr = np.zeros((n, 3))
    cfg = MahonyConfig(kp=2.0, ki=0.0, q0_wxyz=(1.0, 0.0, 0.0, 0.0))
    Q = mahony_batch(gyr, acc, dt, config=cfg)
    np.testing.assert_allclose(matrix_from_quat(Q[-1])[2, :], up_body, atol=1e-9)
    # ahrs freezes on an exactly zero gyro reading: the documented difference
    Q_ahrs = mahony_batch(
        gyr, acc, dt, config=MahonyConfig(kp=2.0, ki=0.0, mode="ahrs", q0_wxyz=(1.0, 0.0, 0.0, 0.0))
    )
    np.testing.assert_array_equal(Q_ahrs[-1], [1.0, 0.0, 0.0, 0.0])
    # a noisy static IMU converges in both modes
    rng = np.random.default_rng(5)
    gyr_noisy = rng.normal(scale=1e-3, size=(n, 3))
    for mode in ("exact", "ahrs"):
        c = MahonyConfig(kp=2.0, ki=0.0, mode=mode, q0_wxyz=(1.0, 0.0, 0.0, 0.0))
        up = matrix_from_quat(mahony_batch(gyr_noisy, acc, dt, config=c)[-1])[2, :]
        assert math.degrees(math.acos(min(1.0, float(up @ up_body)))) < 0.1


def test_exact_mode_integrates_constant_rate_exactly() -> None:
    dt = 0.02
    omega = np.array([2.0, -3.0, 4.0])  # fast: |ω| dt ≈ 0.11 rad per step
    q0 = quat_from_euler_zyx(0.1, 0.2, 0.3)
    q_true, gyr, acc, _ = simulate(500, dt, omega, np.zeros(3), q0, seed=3, gyro_noise=0.0)
    start = tuple(float(v) for v in q0)
    exact = mahony_batch(gyr, acc, dt, config=MahonyConfig(kp=0.0, ki=0.0, q0_wxyz=start))  # type: ignore[arg-type]
    euler = mahony_batch(
        gyr,
        acc,
        dt,
        config=MahonyConfig(kp=0.0, ki=0.0, q0_wxyz=start, mode="ahrs"),  # type: ignore[arg-type]
    )
    assert float(np.max(rotation_angle_between(exact, q_true))) < 1e-11
    # explicit Euler + normalisation loses (|ω| dt)³/12 per step
    assert float(np.max(rotation_angle_between(euler, q_true))) > 1e-3


def test_exact_mode_skips_non_finite_samples() -> None:
    dt = 0.01
    q_true, gyr, acc, mag = simulate(
        2000, dt, np.array([0.0, 0.0, 0.2]), np.zeros(3), quat_from_euler_zyx(0.0, 0.1, 0.1), seed=8
    )
    acc[500:600] = np.nan
    mag[700:800] = np.inf
    gyr[900] = np.nan
    cfg = MahonyConfig(kp=1.0, ki=0.05)
    run = mahony_run(gyr, acc, dt, mag=mag, config=cfg)
    assert np.all(np.isfinite(run.q_wxyz)) and np.all(np.isfinite(run.bias_rad_s))
    np.testing.assert_array_equal(run.q_wxyz[900], run.q_wxyz[899])
    assert float(np.degrees(rotation_angle_between(run.q_wxyz[-1], q_true[-1]))) < 1.0
    with pytest.raises(GeometryError, match=r"gyro_rad_s: expected finite values in mode 'ahrs'"):
        mahony_run(gyr, acc, dt, mag=mag, config=MahonyConfig(mode="ahrs"))


def test_stamps_and_per_sample_intervals() -> None:
    gyr, acc, _ = random_imu(300, seed=15)
    cfg = MahonyConfig(kp=0.5, ki=0.1)
    stamps = np.arange(300, dtype=np.int64) * 10_000_000 + 1_700_000_000_000_000_000
    a = mahony_batch(gyr, acc, 0.01, config=cfg)
    b = mahony_batch(gyr, acc, config=cfg, stamp_ns=stamps)
    c = mahony_batch(gyr, acc, np.full(300, 0.01), config=cfg)
    np.testing.assert_allclose(b, a, atol=1e-12)
    np.testing.assert_array_equal(c, a)
    # a repeated stamp is a zero interval: the state is held
    stamps[150] = stamps[149]
    d = mahony_batch(gyr, acc, config=cfg, stamp_ns=stamps)
    np.testing.assert_array_equal(d[150], d[149])


def test_errors() -> None:
    gyr, acc, _ = random_imu(10, seed=16)
    with pytest.raises(
        ConfigError, match=r"MahonyConfig.kp: expected a finite number >= 0, got -1"
    ):
        MahonyConfig(kp=-1.0)
    with pytest.raises(ConfigError, match=r"MahonyConfig.mode: expected 'exact' or 'ahrs'"):
        MahonyConfig(mode="euler")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"MahonyConfig.dt_s: expected a positive period"):
        MahonyConfig(dt_s=0.0)
    with pytest.raises(ConfigError, match=r"q0_wxyz: expected 4 finite numbers"):
        MahonyConfig(q0_wxyz=(0.0, 0.0, 0.0, 0.0))
    with pytest.raises(GeometryError, match=r"accel_m_s2: expected 10 rows like gyro_rad_s, got 9"):
        mahony_batch(gyr, acc[:9], 0.01)
    with pytest.raises(GeometryError, match=r"gyro_rad_s: expected shape \(N, 3\), got \(10, 2\)"):
        mahony_batch(gyr[:, :2], acc, 0.01)
    with pytest.raises(GeometryError, match=r"dt_s: expected a sample period.*got none"):
        mahony_batch(gyr, acc)
    with pytest.raises(GeometryError, match=r"dt_s, stamp_ns: expected at most one"):
        mahony_batch(gyr, acc, 0.01, stamp_ns=np.arange(10))
    with pytest.raises(GeometryError, match=r"stamp_ns: expected non-decreasing stamps"):
        mahony_batch(gyr, acc, stamp_ns=np.arange(10)[::-1].copy())
    with pytest.raises(GeometryError, match=r"stamp_ns: expected \(10,\) integer nanoseconds"):
        mahony_batch(gyr, acc, stamp_ns=np.arange(10) * 0.01)
    with pytest.raises(GeometryError, match=r"accel_m_s2: expected a first accelerometer sample"):
        mahony_initial_state(MahonyConfig())
    with pytest.raises(GeometryError, match=r"non-parallel"):
        attitude_from_accel_mag([0.0, 0.0, 9.81], [0.0, 0.0, -40.0])
    with pytest.raises(GeometryError, match=r"dt_s: expected a non-negative interval"):
        mahony_update(MahonyState(np.array([1.0, 0.0, 0.0, 0.0])), gyr[0], acc[0])
