"""Simulated recordings with known extrinsics, delays and biases, for the calibration tests.

The truth is a smooth analytic trajectory (sums of sinusoids for the position and for the
rotation vector). Sensor quantities are derived from it independently of the calibration's own
models: angular rates and accelerations by high-order central differences of the exact pose,
so that a sign error in a model cannot hide behind the same error in the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from vind.calibration import SensorSeries
from vind.geometry import matrix_from_euler_zyx, quat_from_matrix, so3_exp, so3_log

FloatArray = NDArray[np.float64]
G = 9.80665


@dataclass(frozen=True)
class Motion:
    """``p(t) = Σ A sin(2π f t + φ)`` per axis and rotation ``exp(Σ B sin(2π g t + ψ))``."""

    pos_amp: FloatArray
    pos_freq: FloatArray
    pos_phase: FloatArray
    rot_amp: FloatArray
    rot_freq: FloatArray
    rot_phase: FloatArray

    @staticmethod
    def random(rng: np.random.Generator, n_terms: int = 3, rot_scale: float = 0.5) -> Motion:
        return Motion(
            rng.uniform(0.2, 0.6, (n_terms, 3)),
            rng.uniform(0.1, 0.6, (n_terms, 3)),
            rng.uniform(0, 2 * np.pi, (n_terms, 3)),
            rng.uniform(0.4, 1.0, (n_terms, 3)) * rot_scale,
            rng.uniform(0.15, 0.7, (n_terms, 3)),
            rng.uniform(0, 2 * np.pi, (n_terms, 3)),
        )

    def position(self, t: FloatArray) -> FloatArray:
        arg = 2 * np.pi * self.pos_freq[None] * t[:, None, None] + self.pos_phase[None]
        p: FloatArray = np.sum(self.pos_amp[None] * np.sin(arg), axis=1)
        return p

    def rotation(self, t: FloatArray) -> FloatArray:
        arg = 2 * np.pi * self.rot_freq[None] * t[:, None, None] + self.rot_phase[None]
        phi = np.sum(self.rot_amp[None] * np.sin(arg), axis=1)
        return so3_exp(phi)

    # --- derived by central differences (independent of the calibration's models) -------

    def sensor_position(self, t: FloatArray, t_bs: FloatArray) -> FloatArray:
        p: FloatArray = self.position(t) + np.einsum("nij,j->ni", self.rotation(t), t_bs)
        return p

    def angular_velocity(self, t: FloatArray, h: float = 1e-4) -> FloatArray:
        """Body-frame ω by a 4th-order central difference of log(R(t)ᵀ R(t + δ))."""
        R0 = np.swapaxes(self.rotation(t), 1, 2)
        d = [so3_log(R0 @ self.rotation(t + s * h), atol=None) for s in (-2, -1, 1, 2)]
        return (d[0] - 8 * d[1] + 8 * d[2] - d[3]) / (12 * h)

    def sensor_acceleration(self, t: FloatArray, t_bs: FloatArray, h: float = 1e-3) -> FloatArray:
        """World acceleration of a point fixed in the body (5-point second difference)."""
        p = [self.sensor_position(t + s * h, t_bs) for s in (-2, -1, 0, 1, 2)]
        return (-p[0] + 16 * p[1] - 30 * p[2] + 16 * p[3] - p[4]) / (12 * h * h)

    def sensor_velocity(self, t: FloatArray, t_bs: FloatArray, h: float = 1e-4) -> FloatArray:
        p = [self.sensor_position(t + s * h, t_bs) for s in (-2, -1, 1, 2)]
        return (p[0] - 8 * p[1] + 8 * p[2] - p[3]) / (12 * h)


@dataclass(frozen=True)
class TrueSensor:
    """Truth of one simulated sensor."""

    translation: FloatArray
    R: FloatArray
    time_offset_s: float
    bias: FloatArray = field(default_factory=lambda: np.zeros(0))

    @property
    def rotation_wxyz(self) -> FloatArray:
        return quat_from_matrix(self.R)


def extrinsic(
    ypr_deg: tuple[float, float, float], t: tuple[float, float, float]
) -> tuple[FloatArray, FloatArray]:
    y, p, r = np.radians(ypr_deg)
    return matrix_from_euler_zyx(y, p, r), np.array(t, dtype=np.float64)


def stamps(rate_hz: float, t0: float, t1: float, rng: np.random.Generator) -> NDArray[np.int64]:
    """Sensor-clock stamps (ns) at a rate with a little jitter (±2 % of a period)."""
    n = int((t1 - t0) * rate_hz)
    t = t0 + np.arange(n) / rate_hz + rng.uniform(-0.02, 0.02, n) / rate_hz
    return np.round(t * 1e9).astype(np.int64)


def pose_series(
    motion: Motion,
    truth: TrueSensor,
    st: NDArray[np.int64],
    sp: float,
    sr: float,
    rng: np.random.Generator,
) -> SensorSeries:
    t = (st * 1e-9 + truth.time_offset_s).astype(np.float64)
    p = motion.sensor_position(t, truth.translation) + rng.normal(0, sp, (t.size, 3))
    R = motion.rotation(t) @ truth.R @ so3_exp(rng.normal(0, sr, (t.size, 3)))
    q = quat_from_matrix(R)
    cov = np.diag([sp**2] * 3 + [sr**2] * 3)
    return SensorSeries.build(st, np.concatenate([p, q], axis=1), cov)


def gyro_series(
    motion: Motion, truth: TrueSensor, st: NDArray[np.int64], s: float, rng: np.random.Generator
) -> SensorSeries:
    t = (st * 1e-9 + truth.time_offset_s).astype(np.float64)
    w = motion.angular_velocity(t) @ truth.R + truth.bias + rng.normal(0, s, (t.size, 3))
    return SensorSeries.build(st, w, np.eye(3) * s**2)


def accel_series(
    motion: Motion, truth: TrueSensor, st: NDArray[np.int64], s: float, rng: np.random.Generator
) -> SensorSeries:
    t = (st * 1e-9 + truth.time_offset_s).astype(np.float64)
    a = motion.sensor_acceleration(t, truth.translation)
    Rws = motion.rotation(t) @ truth.R
    f = np.einsum("nji,nj->ni", Rws, a - np.array([0.0, 0.0, -G]))
    f = f + truth.bias + rng.normal(0, s, (t.size, 3))
    return SensorSeries.build(st, f, np.eye(3) * s**2)


def twist_series(
    motion: Motion,
    truth: TrueSensor,
    st: NDArray[np.int64],
    sv: float,
    sw: float,
    rng: np.random.Generator,
) -> SensorSeries:
    t = (st * 1e-9 + truth.time_offset_s).astype(np.float64)
    v = motion.sensor_velocity(t, truth.translation)
    Rws = motion.rotation(t) @ truth.R
    vs = np.einsum("nji,nj->ni", Rws, v) + rng.normal(0, sv, (t.size, 3))
    ws = motion.angular_velocity(t) @ truth.R + rng.normal(0, sw, (t.size, 3))
    cov = np.diag([sv**2] * 3 + [sw**2] * 3)
    return SensorSeries.build(st, np.concatenate([vs, ws], axis=1), cov)


@dataclass(frozen=True)
class Recording:
    series: dict[str, SensorSeries]
    truth: dict[str, TrueSensor]


def imu_two_pose(
    duration_s: float = 30.0,
    seed: int = 1,
    mocap_offset_s: float = 0.025,
    vio_offset_s: float = -0.040,
    imu_rate_hz: float = 200.0,
    pose_rate_hz: float = 100.0,
) -> Recording:
    """A 200 Hz IMU (the body frame) and two 100 Hz pose sensors with lever arms of tens of
    centimetres, rotations and delays of tens of milliseconds; IMU biases."""
    rng = np.random.default_rng(seed)
    motion = Motion.random(rng)
    imu = TrueSensor(np.zeros(3), np.eye(3), 0.0)
    gyro = TrueSensor(imu.translation, imu.R, 0.0, np.array([0.01, -0.02, 0.015]))
    accel = TrueSensor(imu.translation, imu.R, 0.0, np.array([0.08, -0.05, 0.12]))
    Rm, tm = extrinsic((20.0, -10.0, 5.0), (0.12, -0.25, 0.08))
    Rv, tv = extrinsic((95.0, 3.0, -170.0), (-0.20, 0.10, 0.30))
    mocap = TrueSensor(tm, Rm, mocap_offset_s)
    vio = TrueSensor(tv, Rv, vio_offset_s)
    st_imu = stamps(imu_rate_hz, 0.5, 0.5 + duration_s, rng)
    series = {
        "imu_gyro": gyro_series(motion, gyro, st_imu, 2.4e-3, rng),
        "imu_accel": accel_series(motion, accel, st_imu, 2.8e-2, rng),
        "mocap": pose_series(
            motion,
            mocap,
            stamps(pose_rate_hz, 0.5, 0.5 + duration_s, rng),
            1e-3,
            np.radians(0.1),
            rng,
        ),
        "vio": pose_series(
            motion,
            vio,
            stamps(pose_rate_hz, 0.5, 0.5 + duration_s, rng),
            2e-3,
            np.radians(0.2),
            rng,
        ),
    }
    return Recording(series, {"imu_gyro": gyro, "imu_accel": accel, "mocap": mocap, "vio": vio})


def pose_and(
    kind: str, duration_s: float = 20.0, seed: int = 3, offset_s: float = 0.03
) -> Recording:
    """A 100 Hz mocap (the body frame) and one twist or accelerometer sensor."""
    rng = np.random.default_rng(seed)
    motion = Motion.random(rng)
    ref = TrueSensor(np.zeros(3), np.eye(3), 0.0)
    R, t = extrinsic((-30.0, 15.0, 160.0), (0.15, 0.22, -0.12))
    st_ref = stamps(100.0, 0.5, 0.5 + duration_s, rng)
    st = stamps(200.0 if kind == "accel" else 50.0, 0.5, 0.5 + duration_s, rng)
    mocap = pose_series(motion, ref, st_ref, 1e-3, np.radians(0.1), rng)
    if kind == "accel":
        truth = TrueSensor(t, R, offset_s, np.array([0.1, -0.07, 0.05]))
        other = accel_series(motion, truth, st, 2.8e-2, rng)
    else:
        truth = TrueSensor(t, R, offset_s)
        other = twist_series(motion, truth, st, 0.01, 0.005, rng)
    return Recording({"mocap": mocap, kind: other}, {"mocap": ref, kind: truth})
