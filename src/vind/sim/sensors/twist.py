"""Simulated velocity sensors: wheel odometry (``Twist2D``) and a generic ``Twist3D`` sensor.

Both measure the velocity of the sensor frame's origin (mounted at ``T_body_sensor = (R_bs,
r)``) in the sensor frame, at the true time of validity t::

    v_s = R_bsᵀ (R_wbᵀ v_w + ω_b × r),   ω_s = R_bsᵀ ω_b
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vind.errors import ConfigError
from vind.msg import KIND_SPECS, MessageKind, SensorMessage
from vind.sim._messages import build_messages
from vind.sim.sensors.base import IDENTITY, FloatArray, Mounting, Samples, SensorBase, _vec, frozen
from vind.sim.trajectory import Trajectory

__all__ = [
    "OdometrySamples",
    "TwistSamples",
    "TwistSensor",
    "WheelOdometry",
    "pioneer_odometry",
]


def _ideal_twist(
    trajectory: Trajectory, mounting: Mounting, t_s: FloatArray
) -> tuple[FloatArray, FloatArray]:
    st = trajectory.evaluate(t_s)
    R_bs = mounting.R
    v_b = st.velocity_body_m_s + np.cross(st.omega_rad_s, mounting.t)
    return v_b @ R_bs, st.omega_rad_s @ R_bs


@dataclass(frozen=True, eq=False)
class TwistSamples(Samples):
    """Array form of a ``Twist3D`` sensor (published samples only).

    Attributes:
        linear_m_s: measured velocity, sensor frame [m/s], (N, 3).
        angular_rad_s: measured angular velocity, sensor frame [rad/s], (N, 3).
    """

    linear_m_s: FloatArray
    angular_rad_s: FloatArray


@dataclass(frozen=True, kw_only=True)
class TwistSensor(SensorBase):
    """A generic ``Twist3D`` sensor (e.g. visual odometry, a DVL), for calibration tests.

    Attributes:
        linear_sigma_m_s: white noise σ per axis [m/s] (3,).
        angular_sigma_rad_s: white noise σ per axis [rad/s] (3,).
        mask: components published (bit i = component i of vx, vy, vz, roll/pitch/yaw rate);
            the others are NaN.
    """

    KINDS = (MessageKind.TWIST3D,)

    linear_sigma_m_s: tuple[float, float, float] = (0.01, 0.01, 0.01)
    angular_sigma_rad_s: tuple[float, float, float] = (0.005, 0.005, 0.005)
    mask: int = 0b111111

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ("linear_sigma_m_s", "angular_sigma_rad_s"):
            v = _vec(f"{self.name}.{key}", getattr(self, key), 3)
            if min(v) < 0.0:
                raise ConfigError(f"{self.name}.{key}: expected σ ≥ 0, got {v}")
            object.__setattr__(self, key, v)
        if not 0 < self.mask <= KIND_SPECS[MessageKind.TWIST3D].full_mask:
            raise ConfigError(f"{self.name}.mask: expected a bitfield in 1..63, got {self.mask}")

    def sample(
        self, trajectory: Trajectory, t0_s: float, t1_s: float, rng: np.random.Generator
    ) -> TwistSamples:
        stamps = self.grid_ns(t0_s, t1_s)
        n = stamps.shape[0]
        t = self.validity_times_s(stamps, rng)
        v, w = _ideal_twist(trajectory, self.mounting, t)
        noise = rng.normal(size=(2, n, 3))
        v = v + noise[0] * np.asarray(self.linear_sigma_m_s)
        w = w + noise[1] * np.asarray(self.angular_sigma_rad_s)
        keep = self.kept(stamps, rng)
        return TwistSamples(frozen(stamps[keep]), frozen(t[keep]), frozen(v[keep]), frozen(w[keep]))

    def messages(self, samples: TwistSamples) -> list[SensorMessage]:
        values = np.hstack([samples.linear_m_s, samples.angular_rad_s])
        used = np.array([(self.mask >> i) & 1 == 1 for i in range(6)])
        values[:, ~used] = np.nan
        var = np.concatenate([self.linear_sigma_m_s, self.angular_sigma_rad_s]) ** 2
        return build_messages(
            MessageKind.TWIST3D,
            samples.stamps_ns,
            values,
            np.diag(np.where(used, var, 0.0)),
            mask=self.mask,
            frame_id=self.name,
            source_id=self.name,
            clock=self.clock,
        )

    def generate(
        self, trajectory: Trajectory, t0_s: float, t1_s: float, rng: np.random.Generator
    ) -> list[SensorMessage]:
        return self.messages(self.sample(trajectory, t0_s, t1_s, rng))

    def _parameters(self) -> dict[str, FloatArray]:
        return {
            "linear_sigma_m_s": np.array(self.linear_sigma_m_s),
            "angular_sigma_rad_s": np.array(self.angular_sigma_rad_s),
        }


@dataclass(frozen=True, eq=False)
class OdometrySamples(Samples):
    """Array form of wheel odometry (published samples only).

    Attributes:
        vx_m_s: measured forward speed (sensor x) [m/s], (N,).
        yaw_rate_rad_s: measured yaw rate (about sensor z) [rad/s], (N,).
    """

    vx_m_s: FloatArray
    yaw_rate_rad_s: FloatArray


@dataclass(frozen=True, kw_only=True)
class WheelOdometry(SensorBase):
    """Differential-drive wheel odometry: ``Twist2D`` with vx and yaw rate (vy NaN, masked).

    ``vx = (1 + vx_scale_error) v_sx + n``, ``ω = (1 + yaw_rate_scale_error) ω_sz + n``: scale
    errors model wrong wheel radii and track width.

    Attributes:
        vx_sigma_m_s, yaw_rate_sigma_rad_s: white noise σ.
        vx_scale_error, yaw_rate_scale_error: relative scale errors.
    """

    KINDS = (MessageKind.TWIST2D,)

    vx_sigma_m_s: float = 0.01
    yaw_rate_sigma_rad_s: float = 0.01
    vx_scale_error: float = 0.0
    yaw_rate_scale_error: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ("vx_sigma_m_s", "yaw_rate_sigma_rad_s"):
            if not getattr(self, key) >= 0.0:
                raise ConfigError(f"{self.name}.{key}: expected σ ≥ 0, got {getattr(self, key)}")

    def sample(
        self, trajectory: Trajectory, t0_s: float, t1_s: float, rng: np.random.Generator
    ) -> OdometrySamples:
        stamps = self.grid_ns(t0_s, t1_s)
        n = stamps.shape[0]
        t = self.validity_times_s(stamps, rng)
        v, w = _ideal_twist(trajectory, self.mounting, t)
        noise = rng.normal(size=(2, n))
        vx = (1.0 + self.vx_scale_error) * v[:, 0] + self.vx_sigma_m_s * noise[0]
        wz = (1.0 + self.yaw_rate_scale_error) * w[:, 2] + self.yaw_rate_sigma_rad_s * noise[1]
        keep = self.kept(stamps, rng)
        return OdometrySamples(
            frozen(stamps[keep]), frozen(t[keep]), frozen(vx[keep]), frozen(wz[keep])
        )

    def messages(self, samples: OdometrySamples) -> list[SensorMessage]:
        n = len(samples)
        return build_messages(
            MessageKind.TWIST2D,
            samples.stamps_ns,
            np.column_stack([samples.vx_m_s, np.full(n, np.nan), samples.yaw_rate_rad_s]),
            np.diag([self.vx_sigma_m_s**2, 0.0, self.yaw_rate_sigma_rad_s**2]),
            mask=0b101,
            frame_id=self.name,
            source_id=self.name,
            clock=self.clock,
        )

    def generate(
        self, trajectory: Trajectory, t0_s: float, t1_s: float, rng: np.random.Generator
    ) -> list[SensorMessage]:
        return self.messages(self.sample(trajectory, t0_s, t1_s, rng))

    def _parameters(self) -> dict[str, FloatArray]:
        return {
            "vx_scale_error": np.array(self.vx_scale_error),
            "yaw_rate_scale_error": np.array(self.yaw_rate_scale_error),
            "vx_sigma_m_s": np.array(self.vx_sigma_m_s),
            "yaw_rate_sigma_rad_s": np.array(self.yaw_rate_sigma_rad_s),
        }


def pioneer_odometry(
    name: str = "odom",
    *,
    rate_hz: float = 10.0,
    delay_s: float = 0.0,
    mounting: Mounting = IDENTITY,
) -> WheelOdometry:
    """Pioneer 3-DX-like wheel odometry: 10 Hz (its SIP cycle), σ = 0.01 m/s and 0.01 rad/s,
    scale errors +2 % on vx and −3 % on yaw rate."""
    return WheelOdometry(
        name=name,
        rate_hz=rate_hz,
        delay_s=delay_s,
        mounting=mounting,
        vx_sigma_m_s=0.01,
        yaw_rate_sigma_rad_s=0.01,
        vx_scale_error=0.02,
        yaw_rate_scale_error=-0.03,
    )
