"""Simulated pose sensors: motion capture (OptiTrack) and a generic pose sensor.

A pose sensor reports the pose of its own frame s (mounted at ``T_body_sensor``) in its
reference frame r (``T_world_reference``, identity by default), at the true time of
validity t::

    T_r_s = T_world_referenceᵀ · T_world_body(t) · T_body_sensor
    p = p_r_s + n_p,  n_p ~ N(0, diag σ_p²)          (reference frame)
    R = R_r_s · exp([δθ]×),  δθ ~ N(0, diag σ_θ²)    (sensor frame, right perturbation)

The planar view (``planar=True``, ``Pose2D``) reports ``(x, y, yaw(R))`` of the same noisy
pose; for a level sensor frame its yaw noise is the z component of δθ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from vind.errors import ConfigError
from vind.msg import MessageKind, SensorMessage
from vind.sim._messages import build_messages
from vind.sim._rotation import (
    quat_from_matrix,
    quat_from_rotvec,
    quat_multiply,
    yaw_from_quat,
)
from vind.sim.sensors.base import IDENTITY, FloatArray, Mounting, Samples, SensorBase, _vec, frozen
from vind.sim.trajectory import Trajectory

__all__ = ["PoseSamples", "PoseSensor", "optitrack", "optitrack_degraded"]


@dataclass(frozen=True, eq=False)
class PoseSamples(Samples):
    """Array form of a pose sensor's output (published samples only).

    Attributes:
        position_m: measured position of the sensor frame in the reference frame [m], (N, 3).
        q_wxyz: measured orientation ``q_reference_sensor`` (w, x, y, z), (N, 4).
    """

    position_m: FloatArray
    q_wxyz: FloatArray

    @property
    def yaw_rad(self) -> FloatArray:
        """Yaw of the measured orientation [rad], (N,)."""
        return yaw_from_quat(self.q_wxyz)


@dataclass(frozen=True, kw_only=True)
class PoseSensor(SensorBase):
    """A sensor measuring its own pose in a reference frame (see the module docstring).

    Attributes:
        planar: publish ``Pose2D`` (x, y, yaw) instead of ``Pose3D``.
        position_sigma_m: σ per axis of the reference frame [m] (3,).
        rotation_sigma_rad: σ per axis of the sensor-frame rotation error [rad] (3,); the
            ``Pose2D`` yaw variance is the z one.
        reference: ``T_world_reference``, the frame the sensor reports in.
        reference_frame_id: ``frame_id`` of the messages.
    """

    planar: bool = False
    position_sigma_m: tuple[float, float, float] = (0.001, 0.001, 0.001)
    rotation_sigma_rad: tuple[float, float, float] = (0.002, 0.002, 0.002)
    reference: Mounting = IDENTITY
    reference_frame_id: str = "map"

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ("position_sigma_m", "rotation_sigma_rad"):
            v = _vec(f"{self.name}.{key}", getattr(self, key), 3)
            if min(v) < 0.0:
                raise ConfigError(f"{self.name}.{key}: expected σ ≥ 0, got {v}")
            object.__setattr__(self, key, v)

    @property
    def kinds(self) -> tuple[MessageKind, ...]:
        return (MessageKind.POSE2D,) if self.planar else (MessageKind.POSE3D,)

    def ideal(self, trajectory: Trajectory, t_s: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Noise-free (position [m] (N, 3), q_reference_sensor (N, 4)) at reference times."""
        st = trajectory.evaluate(t_s)
        R_wb = st.R_world_body
        R_ws = R_wb @ self.mounting.R
        p_ws = st.position_m + R_wb @ self.mounting.t
        R_wr = self.reference.R
        p = (p_ws - self.reference.t) @ R_wr  # R_wrᵀ (p_ws − t_wr), row-wise
        R = np.einsum("ji,njk->nik", R_wr, R_ws)  # R_wrᵀ R_ws
        return p, quat_from_matrix(R).reshape(-1, 4)

    def sample(
        self, trajectory: Trajectory, t0_s: float, t1_s: float, rng: np.random.Generator
    ) -> PoseSamples:
        stamps = self.grid_ns(t0_s, t1_s)
        n = stamps.shape[0]
        t = self.validity_times_s(stamps, rng)
        p, q = self.ideal(trajectory, t)
        noise = rng.normal(size=(2, n, 3))
        p = p + noise[0] * np.asarray(self.position_sigma_m)
        dq = quat_from_rotvec(noise[1] * np.asarray(self.rotation_sigma_rad))
        if n:
            q = quat_multiply(q, dq).reshape(-1, 4)
        keep = self.kept(stamps, rng)
        return PoseSamples(frozen(stamps[keep]), frozen(t[keep]), frozen(p[keep]), frozen(q[keep]))

    def messages(self, samples: PoseSamples) -> list[SensorMessage]:
        sp = np.asarray(self.position_sigma_m)
        sr = np.asarray(self.rotation_sigma_rad)
        if self.planar:
            return build_messages(
                MessageKind.POSE2D,
                samples.stamps_ns,
                np.column_stack([samples.position_m[:, :2], samples.yaw_rad]),
                np.diag([sp[0] ** 2, sp[1] ** 2, sr[2] ** 2]),
                mask=0b111,
                frame_id=self.reference_frame_id,
                source_id=self.name,
                clock=self.clock,
            )
        return build_messages(
            MessageKind.POSE3D,
            samples.stamps_ns,
            np.hstack([samples.position_m, samples.q_wxyz]),
            np.diag(np.concatenate([sp**2, sr**2])),
            mask=0b111111,
            frame_id=self.reference_frame_id,
            source_id=self.name,
            clock=self.clock,
        )

    def generate(
        self, trajectory: Trajectory, t0_s: float, t1_s: float, rng: np.random.Generator
    ) -> list[SensorMessage]:
        return self.messages(self.sample(trajectory, t0_s, t1_s, rng))

    def _parameters(self) -> dict[str, FloatArray]:
        return {
            "position_sigma_m": np.array(self.position_sigma_m),
            "rotation_sigma_rad": np.array(self.rotation_sigma_rad),
            "T_world_reference": self.reference.matrix,
        }


def optitrack(
    name: str = "optitrack",
    *,
    planar: bool = False,
    rate_hz: float = 120.0,
    delay_s: float = 0.0,
    mounting: Mounting = IDENTITY,
) -> PoseSensor:
    """An OptiTrack-like motion-capture rigid body: 120 Hz, σ = 1 mm per axis and 0.002 rad
    (≈ 0.1°) per axis (figures in docs/simulation.md)."""
    return PoseSensor(
        name=name,
        rate_hz=rate_hz,
        delay_s=delay_s,
        mounting=mounting,
        planar=planar,
        position_sigma_m=(0.001, 0.001, 0.001),
        rotation_sigma_rad=(0.002, 0.002, 0.002),
    )


def optitrack_degraded(
    name: str = "optitrack_noisy",
    *,
    position_sigma_m: float = 0.5,
    yaw_sigma_rad: float = 0.1,
    planar: bool = True,
    rate_hz: float = 120.0,
    delay_s: float = 0.0,
    mounting: Mounting = IDENTITY,
) -> PoseSensor:
    """The design paper's degraded motion capture: the OptiTrack stream (same stamps) with
    σ = 0.5 m on x and y and σ = 0.1 rad on yaw; z, roll and pitch keep the OptiTrack figures.

    Statistically a copy of :func:`optitrack` with added noise (the mm-level noise of the
    original is negligible beside 0.5 m), not a sample-by-sample one. ``Pose2D`` by default.
    """
    s = float(np.hypot(position_sigma_m, 0.001))
    y = float(np.hypot(yaw_sigma_rad, 0.002))
    return PoseSensor(
        name=name,
        rate_hz=rate_hz,
        delay_s=delay_s,
        mounting=mounting,
        planar=planar,
        position_sigma_m=(s, s, 0.001),
        rotation_sigma_rad=(0.002, 0.002, y),
    )
