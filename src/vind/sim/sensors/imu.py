"""Simulated strapdown IMUs: gyroscope (``Twist3D``, angular) and accelerometer (``Accel3D``,
linear = specific force), with white noise, constant biases and bias random walks.

Model, in the sensor frame s mounted at ``T_body_sensor = (R_bs, r)``, at the true time of
validity t of each sample::

    ω_s = R_bsᵀ ω_b                                          + b_g(t) + n_g
    f_s = R_bsᵀ [R_wbᵀ (a_w − g_w) + α_b × r + ω_b × (ω_b × r)] + b_a(t) + n_a

with ``g_w = (0, 0, −9.80665)`` m/s², white noise ``n ~ N(0, σ²)``, ``σ = N·√rate_hz`` from
the noise density N, and biases ``b(t) = b₀ + random walk`` of density ``σ_b``
(``σ_b·√dt`` per step; the walk starts at ``b₀`` on the first sample of the window).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from vind.errors import ConfigError
from vind.msg import MessageKind, SensorMessage
from vind.sim._messages import build_messages, interleave
from vind.sim.sensors.base import (
    IDENTITY,
    FloatArray,
    IntArray,
    Mounting,
    Samples,
    SensorBase,
    _vec,
    frozen,
)
from vind.sim.trajectory import GRAVITY_M_S2, Trajectory

__all__ = [
    "DEG",
    "MICRO_G",
    "ImuSamples",
    "ImuSensor",
    "PlanarImuSamples",
    "arduimu_v3",
    "xsens_mti30",
]

#: One degree [rad].
DEG = np.pi / 180.0
#: One micro-g [m/s²].
MICRO_G = 1e-6 * GRAVITY_M_S2


@dataclass(frozen=True, eq=False)
class PlanarImuSamples:
    """The planar view of an IMU for the planar IMU-driven filter (sensor frame, z up).

    Attributes:
        stamps_ns: (N,) stamps [ns].
        ax_m_s2, ay_m_s2: specific force along sensor x and y [m/s²], (N,).
        omega_z_rad_s: rate about sensor z [rad/s], (N,).
    """

    stamps_ns: IntArray
    ax_m_s2: FloatArray
    ay_m_s2: FloatArray
    omega_z_rad_s: FloatArray


@dataclass(frozen=True, eq=False)
class ImuSamples(Samples):
    """Array form of an IMU's output (published samples only).

    Attributes:
        gyro_rad_s: measured angular rate, sensor frame [rad/s], (N, 3).
        accel_m_s2: measured specific force, sensor frame [m/s²], (N, 3).
        gyro_bias_rad_s: the true gyro bias at each sample [rad/s], (N, 3).
        accel_bias_m_s2: the true accelerometer bias at each sample [m/s²], (N, 3).
    """

    gyro_rad_s: FloatArray
    accel_m_s2: FloatArray
    gyro_bias_rad_s: FloatArray
    accel_bias_m_s2: FloatArray

    def planar(self) -> PlanarImuSamples:
        """``(ax, ay, ω_z)`` in the sensor frame (meaningful for a level-mounted IMU)."""
        return PlanarImuSamples(
            self.stamps_ns,
            self.accel_m_s2[:, 0],
            self.accel_m_s2[:, 1],
            self.gyro_rad_s[:, 2],
        )


_ANGULAR = 0b111000
_LINEAR = 0b000111


@dataclass(frozen=True, kw_only=True)
class ImuSensor(SensorBase):
    """A 3-axis gyroscope and accelerometer sampled together (see the module docstring).

    Publishes, per sample and with the same stamp, a ``Twist3D`` (angular = rate, mask angular
    only, linear NaN) then an ``Accel3D`` (linear = specific force, mask linear only, angular
    NaN), both in the sensor frame (``frame_id`` = the sensor name).

    Attributes:
        gyro_noise_density: [rad/s/√Hz].
        accel_noise_density: [m/s²/√Hz].
        gyro_bias_rad_s: constant part of the gyro bias b₀ (3,).
        accel_bias_m_s2: constant part of the accelerometer bias b₀ (3,).
        gyro_bias_walk: gyro bias random walk density [rad/s²/√Hz] (= rad/s per √s).
        accel_bias_walk: accelerometer bias random walk density [m/s³/√Hz].
    """

    KINDS = (MessageKind.TWIST3D, MessageKind.ACCEL3D)

    gyro_noise_density: float = 0.0
    accel_noise_density: float = 0.0
    gyro_bias_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_bias_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_bias_walk: float = 0.0
    accel_bias_walk: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ("gyro_bias_rad_s", "accel_bias_m_s2"):
            object.__setattr__(self, key, _vec(f"{self.name}.{key}", getattr(self, key), 3))
        for key in (
            "gyro_noise_density",
            "accel_noise_density",
            "gyro_bias_walk",
            "accel_bias_walk",
        ):
            if not getattr(self, key) >= 0.0:
                raise ConfigError(f"{self.name}.{key}: expected ≥ 0, got {getattr(self, key)}")

    @property
    def gyro_sigma_rad_s(self) -> float:
        """Per-sample gyro noise σ = density·√rate [rad/s]."""
        return self.gyro_noise_density * float(np.sqrt(self.rate_hz))

    @property
    def accel_sigma_m_s2(self) -> float:
        """Per-sample accelerometer noise σ = density·√rate [m/s²]."""
        return self.accel_noise_density * float(np.sqrt(self.rate_hz))

    def ideal(self, trajectory: Trajectory, t_s: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Noise- and bias-free (gyro [rad/s], specific force [m/s²]) in the sensor frame at
        reference times ``t_s``, each (N, 3)."""
        st = trajectory.evaluate(t_s)
        r = self.mounting.t
        R_bs = self.mounting.R
        w, al = st.omega_rad_s, st.alpha_rad_s2
        f_b = st.specific_force_m_s2 + np.cross(al, r) + np.cross(w, np.cross(w, r))
        # row-wise R_bsᵀ x  ==  x @ R_bs
        return w @ R_bs, f_b @ R_bs

    def sample(
        self, trajectory: Trajectory, t0_s: float, t1_s: float, rng: np.random.Generator
    ) -> ImuSamples:
        stamps = self.grid_ns(t0_s, t1_s)
        n = stamps.shape[0]
        t = self.validity_times_s(stamps, rng)
        gyro, accel = self.ideal(trajectory, t)
        dt = 1.0 / self.rate_hz
        walk = rng.normal(size=(2, n, 3))
        walk[:, :1] = 0.0
        b_g = np.asarray(self.gyro_bias_rad_s) + np.cumsum(
            self.gyro_bias_walk * np.sqrt(dt) * walk[0], axis=0
        )
        b_a = np.asarray(self.accel_bias_m_s2) + np.cumsum(
            self.accel_bias_walk * np.sqrt(dt) * walk[1], axis=0
        )
        noise = rng.normal(size=(2, n, 3))
        gyro = gyro + b_g + self.gyro_sigma_rad_s * noise[0]
        accel = accel + b_a + self.accel_sigma_m_s2 * noise[1]
        keep = self.kept(stamps, rng)
        return ImuSamples(
            frozen(stamps[keep]),
            frozen(t[keep]),
            frozen(gyro[keep]),
            frozen(accel[keep]),
            frozen(b_g[keep]),
            frozen(b_a[keep]),
        )

    def messages(self, samples: ImuSamples) -> list[SensorMessage]:
        n = len(samples)
        nan = np.full((n, 3), np.nan)
        cov_g = np.zeros((6, 6))
        cov_g[3:, 3:] = np.eye(3) * self.gyro_sigma_rad_s**2
        cov_a = np.zeros((6, 6))
        cov_a[:3, :3] = np.eye(3) * self.accel_sigma_m_s2**2
        gyro = build_messages(
            MessageKind.TWIST3D,
            samples.stamps_ns,
            np.hstack([nan, samples.gyro_rad_s]),
            cov_g,
            mask=_ANGULAR,
            seq_start=0,
            seq_step=2,
            frame_id=self.name,
            source_id=self.name,
            clock=self.clock,
        )
        accel = build_messages(
            MessageKind.ACCEL3D,
            samples.stamps_ns,
            np.hstack([samples.accel_m_s2, nan]),
            cov_a,
            mask=_LINEAR,
            seq_start=1,
            seq_step=2,
            frame_id=self.name,
            source_id=self.name,
            clock=self.clock,
        )
        return interleave(gyro, accel)

    def planar_messages(self, samples: ImuSamples) -> list[SensorMessage]:
        """The planar view as messages: per sample a ``Twist2D`` (yaw_rate only) then an
        ``Accel2D`` (ax, ay only), sensor frame."""
        p = samples.planar()
        n = len(samples)
        nan = np.full(n, np.nan)
        cov_w = np.diag([0.0, 0.0, self.gyro_sigma_rad_s**2])
        cov_a = np.diag([self.accel_sigma_m_s2**2, self.accel_sigma_m_s2**2, 0.0])
        w = build_messages(
            MessageKind.TWIST2D,
            p.stamps_ns,
            np.stack([nan, nan, p.omega_z_rad_s], axis=-1),
            cov_w,
            mask=0b100,
            frame_id=self.name,
            source_id=self.name,
            clock=self.clock,
            seq_step=2,
        )
        a = build_messages(
            MessageKind.ACCEL2D,
            p.stamps_ns,
            np.stack([p.ax_m_s2, p.ay_m_s2, nan], axis=-1),
            cov_a,
            mask=0b011,
            frame_id=self.name,
            source_id=self.name,
            clock=self.clock,
            seq_start=1,
            seq_step=2,
        )
        return interleave(w, a)

    def generate(
        self, trajectory: Trajectory, t0_s: float, t1_s: float, rng: np.random.Generator
    ) -> list[SensorMessage]:
        return self.messages(self.sample(trajectory, t0_s, t1_s, rng))

    def _parameters(self) -> dict[str, FloatArray]:
        return {
            "gyro_bias_rad_s": np.array(self.gyro_bias_rad_s),
            "accel_bias_m_s2": np.array(self.accel_bias_m_s2),
            "gyro_noise_density": np.array(self.gyro_noise_density),
            "accel_noise_density": np.array(self.accel_noise_density),
            "gyro_bias_walk": np.array(self.gyro_bias_walk),
            "accel_bias_walk": np.array(self.accel_bias_walk),
        }


def xsens_mti30(
    name: str = "xsens",
    *,
    rate_hz: float = 100.0,
    delay_s: float = 0.0,
    mounting: Mounting = IDENTITY,
) -> ImuSensor:
    """An Xsens MTi-30-like industrial MEMS AHRS (figures in docs/simulation.md).

    Gyro 0.01 °/s/√Hz, bias b₀ = (0.05, −0.03, 0.04) °/s, walk 5e-6 rad/s/√s (≈ 10 °/h
    instability over 100 s); accelerometer 60 µg/√Hz, b₀ = (0.010, −0.008, 0.012) m/s²,
    walk 4e-5 m/s²/√s (≈ 40 µg over 100 s). 100 Hz by default (the MTi outputs up to 2 kHz).
    """
    return ImuSensor(
        name=name,
        rate_hz=rate_hz,
        delay_s=delay_s,
        mounting=mounting,
        gyro_noise_density=0.01 * DEG,
        accel_noise_density=60.0 * MICRO_G,
        gyro_bias_rad_s=(0.05 * DEG, -0.03 * DEG, 0.04 * DEG),
        accel_bias_m_s2=(0.010, -0.008, 0.012),
        gyro_bias_walk=5e-6,
        accel_bias_walk=4e-5,
    )


def arduimu_v3(
    name: str = "arduimu",
    *,
    rate_hz: float = 100.0,
    delay_s: float = 0.0,
    mounting: Mounting = IDENTITY,
) -> ImuSensor:
    """An ArduIMU v3-like hobby board (InvenSense MPU-6000; figures in docs/simulation.md).

    Gyro 0.05 °/s/√Hz, bias b₀ = (0.5, −0.4, 0.3) °/s, walk 5e-5 rad/s/√s; accelerometer
    400 µg/√Hz, b₀ = (0.05, −0.04, 0.06) m/s², walk 4e-4 m/s²/√s. 100 Hz.
    """
    return ImuSensor(
        name=name,
        rate_hz=rate_hz,
        delay_s=delay_s,
        mounting=mounting,
        gyro_noise_density=0.05 * DEG,
        accel_noise_density=400.0 * MICRO_G,
        gyro_bias_rad_s=(0.5 * DEG, -0.4 * DEG, 0.3 * DEG),
        accel_bias_m_s2=(0.05, -0.04, 0.06),
        gyro_bias_walk=5e-5,
        accel_bias_walk=4e-4,
    )
