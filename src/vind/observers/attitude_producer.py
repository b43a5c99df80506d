"""Attitude producers: an IMU's gyro and accelerometer messages into orientation messages.

A sensor with ``producer: mahony`` or ``producer: attitude`` (the design's Figure 2: an
observer giving the filter its orientation from the IMU) turns the raw IMU streams into
``Pose3D`` orientations (or, for a planar filter, ``Pose2D`` headings) that a filter fuses like
any orientation sensor. The observer is :func:`vind.observers.mahony_run` or
:func:`vind.observers.attitude_filter_run`, both causal: the attitude published at a stamp
depends only on the samples up to it, so the same function serves replay and live drivers whose
data are known ahead.

The covariance is the observer's own account of its error:

- roll and pitch: :func:`vind.observers.inclination_covariance`, the steady state of a
  complementary filter of gain k (Mahony: ``k_P``; the attitude filter: ``1 / τ_acc``) driven
  by the gyro's white noise and by the accelerometer's disturbance ``(|a| - g)²`` (a running
  mean over 1 s, so a robot that accelerates reports a worse inclination while it does);
- heading: gyro + accelerometer cannot observe it, so its variance grows from
  ``heading_sigma0_rad²`` with the gyro's noise (σ_g² t) and its unobserved bias about the
  vertical ((σ_b t)²); a filter with a better heading source weights it down accordingly.

The heading's zero is the IMU's heading at the first sample; ``initial_yaw_rad`` says what that
heading is in the filter's world frame.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vind.errors import ConfigError
from vind.geometry import FloatArray, euler_zyx_from_quat, quat_multiply
from vind.msg import MessageBatch, MessageKind
from vind.observers.attitude import (
    AttitudeFilterConfig,
    attitude_filter_run,
    inclination_covariance,
)
from vind.observers.mahony import MahonyConfig, mahony_run

__all__ = ["ATTITUDE_PRODUCERS", "AttitudeProducer", "attitude_messages"]

#: The producers that turn an IMU into orientations.
ATTITUDE_PRODUCERS = ("mahony", "attitude")

#: Time constant of the accelerometer-disturbance mean (s), as the attitude filter's default.
_TAU_ACC_VAR_S = 1.0


@dataclass(frozen=True)
class AttitudeProducer:
    """An attitude producer's settings (``producer_options`` of the sensor).

    Attributes:
        producer: ``mahony`` or ``attitude``.
        kp: Mahony's proportional gain (1/s).
        ki: Mahony's integral gain (1/s²).
        tau_acc_s: The attitude filter's accelerometer time constant (s); ``None``: its default.
        gyro_noise_density: The gyro's white noise (rad/s/√Hz), for the covariance.
        gyro_bias_sigma_rad_s: The uncertainty of the gyro's bias about the vertical (rad/s),
            for the heading's growing variance.
        heading_sigma0_rad: The heading's standard deviation at the first sample (rad).
        initial_yaw_rad: The heading at the first sample in the filter's world frame (rad).
        rate_hz: Publish at most this often (``None``: every IMU sample).
        gravity_m_s2: Local gravity (m/s²).
    """

    producer: str
    kp: float = 1.0
    ki: float = 0.3
    tau_acc_s: float | None = None
    gyro_noise_density: float = 1e-3
    gyro_bias_sigma_rad_s: float = 1e-3
    heading_sigma0_rad: float = 0.01
    initial_yaw_rad: float = 0.0
    rate_hz: float | None = None
    gravity_m_s2: float = 9.81

    def __post_init__(self) -> None:
        if self.producer not in ATTITUDE_PRODUCERS:
            raise ConfigError(
                f"producer: expected one of {', '.join(ATTITUDE_PRODUCERS)}, got {self.producer!r}"
            )

    @property
    def gain_1_s(self) -> float:
        """The inclination correction's gain k (1/s) the covariance is derived from."""
        if self.producer == "mahony":
            return max(self.kp, 1e-6)
        tau = self.tau_acc_s if self.tau_acc_s is not None else AttitudeFilterConfig().tau_acc_s
        return 1.0 / tau


def _imu_rows(
    gyro: MessageBatch, accel: MessageBatch
) -> tuple[NDArray[np.int64], FloatArray, FloatArray]:
    """Gyro stamps, rates and the accelerometer sample at (or last before) each of them."""
    if gyro.kind is not MessageKind.TWIST3D or accel.kind is not MessageKind.ACCEL3D:
        raise ConfigError(
            f"attitude producer: expected Twist3D gyro and Accel3D accelerometer streams, got "
            f"{gyro.kind.value} and {accel.kind.value}"
        )
    if len(gyro) == 0 or len(accel) == 0:
        raise ConfigError("attitude producer: expected gyro and accelerometer samples, got none")
    t = gyro.stamps_ns
    g = np.ascontiguousarray(gyro.values[:, 3:6])
    idx = np.searchsorted(accel.stamps_ns, t, side="right") - 1
    a = np.full((len(t), 3), np.nan)
    ok = idx >= 0
    a[ok] = accel.values[idx[ok], 0:3]
    return t, g, np.ascontiguousarray(a)


def _accel_disturbance(a: FloatArray, dt: float, gravity: float) -> FloatArray:
    """First-order low-pass of ``(|a| - g)²`` over ``_TAU_ACC_VAR_S`` (m²/s⁴), at the
    typical sample interval ``dt``."""
    x = (np.linalg.norm(a, axis=1) - gravity) ** 2
    x = np.where(np.isfinite(x), x, 0.0)
    k = 1.0 - math.exp(-dt / _TAU_ACC_VAR_S)
    # scipy.signal costs every vind replay half a second to import: only here, where used
    from scipy.signal import lfilter

    out: FloatArray = lfilter([k], [1.0, -(1.0 - k)], x, zi=[(1.0 - k) * x[0]])[0]
    return out


def attitude_messages(
    settings: AttitudeProducer,
    gyro: MessageBatch,
    accel: MessageBatch,
    kind: MessageKind,
    *,
    frame_id: str = "",
    source_id: str = "",
) -> MessageBatch:
    """The producer's orientations for an IMU's gyro (Twist3D) and accelerometer (Accel3D).

    Args:
        settings: The producer and its options.
        gyro: The IMU's gyro messages (angular part), stamp order.
        accel: The IMU's accelerometer messages (linear part), stamp order.
        kind: ``Pose3D`` (orientation; position NaN, masked out) or ``Pose2D`` (heading).
        frame_id: The messages' frame (the IMU's).
        source_id: The messages' source.

    Returns:
        One message per IMU sample (or per ``1 / rate_hz``), with the covariance above.

    Raises:
        ConfigError: Wrong stream kinds, no samples, or an output kind that is not a pose.
    """
    if kind not in (MessageKind.POSE3D, MessageKind.POSE2D):
        raise ConfigError(
            f"attitude producer: expected a Pose3D or Pose2D sensor, got {kind.value}"
        )
    t, g, a = _imu_rows(gyro, accel)
    dts = np.concatenate([[0.0], np.diff(t).astype(np.float64) * 1e-9])
    dt_mean = float(np.median(dts[1:])) if len(dts) > 1 else 0.01
    if settings.producer == "mahony":
        cfg = MahonyConfig(kp=settings.kp, ki=settings.ki)
        q = mahony_run(g, a, config=cfg, dt_s=dts).q_wxyz
        var_a = _accel_disturbance(a, dt_mean, settings.gravity_m_s2)
    else:
        acfg = AttitudeFilterConfig(gravity_m_s2=settings.gravity_m_s2)
        if settings.tau_acc_s is not None:
            acfg = dataclasses.replace(acfg, tau_acc_s=settings.tau_acc_s)
        traj = attitude_filter_run(g, a, config=acfg, dt_s=dts)
        q, var_a = traj.q_wxyz, traj.accel_disturbance_m2_s4
    if settings.initial_yaw_rad:
        h = 0.5 * settings.initial_yaw_rad
        q = quat_multiply(np.array([math.cos(h), 0.0, 0.0, math.sin(h)]), q)
    var_incl = inclination_covariance(
        settings.gain_1_s,
        settings.gyro_noise_density,
        var_a,
        max(dt_mean, 1e-6),
        settings.gravity_m_s2,
    )
    elapsed = (t - t[0]).astype(np.float64) * 1e-9
    var_head = (
        settings.heading_sigma0_rad**2
        + settings.gyro_noise_density**2 * elapsed
        + (settings.gyro_bias_sigma_rad_s * elapsed) ** 2
    )
    keep = np.ones(len(t), dtype=bool)
    if settings.rate_hz is not None:
        period_ns = round(1e9 / settings.rate_hz)
        slot = (t - t[0]) // period_ns
        keep = np.concatenate([[True], slot[1:] != slot[:-1]])
    n = int(np.count_nonzero(keep))
    if kind is MessageKind.POSE3D:
        values = np.full((n, 7), np.nan)
        values[:, 3:7] = q[keep]
        cov = np.zeros((n, 6, 6))
        cov[:, 3, 3] = var_incl[keep]
        cov[:, 4, 4] = var_incl[keep]
        cov[:, 5, 5] = var_head[keep]
        mask = 0b111000
    else:
        yaw, _, _ = euler_zyx_from_quat(q[keep])
        values = np.full((n, 3), np.nan)
        values[:, 2] = yaw
        cov = np.zeros((n, 3, 3))
        cov[:, 2, 2] = var_head[keep]
        mask = 0b100
    return MessageBatch.build(
        kind, t[keep], values, cov, mask, frame_id=frame_id, source_id=source_id, sort=False
    )
