"""Per-sensor input of the calibration: stamps, values, covariances and masks as arrays.

A :class:`SensorSeries` holds one sensor's samples in the layout of its :class:`Modality`:

============  ==============================================  ==========
modality      values (N, m)                                   covariance
============  ==============================================  ==========
``pose3d``    position (x, y, z) m, then q_wxyz (w, x, y, z)   6×6 (x, y, z, rot x, y, z)
``position``  position (x, y, z) m                            3×3
``twist``     linear (vx, vy, vz) m/s, angular (wx, wy, wz)   6×6
``gyro``      angular rate (wx, wy, wz) rad/s                 3×3
``accel``     specific force (ax, ay, az) m/s² (gravity in)   3×3
============  ==============================================  ==========

Poses are the sensor frame's pose in the world frame; twists, rates and specific forces are in
the sensor frame. Converters build series from :class:`~vind.msg.SensorMessage` lists or
:class:`~vind.msg.batch.MessageBatch` columns (an IMU gives two series: ``gyro`` from Twist3D's
angular part and ``accel`` from Accel3D's linear part).
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import CalibrationError
from vind.msg import MessageKind, SensorMessage
from vind.msg.batch import MessageBatch

__all__ = [
    "Modality",
    "SensorSeries",
    "series_from_batch",
    "series_from_messages",
]

FloatArray = NDArray[np.float64]


class Modality(enum.Enum):
    """What a sensor series measures (and so its value layout and residual)."""

    POSE3D = "pose3d"
    POSITION = "position"
    TWIST = "twist"
    GYRO = "gyro"
    ACCEL = "accel"

    @property
    def value_size(self) -> int:
        return {"pose3d": 7, "position": 3, "twist": 6, "gyro": 3, "accel": 3}[self.value]

    @property
    def dim(self) -> int:
        """Residual (covariance) dimension."""
        return {"pose3d": 6, "position": 3, "twist": 6, "gyro": 3, "accel": 3}[self.value]

    @property
    def senses_rotation_rate(self) -> bool:
        """Does the sensor see the body's angular velocity (directly or by differentiation)?"""
        return self in (Modality.POSE3D, Modality.TWIST, Modality.GYRO)


@dataclass(frozen=True, eq=False)
class SensorSeries:
    """One sensor's samples.

    Attributes:
        stamps_ns: (N,) int64 stamps on the sensor's clock, strictly increasing.
        values: (N, m) float64 in the layout of the modality (see the module docstring).
        covariance: (N, d, d) or (d, d) measurement covariance in residual order.
        mask: (N, d) bool, True = component used; None = all used.
    """

    stamps_ns: NDArray[np.int64]
    values: FloatArray
    covariance: FloatArray
    mask: NDArray[np.bool_] | None = None

    @staticmethod
    def build(
        stamps_ns: ArrayLike,
        values: ArrayLike,
        covariance: ArrayLike,
        mask: ArrayLike | None = None,
    ) -> SensorSeries:
        """Validated series (sorted by stamp, duplicates removed, shapes checked).

        Raises:
            CalibrationError: naming the array and what was wrong.
        """
        t = np.asarray(stamps_ns)
        if t.ndim != 1 or not np.issubdtype(t.dtype, np.integer):
            raise CalibrationError(
                f"stamps_ns: expected a 1-D array of integer nanoseconds, got shape {t.shape} "
                f"of {t.dtype}"
            )
        n = t.shape[0]
        v = np.asarray(values, dtype=np.float64)
        if v.ndim != 2 or v.shape[0] != n:
            raise CalibrationError(f"values: expected shape ({n}, m), got {v.shape}")
        c = np.asarray(covariance, dtype=np.float64)
        if c.ndim == 2:
            c = np.broadcast_to(c, (n, *c.shape))
        if c.ndim != 3 or c.shape[0] != n or c.shape[1] != c.shape[2]:
            raise CalibrationError(
                f"covariance: expected shape (d, d) or ({n}, d, d), got {np.shape(covariance)}"
            )
        d = c.shape[1]
        if mask is None:
            m = np.ones((n, d), dtype=bool)
        else:
            m = np.asarray(mask, dtype=bool)
            if m.shape != (n, d):
                raise CalibrationError(f"mask: expected shape ({n}, {d}), got {m.shape}")
        order = np.argsort(t, kind="stable")
        t = t[order].astype(np.int64)
        keep = np.ones(n, dtype=bool)
        keep[1:] = np.diff(t) > 0
        sel = order[keep]
        return SensorSeries(t[keep], v[sel].copy(), np.array(c[sel]), m[sel].copy())

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])

    def check(self, modality: Modality, name: str) -> None:
        """Check the shapes against a modality.

        Raises:
            CalibrationError: naming the sensor.
        """
        n = len(self)
        if self.values.shape != (n, modality.value_size):
            raise CalibrationError(
                f"sensor {name!r} ({modality.value}): expected values of shape "
                f"({n}, {modality.value_size}), got {self.values.shape}"
            )
        d = modality.dim
        if self.covariance.shape not in ((n, d, d), (d, d)):
            raise CalibrationError(
                f"sensor {name!r} ({modality.value}): expected covariance of shape ({d}, {d}) or "
                f"({n}, {d}, {d}), got {self.covariance.shape}"
            )
        if self.mask is not None and self.mask.shape != (n, d):
            raise CalibrationError(
                f"sensor {name!r} ({modality.value}): expected mask of shape ({n}, {d}), "
                f"got {self.mask.shape}"
            )
        if n < 2 or np.any(np.diff(self.stamps_ns) <= 0):
            raise CalibrationError(
                f"sensor {name!r}: expected at least 2 samples with strictly increasing stamps, "
                f"got {n} samples"
            )


def _mask_bits(mask: NDArray[np.int64], dim: int) -> NDArray[np.bool_]:
    return ((mask[:, None] >> np.arange(dim)[None, :]) & 1).astype(bool)


def series_from_batch(batch: MessageBatch, modality: Modality | str) -> SensorSeries:
    """A series from a columnar batch of messages.

    Accepted pairs: Pose3D → ``pose3d`` or ``position``; Twist3D → ``twist`` or ``gyro``
    (angular part); Twist2D → ``twist`` (vx, vy, yaw rate; the other components masked out);
    Accel3D → ``accel`` (linear part).

    Raises:
        CalibrationError: the message kind cannot give that modality.
    """
    mod = Modality(modality)
    kind = batch.kind
    n = len(batch)
    bits = _mask_bits(batch.mask, batch.covariance.shape[1])
    if kind is MessageKind.POSE3D and mod is Modality.POSE3D:
        return SensorSeries.build(batch.stamps_ns, batch.values, batch.covariance, bits)
    if kind is MessageKind.POSE3D and mod is Modality.POSITION:
        return SensorSeries.build(
            batch.stamps_ns, batch.values[:, :3], batch.covariance[:, :3, :3], bits[:, :3]
        )
    if kind is MessageKind.TWIST3D and mod is Modality.TWIST:
        return SensorSeries.build(batch.stamps_ns, batch.values, batch.covariance, bits)
    if kind is MessageKind.TWIST3D and mod is Modality.GYRO:
        return SensorSeries.build(
            batch.stamps_ns, batch.values[:, 3:], batch.covariance[:, 3:, 3:], bits[:, 3:]
        )
    if kind is MessageKind.ACCEL3D and mod is Modality.ACCEL:
        return SensorSeries.build(
            batch.stamps_ns, batch.values[:, :3], batch.covariance[:, :3, :3], bits[:, :3]
        )
    if kind is MessageKind.TWIST2D and mod is Modality.TWIST:
        # (vx, vy, yaw_rate) -> (vx, vy, vz, wx, wy, wz) with vz, wx, wy masked out
        sel = np.array([0, 1, 5])
        v = np.zeros((n, 6))
        v[:, sel] = batch.values
        c = np.broadcast_to(np.eye(6), (n, 6, 6)).copy()
        c[np.ix_(np.arange(n), sel, sel)] = batch.covariance
        m = np.zeros((n, 6), dtype=bool)
        m[:, sel] = bits
        return SensorSeries.build(batch.stamps_ns, v, c, m)
    raise CalibrationError(
        f"a {kind.value} message cannot give a {mod.value} series; expected Pose3D → pose3d or "
        "position, Twist3D → twist or gyro, Twist2D → twist, Accel3D → accel"
    )


_KINDS_OF: dict[Modality, tuple[MessageKind, ...]] = {
    Modality.POSE3D: (MessageKind.POSE3D,),
    Modality.POSITION: (MessageKind.POSE3D,),
    Modality.TWIST: (MessageKind.TWIST3D, MessageKind.TWIST2D),
    Modality.GYRO: (MessageKind.TWIST3D,),
    Modality.ACCEL: (MessageKind.ACCEL3D,),
}


def series_from_messages(
    messages: Sequence[SensorMessage], modality: Modality | str
) -> SensorSeries:
    """A series from a list of messages (see :func:`series_from_batch`).

    A stream that mixes kinds (an IMU's interleaved Twist3D and Accel3D) gives the messages
    of the kind the modality needs: ``gyro`` takes the Twist3D ones, ``accel`` the Accel3D.

    Raises:
        CalibrationError: no message of a usable kind, or more than one usable kind.
    """
    mod = Modality(modality)
    kinds = {m.kind for m in messages}
    usable = [k for k in _KINDS_OF[mod] if k in kinds]
    if len(usable) != 1:
        got = ", ".join(sorted(k.value for k in kinds)) or "no messages"
        raise CalibrationError(
            f"a {mod.value} series needs messages of one of "
            f"{', '.join(k.value for k in _KINDS_OF[mod])}; got {got}"
        )
    chosen = [m for m in messages if m.kind is usable[0]]
    return series_from_batch(MessageBatch.from_messages(chosen), mod)
