"""Sensor messages as numpy values, and their protobuf form.

This module and its siblings are the only place where numpy meets protobuf. A
:class:`SensorMessage` is the validated numpy view of one of the six sensor messages; it is
built by :func:`sensor_message` (from numpy) or :func:`from_proto` / :func:`decode` (from the
wire), and turned back by :func:`to_proto` / :func:`encode`. Both directions validate and raise
:class:`~vind.errors.MessageError` naming the field and the value.
"""

from __future__ import annotations

import math
import operator
import struct
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple, Union

import numpy as np
from google.protobuf.message import DecodeError
from numpy.typing import ArrayLike, NDArray

from vind.errors import MessageError
from vind.msg.kinds import KIND_SPECS, MessageKind
from vind.v1 import header_pb2, sensor_pb2

__all__ = [
    "QUATERNION_NORM_TOLERANCE",
    "SYMMETRY_TOLERANCE",
    "ClockBase",
    "DecodedRows",
    "SensorEncoder",
    "SensorMessage",
    "SensorProto",
    "decode",
    "decode_rows",
    "encode",
    "from_proto",
    "proto_class",
    "sensor_decoder",
    "sensor_message",
    "to_proto",
    "validate_proto",
]

SensorProto = Union[  # noqa: UP007 - a runtime alias used in isinstance-free annotations
    sensor_pb2.Pose2D,
    sensor_pb2.Twist2D,
    sensor_pb2.Accel2D,
    sensor_pb2.Pose3D,
    sensor_pb2.Twist3D,
    sensor_pb2.Accel3D,
]

#: Accepted deviation of a quaternion's norm from 1; within it the quaternion is normalised.
QUATERNION_NORM_TOLERANCE = 1e-3
#: Relative tolerance of the covariance symmetry check: |C - Cᵀ| ≤ tol · max(1, max |C|).
SYMMETRY_TOLERANCE = 1e-9


class ClockBase:
    """Time bases of ``Header.clock`` (see header.proto)."""

    EPOCH = header_pb2.CLOCK_BASE_EPOCH
    BOOT = header_pb2.CLOCK_BASE_BOOT
    SIM = header_pb2.CLOCK_BASE_SIM


_PROTO_CLASSES: dict[MessageKind, type[SensorProto]] = {
    MessageKind.POSE2D: sensor_pb2.Pose2D,
    MessageKind.TWIST2D: sensor_pb2.Twist2D,
    MessageKind.ACCEL2D: sensor_pb2.Accel2D,
    MessageKind.POSE3D: sensor_pb2.Pose3D,
    MessageKind.TWIST3D: sensor_pb2.Twist3D,
    MessageKind.ACCEL3D: sensor_pb2.Accel3D,
}
_KIND_OF_CLASS: dict[type, MessageKind] = {cls: kind for kind, cls in _PROTO_CLASSES.items()}
# per generated class: (kind, name, covariance dim, full mask), looked up once per message
_LAYOUT: dict[type, tuple[MessageKind, str, int, int]] = {
    cls: (kind, kind.value, KIND_SPECS[kind].dim, KIND_SPECS[kind].full_mask)
    for kind, cls in _PROTO_CLASSES.items()
}
# the scalar value fields of the 2D messages, in component order
_FIELDS_2D: dict[MessageKind, tuple[str, str, str]] = {
    MessageKind.POSE2D: ("x", "y", "yaw"),
    MessageKind.TWIST2D: ("vx", "vy", "yaw_rate"),
    MessageKind.ACCEL2D: ("ax", "ay", "yaw_accel"),
}


def proto_class(kind: MessageKind) -> type[SensorProto]:
    """The generated protobuf class of a message kind."""
    return _PROTO_CLASSES[kind]


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a.flags.writeable = False
    return a


@dataclass(frozen=True, slots=True, eq=False)
class SensorMessage:
    """Validated numpy view of one sensor message.

    Attributes:
        kind: which of the six messages.
        stamp_ns: time of validity [ns] in the clock base ``clock``.
        values: shape (3,) for the 2D kinds and (6,) for Twist3D/Accel3D, in component order;
            shape (7,) for Pose3D: position (x, y, z) [m] then orientation (w, x, y, z).
            Read-only.
        covariance: shape (3, 3) or (6, 6), ROS order; read-only.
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
        dim = KIND_SPECS[self.kind].dim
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

    def _require(self, kind: MessageKind, what: str) -> None:
        if self.kind is not kind:
            raise MessageError(f"{what} exists only on {kind.value}, not on {self.kind.value}")

    def with_seq(self, seq: int) -> SensorMessage:
        """Copy with another sequence number (what a publisher stamps on)."""
        return SensorMessage(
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


# --- validation (pure Python on short lists: faster than numpy at these sizes) ----------------


def _check_stamp(name: str, stamp_ns: int) -> None:
    if not -(2**63) <= stamp_ns < 2**63:
        raise MessageError(f"{name}.header.stamp_ns: expected an int64, got {stamp_ns}")
    if stamp_ns < 0:
        raise MessageError(f"{name}.header.stamp_ns: expected a time ≥ 0 ns, got {stamp_ns}")


def _check_mask(name: str, mask: int, dim: int) -> None:
    if not 0 <= mask < (1 << dim):
        raise MessageError(
            f"{name}.mask: expected a bitfield of {dim} components (0..{(1 << dim) - 1}), "
            f"got {mask}"
        )


def _check_covariance(name: str, cov: Sequence[float], dim: int) -> None:
    if len(cov) != dim * dim:
        raise MessageError(
            f"{name}.covariance: expected {dim * dim} values (row-major {dim}x{dim}), "
            f"got {len(cov)}"
        )
    scale = 1.0
    for i, c in enumerate(cov):
        if not math.isfinite(c):
            raise MessageError(
                f"{name}.covariance[{i}] (row {i // dim}, col {i % dim}): "
                f"expected a finite value, got {c}"
            )
        scale = max(scale, abs(c))
    tol = SYMMETRY_TOLERANCE * scale
    for r in range(dim):
        d = cov[r * dim + r]
        if d < 0.0:
            raise MessageError(
                f"{name}.covariance[{r * dim + r}] (variance of component {r}): "
                f"expected ≥ 0, got {d}"
            )
        for c in range(r + 1, dim):
            a, b = cov[r * dim + c], cov[c * dim + r]
            if abs(a - b) > tol:
                raise MessageError(
                    f"{name}.covariance: expected a symmetric matrix, got [{r},{c}] = {a} "
                    f"but [{c},{r}] = {b}"
                )


def _check_values(
    name: str, kind: MessageKind, values: Sequence[float], mask: int
) -> Sequence[float]:
    """Check finiteness (NaN only where masked out) and the quaternion; returns the values with a
    normalised quaternion."""
    spec = KIND_SPECS[kind]
    if kind is MessageKind.POSE3D:
        comps: Sequence[tuple[int, str]] = [(0, "x"), (1, "y"), (2, "z")]
    else:
        comps = list(enumerate(spec.value_names))
    for i, comp in comps:
        v = values[i]
        if not math.isfinite(v) and (mask >> i & 1 or not math.isnan(v)):
            why = "a finite value" if math.isnan(v) else "a finite value (or NaN if masked out)"
            raise MessageError(f"{name}.{_field_path(kind, comp)}: expected {why}, got {v}")
    if kind is MessageKind.POSE3D:
        w, x, y, z = values[3], values[4], values[5], values[6]
        orientation_used = mask & 0b111000 != 0
        finite = all(math.isfinite(q) for q in (w, x, y, z))
        if not finite:
            if orientation_used:
                raise MessageError(
                    f"{name}.orientation: expected a finite unit quaternion, got "
                    f"(w, x, y, z) = ({w}, {x}, {y}, {z})"
                )
            return values
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            if not orientation_used and norm == 0.0:
                return values  # orientation absent and masked out
            raise MessageError(
                f"{name}.orientation: expected a unit quaternion (|q| = 1 ± "
                f"{QUATERNION_NORM_TOLERANCE:g}), got |q| = {norm:.6g} for (w, x, y, z) = "
                f"({w}, {x}, {y}, {z})"
            )
        if abs(norm - 1.0) > 1e-12:  # leave already-normalised ones bit-exact
            return [*values[:3], w / norm, x / norm, y / norm, z / norm]
    return values


def _field_path(kind: MessageKind, comp: str) -> str:
    if kind in _FIELDS_2D:
        return comp
    if kind is MessageKind.POSE3D:
        return f"position.{comp}"
    axis = {"vx": "x", "vy": "y", "vz": "z", "ax": "x", "ay": "y", "az": "z"}
    if comp in axis:
        return f"linear.{axis[comp]}"
    return f"angular.{'xyz'[['roll', 'pitch', 'yaw'].index(comp.partition('_')[0])]}"


# --- numpy side -------------------------------------------------------------------------------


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
        values: (3,), (6,) or, for Pose3D, (7,) = position [m] + quaternion (w, x, y, z).
        covariance: (dim, dim) or its dim² row-major values.
        mask: bitfield of usable components; None = all.
        frame_id, source_id, seq, clock: header fields.
        mask_nan: clear the mask bit of every NaN component (a sensor that did not measure it).

    Raises:
        MessageError: naming the field and the value.
    """
    spec = KIND_SPECS[kind]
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
    _check_mask(name, m, spec.dim)
    if mask_nan and not np.isfinite(v.sum()):
        nan = np.isnan(v)
        if nan.any():
            if kind is MessageKind.POSE3D:
                m &= ~sum(1 << i for i in range(3) if nan[i])
                if nan[3:].any():
                    m &= 0b000111
            else:
                m &= ~sum(1 << i for i in range(spec.dim) if nan[i])
    if not isinstance(stamp_ns, int | np.integer):
        raise MessageError(
            f"{name}.header.stamp_ns: expected integer nanoseconds, got {stamp_ns!r}"
        )
    stamp = int(stamp_ns)
    _check_stamp(name, stamp)
    flat = c.reshape(-1).tolist()
    checked = _validated(name, kind, v.tolist(), flat, m)
    return SensorMessage(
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


# per covariance dim: the upper and lower triangles (row-major indices) and the diagonal
_UPPER = {
    d: operator.itemgetter(*[r * d + c for r in range(d) for c in range(r + 1, d)]) for d in (3, 6)
}
_LOWER = {
    d: operator.itemgetter(*[c * d + r for r in range(d) for c in range(r + 1, d)]) for d in (3, 6)
}
_DIAGONAL = {d: operator.itemgetter(*[r * d + r for r in range(d)]) for d in (3, 6)}
_isfinite = math.isfinite


def _validated(
    name: str,
    kind: MessageKind,
    values: Sequence[float],
    cov: list[float],
    mask: int,
) -> Sequence[float]:
    """Validate values and row-major covariance given as lists; returns the values (quaternion
    normalised).

    The common valid case costs a few calls in C over short lists (cheaper than numpy at these
    sizes): the sum of the values is finite only if every value is (the sum of finite values
    may still overflow: then the detailed checks run and find nothing), the upper triangle
    equals the lower one exactly, the smallest variance is ≥ 0. Each of these is a sufficient
    condition of the detailed checks, which run (and name the offending entry) only when one of
    them fails, so the fast path accepts nothing the detailed checks reject.
    """
    dim = 6 if len(cov) == 36 else 3
    if not (
        _isfinite(sum(cov))
        and _UPPER[dim](cov) == _LOWER[dim](cov)
        and min(_DIAGONAL[dim](cov)) >= 0.0
    ):
        _check_covariance(name, cov, dim)
    return _validated_values(name, kind, values, mask)


def _validated_values(
    name: str, kind: MessageKind, values: Sequence[float], mask: int
) -> Sequence[float]:
    """The values part of :func:`_validated`."""
    if _isfinite(sum(values)):
        if kind is not MessageKind.POSE3D:
            return values
        w, x, y, z = values[3], values[4], values[5], values[6]
        if abs(w * w + x * x + y * y + z * z - 1.0) < 2e-12:  # already a unit quaternion
            return values
    return list(_check_values(name, kind, values, mask))


# --- protobuf side ----------------------------------------------------------------------------


def _values_of(kind: MessageKind, pb: SensorProto) -> list[float]:
    fields = _FIELDS_2D.get(kind)
    if fields is not None:
        a, b, c = fields
        return [getattr(pb, a), getattr(pb, b), getattr(pb, c)]
    if isinstance(pb, sensor_pb2.Pose3D):
        p, q = pb.position, pb.orientation
        return [p.x, p.y, p.z, q.w, q.x, q.y, q.z]
    assert isinstance(pb, sensor_pb2.Twist3D | sensor_pb2.Accel3D)
    lin, ang = pb.linear, pb.angular
    return [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z]


def _kind_of(pb: object) -> MessageKind:
    kind = _KIND_OF_CLASS.get(type(pb))
    if kind is None:
        raise MessageError(f"expected one of the six sensor messages, got {type(pb).__name__}")
    return kind


def validate_proto(pb: SensorProto) -> None:
    """Validate a received protobuf sensor message in place (no numpy); raises MessageError."""
    kind = _kind_of(pb)
    spec = KIND_SPECS[kind]
    name = kind.value
    mask = pb.mask if pb.HasField("mask") else spec.full_mask
    _check_mask(name, mask, spec.dim)
    _check_stamp(name, pb.header.stamp_ns)
    _check_covariance(name, pb.covariance, spec.dim)
    _check_values(name, kind, _values_of(kind, pb), mask)


def from_proto(pb: SensorProto) -> SensorMessage:
    """Validated numpy view of a protobuf sensor message; raises MessageError."""
    layout = _LAYOUT.get(type(pb))
    if layout is None:
        _kind_of(pb)  # raises, naming the type
        raise AssertionError  # pragma: no cover
    kind, name, dim, full_mask = layout
    mask = pb.mask if pb.HasField("mask") else full_mask
    if not 0 <= mask <= full_mask:
        _check_mask(name, mask, dim)
    h = pb.header
    stamp_ns = h.stamp_ns
    if stamp_ns < 0:
        _check_stamp(name, stamp_ns)
    cov = pb.covariance[:]
    if len(cov) != dim * dim:
        _check_covariance(name, cov, dim)  # raises, naming the length
    values = _validated(name, kind, _values_of(kind, pb), cov, mask)
    return _new_message(
        kind,
        stamp_ns,
        _readonly(np.array(values, dtype=np.float64)),
        _readonly(np.array(cov, dtype=np.float64).reshape(dim, dim)),
        mask,
        h.frame_id,
        h.source_id,
        h.seq,
        h.clock,
    )


# SensorMessage is a frozen dataclass: its generated __init__ sets each field through
# object.__setattr__ (about 1.5 µs for nine fields). The decoder, which builds a message from
# values it has just validated, sets the slots through their descriptors instead (0.6 µs).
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


def _new_message(
    kind: MessageKind,
    stamp_ns: int,
    values: NDArray[np.float64],
    covariance: NDArray[np.float64],
    mask: int,
    frame_id: str,
    source_id: str,
    seq: int,
    clock: int,
    _new: Callable[[type[SensorMessage]], SensorMessage] = object.__new__,
    _set: tuple[Callable[[SensorMessage, object], None], ...] = _SLOT_SETTERS,
) -> SensorMessage:
    """``SensorMessage(...)`` without the frozen dataclass's ``__init__`` (same result)."""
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


def _set_values(pb: SensorProto, kind: MessageKind, v: list[float]) -> None:
    fields = _FIELDS_2D.get(kind)
    if fields is not None:
        a, b, c = fields
        setattr(pb, a, v[0])
        setattr(pb, b, v[1])
        setattr(pb, c, v[2])
    elif isinstance(pb, sensor_pb2.Pose3D):
        p, q = pb.position, pb.orientation
        p.x, p.y, p.z = v[0], v[1], v[2]
        q.w, q.x, q.y, q.z = v[3], v[4], v[5], v[6]
    else:
        assert isinstance(pb, sensor_pb2.Twist3D | sensor_pb2.Accel3D)
        lin, ang = pb.linear, pb.angular
        lin.x, lin.y, lin.z = v[0], v[1], v[2]
        ang.x, ang.y, ang.z = v[3], v[4], v[5]


def _head(m: SensorMessage, seq: int) -> SensorProto:
    """The message's protobuf form without covariance and mask."""
    pb = _PROTO_CLASSES[m.kind]()
    h = pb.header
    h.stamp_ns = m.stamp_ns
    h.frame_id = m.frame_id
    h.source_id = m.source_id
    h.seq = seq
    h.clock = m.clock  # type: ignore[assignment]
    _set_values(pb, m.kind, m.values.tolist())
    return pb


def to_proto(m: SensorMessage) -> SensorProto:
    """Protobuf form of a :class:`SensorMessage` (already validated when built)."""
    pb = _head(m, m.seq)
    pb.covariance.extend(m.covariance.reshape(-1).tolist())
    if m.mask != KIND_SPECS[m.kind].full_mask:
        pb.mask = m.mask
    return pb


# --- the wire: the covariance and mask fields written and read directly -----------------------
#
# The serialized form of a sensor message ends with its covariance, a packed repeated double
# (field tag, byte length, the dim² values as little-endian IEEE doubles: exactly the bytes of
# a float64 array), then the optional mask (field tag, one varint byte for any valid mask).
# Protobuf serializes fields in field-number order, and the concatenation of serialized fields
# is the serialized message, so ``encode`` serializes the rest with protobuf and appends these
# fields itself (byte for byte what protobuf would write), and ``decode`` parses the part before
# them with protobuf and reads the covariance as a numpy view of the payload's bytes. Anything
# that does not have this exact layout takes the general path (protobuf for every field).


class _Wire(NamedTuple):
    kind: MessageKind
    name: str
    cls: type[SensorProto]
    dim: int
    size: int  # dim²
    full_mask: int
    cov_prefix: bytes  # tag and length of the packed covariance
    mask_tag: int
    values_of: Callable[[SensorProto], Sequence[float]]  # _values_of for this kind
    values_array: Callable[[Sequence[float]], NDArray[np.float64]]  # read-only float64 array


def _pose3d_values(pb: SensorProto) -> Sequence[float]:
    p, q = pb.position, pb.orientation  # type: ignore[union-attr]
    return (p.x, p.y, p.z, q.w, q.x, q.y, q.z)


def _vector6_values(pb: SensorProto) -> Sequence[float]:
    lin, ang = pb.linear, pb.angular  # type: ignore[union-attr]
    return (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)


def _array_maker(n: int) -> Callable[[Sequence[float]], NDArray[np.float64]]:
    # packing the doubles and viewing the bytes costs half of np.array + clearing the
    # writeable flag, and the view of immutable bytes is read-only for good
    pack = struct.Struct(f"<{n}d").pack
    frombuffer = np.frombuffer

    def values_array(values: Sequence[float]) -> NDArray[np.float64]:
        return frombuffer(pack(*values), _F8)

    return values_array


def _varint(n: int) -> bytes:
    out = bytearray()
    while n >= 0x80:
        out.append(n & 0x7F | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


def _wire(kind: MessageKind) -> _Wire:
    cls = _PROTO_CLASSES[kind]
    spec = KIND_SPECS[kind]
    fields = cls.DESCRIPTOR.fields_by_name
    cov_tag = fields["covariance"].number << 3 | 2  # length-delimited (packed)
    mask_tag = fields["mask"].number << 3  # varint
    size = spec.dim * spec.dim
    prefix = _varint(cov_tag) + _varint(8 * size)
    values_of: Callable[[SensorProto], Sequence[float]]
    if kind in _FIELDS_2D:
        values_of = operator.attrgetter(*_FIELDS_2D[kind])
    elif kind is MessageKind.POSE3D:
        values_of = _pose3d_values
    else:
        values_of = _vector6_values
    return _Wire(
        kind,
        kind.value,
        cls,
        spec.dim,
        size,
        spec.full_mask,
        prefix,
        mask_tag,
        values_of,
        _array_maker(spec.value_size),
    )


_F8 = np.dtype("<f8")
_WIRE: dict[MessageKind, _Wire] = {kind: _wire(kind) for kind in MessageKind}
_LITTLE_ENDIAN = sys.byteorder == "little"  # a float64 array's bytes are the wire's doubles


def encode(m: SensorMessage, seq: int | None = None) -> bytes:
    """Wire bytes of a sensor message (with ``header.seq`` = ``seq`` if given, else ``m.seq``).

    The same bytes as ``to_proto(m).SerializeToString()``, in about a fifth of the time: the
    covariance is written from the array's bytes, not converted to a list and copied into
    protobuf's container.
    """
    w = _WIRE[m.kind]
    pb = _head(m, m.seq if seq is None else seq)
    cov = m.covariance
    mask = m.mask
    if cov.dtype is _F8 and cov.size == w.size and _LITTLE_ENDIAN and 0 <= mask < 0x80:
        out = pb.SerializeToString() + w.cov_prefix + cov.tobytes()
        if mask != w.full_mask:
            out += bytes((w.mask_tag, mask))
        return out
    pb.covariance.extend(cov.reshape(-1).tolist())  # not float64, or an odd mask
    if mask != w.full_mask:
        pb.mask = mask
    return pb.SerializeToString()


class SensorEncoder:
    """Encodes messages of one kind as :func:`encode` does (the same bytes), for a publisher.

    It keeps one protobuf message and sets only the fields that change (stamp, seq, clock,
    values) on it, instead of building a new one per message: about a third cheaper. The frame
    and source ids are set when they change (the message is then built anew, so protobuf's
    arena does not grow with every new string).
    """

    __slots__ = ("_frame_id", "_header", "_set_values", "_source_id", "_template", "_w", "kind")

    def __init__(self, kind: MessageKind) -> None:
        self.kind = kind
        self._w = _WIRE[kind]
        self._new_template("", "")

    def _new_template(self, frame_id: str, source_id: str) -> None:
        pb = self._w.cls()
        h = pb.header
        h.frame_id = frame_id
        h.source_id = source_id
        self._template, self._header = pb, h
        self._frame_id, self._source_id = frame_id, source_id
        self._set_values = _value_setter(self.kind, pb)

    def encode(self, m: SensorMessage, seq: int) -> bytes:
        """Wire bytes of ``m`` with ``header.seq`` = ``seq``.

        Raises:
            MessageError: ``m`` is not of this encoder's kind.
        """
        if m.kind is not self.kind:
            raise MessageError(f"encoder of {self.kind.value} got a {m.kind.value}")
        w = self._w
        cov = m.covariance
        mask = m.mask
        if not (cov.dtype is _F8 and cov.size == w.size and _LITTLE_ENDIAN and 0 <= mask < 0x80):
            return encode(m, seq)  # not float64, or an odd mask: the general path
        if m.frame_id != self._frame_id or m.source_id != self._source_id:
            self._new_template(m.frame_id, m.source_id)
        h = self._header
        h.stamp_ns = m.stamp_ns
        h.seq = seq
        h.clock = m.clock  # type: ignore[assignment]
        self._set_values(m.values.tolist())
        out = self._template.SerializeToString() + w.cov_prefix + cov.tobytes()
        if mask != w.full_mask:
            out += bytes((w.mask_tag, mask))
        return out


def _value_setter(kind: MessageKind, pb: SensorProto) -> Callable[[list[float]], None]:
    """Sets the values of ``pb`` (through sub-message wrappers taken once)."""
    fields = _FIELDS_2D.get(kind)
    if fields is not None:
        a, b, c = fields

        def set_2d(v: list[float]) -> None:
            setattr(pb, a, v[0])
            setattr(pb, b, v[1])
            setattr(pb, c, v[2])

        return set_2d
    if isinstance(pb, sensor_pb2.Pose3D):
        p, q = pb.position, pb.orientation

        def set_pose3d(v: list[float]) -> None:
            p.x, p.y, p.z = v[0], v[1], v[2]
            q.w, q.x, q.y, q.z = v[3], v[4], v[5], v[6]

        return set_pose3d
    assert isinstance(pb, sensor_pb2.Twist3D | sensor_pb2.Accel3D)
    lin, ang = pb.linear, pb.angular

    def set_vector6(v: list[float]) -> None:
        lin.x, lin.y, lin.z = v[0], v[1], v[2]
        ang.x, ang.y, ang.z = v[3], v[4], v[5]

    return set_vector6


def _split(w: _Wire, payload: bytes) -> tuple[int, int]:
    """Where the payload's trailing covariance field starts and the mask after it (-1: none),
    if the payload ends with them as ``encode`` writes them; (-1, -1) otherwise."""
    prefix = w.cov_prefix
    n = len(payload) - len(prefix) - 8 * w.size
    if (
        n >= 2
        and payload[-2] == w.mask_tag
        and payload[-1] < 0x80
        and payload.startswith(prefix, n - 2)
    ):
        return n - 2, payload[-1]
    if n >= 0 and payload.startswith(prefix, n):
        return n, -1
    return -1, -1


# per kind: the covariance bytes of the last message decoded by the fast path whose covariance
# passed the checks, and its array (the checks depend on the covariance alone)
_LAST_COVARIANCE: dict[MessageKind, tuple[bytes, NDArray[np.float64]]] = {
    kind: (b"\xff" * (8 * w.size + 3), np.zeros((w.dim, w.dim))) for kind, w in _WIRE.items()
}


def _decode_fast(w: _Wire, payload: bytes) -> SensorMessage | None:
    """:func:`decode` for payloads laid out as ``encode`` writes them; None for any other
    layout (the general path then decides).

    The part before the covariance is parsed by protobuf. Since it parses on its own into whole
    fields without covariance or mask, parsing the full payload gives the same fields plus the
    covariance and mask read here: the result is the general path's, checked by the same
    functions in the same order (so a bad message gets the same error).
    """
    at, mask = _split(w, payload)
    if at < 0:
        return None
    pb = w.cls()
    try:
        pb.ParseFromString(payload[:at])
    except DecodeError:
        return None
    if pb.covariance or pb.HasField("mask"):
        return None  # covariance values or a mask before the end: not our layout
    kind, name, dim = w.kind, w.name, w.dim
    if mask < 0:
        mask = w.full_mask
    elif mask > w.full_mask:
        _check_mask(name, mask, dim)
    h = pb.header
    stamp_ns = h.stamp_ns
    if stamp_ns < 0:
        _check_stamp(name, stamp_ns)
    start = at + len(w.cov_prefix)
    cached = _LAST_COVARIANCE[kind]  # one read: (bytes, array) stay a consistent pair
    if payload.startswith(cached[0], start):
        # the same covariance bytes as the last valid message of this kind (a sensor with a
        # fixed covariance): the same read-only array, already checked
        cov = cached[1]
        values = _validated_values(name, kind, w.values_of(pb), mask)
    else:
        flat = np.frombuffer(payload, _F8, w.size, start)  # a read-only view of the payload
        values = _validated(name, kind, w.values_of(pb), flat.tolist(), mask)
        cov = flat.reshape(dim, dim)
        _LAST_COVARIANCE[kind] = (payload[start : start + 8 * w.size], cov)
    return _new_message(
        kind,
        stamp_ns,
        w.values_array(values),
        cov,
        mask,
        h.frame_id,
        h.source_id,
        h.seq,
        h.clock,
    )


def _decode_general(kind: MessageKind, payload: bytes) -> SensorMessage:
    pb = _PROTO_CLASSES[kind]()
    try:
        pb.ParseFromString(payload)
    except DecodeError as err:
        raise MessageError(f"{kind.value}: cannot parse {len(payload)} bytes: {err}") from err
    return from_proto(pb)


def decode(kind: MessageKind, payload: bytes) -> SensorMessage:
    """Parse and validate wire bytes of a known kind; raises MessageError (never DecodeError)."""
    if type(payload) is bytes and _LITTLE_ENDIAN:
        m = _decode_fast(_WIRE[kind], payload)
        if m is not None:
            return m
    return _decode_general(kind, payload)


def sensor_decoder(kind: MessageKind) -> Callable[[bytes], SensorMessage]:
    """``decode`` bound to one kind (what a subscriber calls per message)."""
    w = _WIRE[kind]
    fast = _decode_fast if _LITTLE_ENDIAN else None

    def decode_kind(payload: bytes) -> SensorMessage:
        if fast is not None and type(payload) is bytes:
            m = fast(w, payload)
            if m is not None:
                return m
        return _decode_general(kind, payload)

    return decode_kind


# --- many payloads at once --------------------------------------------------------------------


class DecodedRows(NamedTuple):
    """N payloads of one kind decoded by :func:`decode_rows`, as columns.

    Row i is what :func:`decode` gives for payload i (the same values, covariance, mask...), or
    ``errors[i]`` is the ``MessageError`` it raises (the row's other entries are then zeros).

    Attributes:
        stamps_ns, seqs, masks, clocks: per row.
        values: (N, value_size) float64.
        covariance: (N, dim, dim) float64, read-only.
        frame_ids, source_ids: per row.
        errors: per row, None or the error.
    """

    stamps_ns: list[int]
    seqs: list[int]
    masks: list[int]
    clocks: list[int]
    values: NDArray[np.float64]
    covariance: NDArray[np.float64]
    frame_ids: list[str]
    source_ids: list[str]
    errors: list[MessageError | None]


# per kind: row-major indices of the covariance's upper and lower triangles and diagonal
_TRIANGLES = {
    d: (
        np.array([r * d + c for r in range(d) for c in range(r + 1, d)]),
        np.array([c * d + r for r in range(d) for c in range(r + 1, d)]),
        np.array([r * d + r for r in range(d)]),
    )
    for d in (3, 6)
}
# values below this cannot overflow when summed (the per-message check sums them in Python)
_SAFE_MAGNITUDE = 1e300
# fewer payloads than this are decoded one by one: the vectorised pass costs a dozen numpy
# calls whatever N is (tens of µs just after a wake-up), more than it saves on a few messages
_VECTOR_MIN = 8


def _rows_one_by_one(kind: MessageKind, payloads: Sequence[bytes]) -> DecodedRows:
    w = _WIRE[kind]
    n = len(payloads)
    stamps, seqs, masks, clocks = [0] * n, [0] * n, [0] * n, [0] * n
    frame_ids, source_ids = [""] * n, [""] * n
    errors: list[MessageError | None] = [None] * n
    zero_values = np.zeros(KIND_SPECS[kind].value_size)
    zero_cov = np.zeros((w.dim, w.dim))
    values, covs = [zero_values] * n, [zero_cov] * n
    for i, p in enumerate(payloads):
        try:
            m = decode(kind, p)
        except MessageError as err:
            errors[i] = err
            continue
        stamps[i], seqs[i], masks[i], clocks[i] = m.stamp_ns, m.seq, m.mask, m.clock
        frame_ids[i], source_ids[i] = m.frame_id, m.source_id
        values[i], covs[i] = m.values, m.covariance
    if n == 1:  # views, no copy
        v, c = values[0][None], covs[0][None]
        v.flags.writeable = c.flags.writeable = False
    elif n == 0:
        v, c = _readonly(np.zeros((0, zero_values.size))), _readonly(zero_cov[None][:0])
    else:
        v, c = _readonly(np.stack(values)), _readonly(np.stack(covs))
    return DecodedRows(stamps, seqs, masks, clocks, v, c, frame_ids, source_ids, errors)


def decode_rows(kind: MessageKind, payloads: Sequence[bytes]) -> DecodedRows:
    """:func:`decode` of many payloads of one kind, validated in one vectorised pass.

    Each payload laid out as :func:`encode` writes it has the part before its covariance parsed
    by protobuf; the covariances and values of all of them are then checked together with the
    per-message path's sufficient conditions (finite, upper triangle equal to the lower one,
    variances ≥ 0, unit quaternion to 2e-12, no overflow). A payload failing any of them, or
    with another layout, a negative stamp or an odd mask, is decoded alone by :func:`decode`:
    its row, or its error, is exactly the per-message path's.
    """
    n = len(payloads)
    if n < _VECTOR_MIN:
        return _rows_one_by_one(kind, payloads)
    w = _WIRE[kind]
    vsize = KIND_SPECS[kind].value_size
    cls, values_of, split = w.cls, w.values_of, _split
    full_mask, cov_at, nbytes = w.full_mask, len(w.cov_prefix), 8 * w.size
    stamps, seqs, masks, clocks = [0] * n, [0] * n, [0] * n, [0] * n
    frame_ids, source_ids = [""] * n, [""] * n
    errors: list[MessageError | None] = [None] * n
    flat: list[float] = []
    covs: list[bytes] = []
    slow: list[int] = []
    zero_values = (0.0,) * vsize
    zero_cov = bytes(nbytes)
    fast = _LITTLE_ENDIAN
    for i, p in enumerate(payloads):
        at, mask = split(w, p) if fast and type(p) is bytes else (-1, -1)
        if at >= 0:
            pb = cls()
            try:
                pb.ParseFromString(p[:at])
            except DecodeError:
                at = -1
            else:
                h = pb.header
                stamp = h.stamp_ns
                if pb.covariance or pb.HasField("mask") or mask > full_mask or stamp < 0:
                    at = -1
        if at < 0:
            slow.append(i)
            flat.extend(zero_values)
            covs.append(zero_cov)
            continue
        stamps[i] = stamp
        seqs[i] = h.seq
        clocks[i] = h.clock
        frame_ids[i] = h.frame_id
        source_ids[i] = h.source_id
        masks[i] = full_mask if mask < 0 else mask
        flat.extend(values_of(pb))
        start = at + cov_at
        covs.append(p[start : start + nbytes])
    values = np.array(flat, dtype=np.float64).reshape(n, vsize)
    cov = np.frombuffer(b"".join(covs), _F8).reshape(n, w.size)
    if n:
        upper, lower, diag = _TRIANGLES[w.dim]
        ok = (
            np.isfinite(cov.sum(axis=1))
            & (cov[:, upper] == cov[:, lower]).all(axis=1)
            & (cov[:, diag].min(axis=1) >= 0.0)
            & (np.abs(values).max(axis=1) < _SAFE_MAGNITUDE)
        )
        if kind is MessageKind.POSE3D:
            qw, qx, qy, qz = values[:, 3], values[:, 4], values[:, 5], values[:, 6]
            # the per-message test's own expression, in the same order: the same doubles
            ok &= np.abs(qw * qw + qx * qx + qy * qy + qz * qz - 1.0) < 2e-12
        ok[slow] = False
        redo = np.flatnonzero(~ok).tolist()
        if redo:
            cov = cov.copy()
            for i in redo:
                try:
                    m = decode(kind, payloads[i])
                except MessageError as err:
                    errors[i] = err
                    values[i] = 0.0
                    cov[i] = 0.0
                    continue
                stamps[i], seqs[i], masks[i], clocks[i] = m.stamp_ns, m.seq, m.mask, m.clock
                frame_ids[i], source_ids[i] = m.frame_id, m.source_id
                values[i] = m.values
                cov[i] = m.covariance.reshape(-1)
            cov.flags.writeable = False
    values.flags.writeable = False
    return DecodedRows(
        stamps,
        seqs,
        masks,
        clocks,
        values,
        cov.reshape(n, w.dim, w.dim),
        frame_ids,
        source_ids,
        errors,
    )
