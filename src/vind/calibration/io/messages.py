"""Calibration series from messages: :class:`~vind.msg.SensorMessage` lists or
:class:`~vind.msg.batch.MessageBatch` columns -> :class:`~vind.calibration.SensorSeries`.

The boundary between the data layer and the calibration's mathematics: an IMU gives two series,
``gyro`` from Twist3D's angular part and ``accel`` from Accel3D's linear part.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from vind.calibration.series import Modality, SensorSeries
from vind.errors import CalibrationError
from vind.msg import MessageKind, SensorMessage
from vind.msg.batch import MessageBatch

__all__ = ["series_from_batch", "series_from_messages"]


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
