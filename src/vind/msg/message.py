"""The sensor message as numpy values.

A :class:`SensorMessage` is the validated numpy view of one sensor message of any kind of
:class:`~vind.layouts.MessageKind`. :func:`sensor_message` builds one from numpy values and
validates it with :mod:`vind.msg.validation`, the one validator of what a valid message is;
:func:`new_message` builds one from values that are already validated (a decoder, a batch, the
simulator), without checking them again.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import MessageError
from vind.layouts import MESSAGE_LAYOUTS, MessageKind
from vind.msg.validation import (
    QUATERNION_NORM_TOLERANCE,
    SYMMETRY_TOLERANCE,
    RowVerdict,
    checked_values,
    mask_nan_bits,
    validate_rows,
)

__all__ = [
    "QUATERNION_NORM_TOLERANCE",
    "SYMMETRY_TOLERANCE",
    "ClockBase",
    "RowVerdict",
    "SensorMessage",
    "mask_nan_bits",
    "new_message",
    "sensor_message",
    "validate_rows",
]


class ClockBase:
    """Time bases of ``Header.clock``: the numbers of header.proto's ``ClockBase`` (written here
    so that the message types import without protobuf; a test holds them equal)."""

    EPOCH = 0
    BOOT = 1
    SIM = 2


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a.flags.writeable = False
    return a


@dataclass(frozen=True, slots=True, eq=False)
class SensorMessage:
    """Validated numpy view of one sensor message.

    Attributes:
        kind: which message.
        stamp_ns: time of validity [ns] in the clock base ``clock``.
        values: the kind's values (``kind.spec.value_names``), read-only: shape (3,) for the 2D
            kinds and (6,) for Twist3D/Accel3D, in component order; (7,) for Pose3D: position
            (x, y, z) [m] then orientation (w, x, y, z); (5,) for Range: range [m], beacon id,
            beacon position in the world frame [m] (NaN if not given).
        covariance: shape (dim, dim), ROS order; read-only.
        mask: bitfield of the components the estimator may use (bit i = component i).
        frame_id: frame the values are expressed in.
        source_id: producing sensor.
        seq: per-publisher sequence number.
        clock: ``ClockBase`` of the stamp.
    """

    kind: MessageKind
    stamp_ns: int
    values: NDArray[np.float64]
    covariance: NDArray[np.float64]
    mask: int
    frame_id: str = ""
    source_id: str = ""
    seq: int = 0
    clock: int = field(default=ClockBase.EPOCH)

    @property
    def used(self) -> NDArray[np.bool_]:
        """Boolean per covariance component: may the estimator use it."""
        dim = MESSAGE_LAYOUTS[self.kind].dim
        return np.array([(self.mask >> i) & 1 == 1 for i in range(dim)], dtype=bool)

    @property
    def position_m(self) -> NDArray[np.float64]:
        """Pose3D: position (3,) [m]."""
        self._require(MessageKind.POSE3D, "position_m")
        return self.values[:3]

    @property
    def q_wxyz(self) -> NDArray[np.float64]:
        """Pose3D: orientation quaternion (4,), w first."""
        self._require(MessageKind.POSE3D, "q_wxyz")
        return self.values[3:]

    @property
    def range_m(self) -> float:
        """Range: the measured range [m]."""
        self._require(MessageKind.RANGE, "range_m")
        return float(self.values[0])

    @property
    def beacon_id(self) -> int:
        """Range: the id of the beacon the range is to."""
        self._require(MessageKind.RANGE, "beacon_id")
        return int(self.values[1])

    @property
    def beacon_world_m(self) -> NDArray[np.float64] | None:
        """Range: the beacon's position in the world frame (3,) [m], or None if not given."""
        self._require(MessageKind.RANGE, "beacon_world_m")
        b = self.values[2:5]
        return None if math.isnan(b[0]) else b

    def _require(self, kind: MessageKind, what: str) -> None:
        if self.kind is not kind:
            raise MessageError(f"{what} exists only on {kind.value}, not on {self.kind.value}")

    def with_seq(self, seq: int) -> SensorMessage:
        """Copy with another sequence number (what a publisher stamps on)."""
        return new_message(
            self.kind,
            self.stamp_ns,
            self.values,
            self.covariance,
            self.mask,
            self.frame_id,
            self.source_id,
            seq,
            self.clock,
        )

    def shifted(self, offset_ns: int) -> SensorMessage:
        """Copy with the stamp shifted by ``offset_ns`` (a sensor's time offset).

        The result is a stamp on the receiver's reference clock, which may lie before its
        epoch (a sensor 30 ms late whose first message is stamped 0 was measured at −30 ms):
        only the int64 range is checked.

        Raises:
            MessageError: the shifted stamp is beyond int64.
        """
        stamp = self.stamp_ns + int(offset_ns)
        if not -(2**63) <= stamp < 2**63:
            raise MessageError(
                f"{self.kind.value}.header.stamp_ns: shifting {self.stamp_ns} by {offset_ns} ns "
                f"gives {stamp}, beyond int64"
            )
        return new_message(
            self.kind,
            stamp,
            self.values,
            self.covariance,
            self.mask,
            self.frame_id,
            self.source_id,
            self.seq,
            self.clock,
        )

    def equals(self, other: SensorMessage) -> bool:
        """Exact equality of every field (NaN equal to NaN)."""
        return (
            self.kind is other.kind
            and self.stamp_ns == other.stamp_ns
            and self.mask == other.mask
            and self.frame_id == other.frame_id
            and self.source_id == other.source_id
            and self.seq == other.seq
            and self.clock == other.clock
            and np.array_equal(self.values, other.values, equal_nan=True)
            and np.array_equal(self.covariance, other.covariance, equal_nan=True)
        )


# A frozen dataclass's generated __init__ sets each field through object.__setattr__; the
# trusted constructor, called once per decoded message, sets the slots through their
# descriptors instead (the same result, a fraction of the cost).
_SLOT_SETTERS = tuple(
    SensorMessage.__dict__[f].__set__
    for f in (
        "kind",
        "stamp_ns",
        "values",
        "covariance",
        "mask",
        "frame_id",
        "source_id",
        "seq",
        "clock",
    )
)


def new_message(
    kind: MessageKind,
    stamp_ns: int,
    values: NDArray[np.float64],
    covariance: NDArray[np.float64],
    mask: int,
    frame_id: str = "",
    source_id: str = "",
    seq: int = 0,
    clock: int = ClockBase.EPOCH,
    _new: Callable[[type[SensorMessage]], SensorMessage] = object.__new__,
    _set: tuple[Callable[[SensorMessage, object], None], ...] = _SLOT_SETTERS,
) -> SensorMessage:
    """A :class:`SensorMessage` from data that is already validated (nothing is checked).

    For decoders, batches and simulators that have validated their rows with
    :func:`validate_rows` (or taken them from messages): ``values`` and ``covariance`` should
    be read-only float64 arrays of the kind's shapes. Anything else builds messages with
    :func:`sensor_message`.
    """
    m = _new(SensorMessage)
    s_kind, s_stamp, s_values, s_cov, s_mask, s_frame, s_source, s_seq, s_clock = _set
    s_kind(m, kind)
    s_stamp(m, stamp_ns)
    s_values(m, values)
    s_cov(m, covariance)
    s_mask(m, mask)
    s_frame(m, frame_id)
    s_source(m, source_id)
    s_seq(m, seq)
    s_clock(m, clock)
    return m


# --- the rules, per kind ----------------------------------------------------------------------


def sensor_message(
    kind: MessageKind,
    stamp_ns: int,
    values: ArrayLike,
    covariance: ArrayLike,
    *,
    mask: int | None = None,
    frame_id: str = "",
    source_id: str = "",
    seq: int = 0,
    clock: int = ClockBase.EPOCH,
    mask_nan: bool = True,
) -> SensorMessage:
    """Build a validated :class:`SensorMessage` from numpy values.

    Args:
        kind: message kind.
        stamp_ns: time of validity [ns].
        values: the kind's values (``kind.spec.value_names``): (3,), (6,), for Pose3D (7,) =
            position [m] + quaternion (w, x, y, z), for Range (5,) = range [m], beacon id,
            beacon position [m] (NaN: not given).
        covariance: (dim, dim) or its dim² row-major values.
        mask: bitfield of usable components; None = all.
        frame_id, source_id, seq, clock: header fields.
        mask_nan: clear the mask bit of every NaN component (a sensor that did not measure it).

    Raises:
        MessageError: naming the field and the value.
    """
    spec = MESSAGE_LAYOUTS[kind]
    name = kind.value
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    if v.shape != (spec.value_size,):
        raise MessageError(
            f"{name}.values: expected {spec.value_size} values ({', '.join(spec.value_names)}), "
            f"got shape {np.shape(values)}"
        )
    c = np.asarray(covariance, dtype=np.float64)
    if c.shape not in ((spec.dim, spec.dim), (spec.dim * spec.dim,)):
        raise MessageError(
            f"{name}.covariance: expected shape ({spec.dim}, {spec.dim}), got {c.shape}"
        )
    m = spec.full_mask if mask is None else int(mask)
    if not 0 <= m <= spec.full_mask:
        raise MessageError(
            f"{name}.mask: expected a bitfield of {spec.dim} components (0..{spec.full_mask}), "
            f"got {m}"
        )
    values_list = v.tolist()
    if mask_nan and np.isnan(v).any():  # (a sum would overflow on huge finite values)
        m = mask_nan_bits(kind, values_list, m)
    if not isinstance(stamp_ns, int | np.integer):
        raise MessageError(
            f"{name}.header.stamp_ns: expected integer nanoseconds, got {stamp_ns!r}"
        )
    stamp = int(stamp_ns)
    if not -(2**63) <= stamp < 2**63:
        raise MessageError(f"{name}.header.stamp_ns: expected an int64, got {stamp}")
    flat = c.reshape(-1).tolist()
    checked = checked_values(kind, stamp, values_list, flat, m)
    return new_message(
        kind,
        stamp,
        _readonly(np.array(checked, dtype=np.float64)),
        _readonly(np.array(flat, dtype=np.float64).reshape(spec.dim, spec.dim)),
        m,
        frame_id,
        source_id,
        int(seq),
        int(clock),
    )
