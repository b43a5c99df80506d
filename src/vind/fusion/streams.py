"""The streams a fusion core is fed with, and its per-stream counters.

Three kinds of stream: IMU inputs that drive the time update (:class:`InputStream`), sensor
messages fused by measurement updates (:class:`MeasurementStream`), and ranges to beacons
(:class:`RangeStream`): ``Range`` messages, each naming its beacon, fused with that beacon's range
model.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from vind.models import MeasurementModel

__all__ = [
    "InputPart",
    "InputStream",
    "MeasurementStream",
    "RangeStream",
    "SequenceOutput",
    "StreamStats",
]

FloatArray = NDArray[np.float64]


class InputPart(enum.Enum):
    """Which half of an IMU an input stream carries."""

    ACCEL = "accel"  # Accel3D linear part: specific force [m/s²]
    GYRO = "gyro"  # Twist3D angular part: angular rate [rad/s]


@dataclass(frozen=True)
class InputStream:
    """An IMU stream that drives the time update.

    Attributes:
        name: stream name (unique in the core).
        sensor: the sensor it belongs to (for timeouts and status).
        part: accelerometer or gyro.
        R_body_sensor: (3, 3) rotation of the sensor frame in the body frame; readings are
            rotated into the body frame (the lever arm is not applied to inputs).
        time_offset_ns: added to the stamps.
        timeout_s: the sensor counts as missing after this long without data.
    """

    name: str
    sensor: str
    part: InputPart
    R_body_sensor: FloatArray = field(default_factory=lambda: np.eye(3))
    time_offset_ns: int = 0
    timeout_s: float = 1.0


@dataclass(frozen=True)
class MeasurementStream:
    """A sensor stream fused by measurement updates.

    Attributes:
        name: stream name (unique in the core).
        sensor: sensor name.
        model: the measurement model (its mask and extrinsic are the sensor's configuration).
            For a differential sensor this is the *twist* model fed with the velocities derived
            from consecutive poses.
        noise: (dim, dim) covariance in the message layout replacing the message's own, or None
            to use the message's (zero variances raised to
            :data:`vind.fusion.codes.MIN_VARIANCE`).
        nis_gate: Mahalanobis (NIS) threshold; None = no gating.
        time_offset_ns: added to the stamps.
        timeout_s: missing after this long without data.
        differential: pose messages are turned into the velocity between consecutive poses.
        relative: pose messages are taken relative to the sensor's first reading.
        observes: which of "position", "heading", "velocity" this sensor makes observable (for
            the status); derived from the model's mask when empty.
    """

    name: str
    sensor: str
    model: MeasurementModel
    noise: FloatArray | None = None
    nis_gate: float | None = None
    time_offset_ns: int = 0
    timeout_s: float = 1.0
    differential: bool = False
    relative: bool = False
    observes: frozenset[str] = frozenset()


@dataclass(frozen=True)
class RangeStream:
    """A sensor's ranges to several beacons, fused one reading at a time.

    A reading r to beacon b is corrected to z = (r − bias_m) / scale with variance
    σ² / scale² (σ² the configured variance, or the reading's own), then fused with
    ``models[b]`` (h(x) = ‖p + R_wb t_bs − b‖). Readings of unknown beacons, or without a
    variance when none is configured, are unusable. When the range models hold the scale and
    bias themselves (estimated as states, see :class:`~vind.models.RangeMeasurement`), the
    stream's scale and bias are 1 and 0: the raw reading r with its variance σ² is fused.

    With ``huber``, a reading whose NIS exceeds the gate is down-weighted instead of dropped
    (Huber's weight on the Mahalanobis distance d = √NIS with threshold c = √gate): it is fused
    with R' = R + (d/c − 1) S, i.e. with its innovation covariance inflated to S' = (d/c) S.

    Attributes:
        name: stream name (unique in the core).
        sensor: sensor name.
        models: beacon id -> its range model (beacon position, the antenna's lever arm).
        variance_m2: variance of a reading [m²], or None to use each reading's own.
        scale, bias_m: the readings' model r = scale · d + bias_m.
        nis_gate: Mahalanobis (NIS) threshold; None = no gating.
        time_offset_ns: added to the stamps.
        timeout_s: missing after this long without data.
        huber: down-weight the readings beyond the gate instead of rejecting them (needs
            ``nis_gate``).
    """

    name: str
    sensor: str
    models: Mapping[int, MeasurementModel]
    variance_m2: float | None = None
    scale: float = 1.0
    bias_m: float = 0.0
    nis_gate: float | None = None
    time_offset_ns: int = 0
    timeout_s: float = 1.0
    huber: bool = False

    def __post_init__(self) -> None:
        if not self.models:
            raise ValueError(f"fusion: range stream {self.name!r} has no beacons")
        raw = {bool(getattr(m, "models_scale_and_bias", False)) for m in self.models.values()}
        if len(raw) > 1:
            raise ValueError(
                f"fusion: range stream {self.name!r}: either every beacon's range model holds "
                "the scale and bias or none does"
            )
        if raw == {True} and (self.scale != 1.0 or self.bias_m != 0.0):
            raise ValueError(
                f"fusion: range stream {self.name!r}: its range models hold the scale and bias "
                f"(estimated or fixed), so the stream must not correct the readings too "
                f"(expected scale 1 and bias 0, got {self.scale} and {self.bias_m})"
            )
        if self.huber and self.nis_gate is None:
            raise ValueError(
                f"fusion: range stream {self.name!r}: Huber down-weighting needs a NIS gate"
            )
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise ValueError(
                f"fusion: range stream {self.name!r}: expected a scale > 0, got {self.scale}"
            )
        if self.variance_m2 is not None and not self.variance_m2 > 0:
            raise ValueError(
                f"fusion: range stream {self.name!r}: expected a variance > 0 m², got "
                f"{self.variance_m2}"
            )


@dataclass
class StreamStats:
    """Per-stream counters, for diagnostics and the replay summary."""

    received: int = 0
    applied: int = 0
    gated: int = 0
    late: int = 0
    waiting: int = 0
    unusable: int = 0
    duplicate: int = 0
    #: applied updates down-weighted (Huber) because their NIS exceeded the gate
    downweighted: int = 0
    last_stamp_ns: int | None = None
    last_nis: float = math.nan
    #: the degrees of freedom of ``last_nis``: the components that update used (the message's
    #: mask and the configured one, finite values), which is what its χ² bounds need
    last_nis_dof: int = 0
    nis_sum: float = 0.0
    nis_count: int = 0

    @property
    def mean_nis(self) -> float:
        return self.nis_sum / self.nis_count if self.nis_count else math.nan


class SequenceOutput(NamedTuple):
    """The belief on the output grid of :meth:`vind.fusion.FusionCore.run_sequence`."""

    stamps_ns: NDArray[np.int64]
    states: FloatArray  # (K, dim_x)
    covariances: FloatArray  # (K, dim_dx, dim_dx)
