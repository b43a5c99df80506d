"""Sensor messages to and from their generated protobuf classes (``vind.v1.sensor_pb2``).

Which protobuf field holds which value comes from the layout table
(:attr:`vind.layouts.MessageLayout.value_fields`); what a valid message is, from
:func:`vind.msg.message.validate_rows`.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Sequence
from typing import Any, Union

import numpy as np

from vind.errors import MessageError
from vind.layouts import MESSAGE_LAYOUTS, MessageKind, MessageLayout
from vind.msg.message import SensorMessage, _readonly, checked_values, new_message
from vind.v1 import sensor_pb2

__all__ = [
    "SensorProto",
    "from_proto",
    "proto_class",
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
    sensor_pb2.Range,
]

_PROTO_CLASSES: dict[MessageKind, type[SensorProto]] = {
    kind: getattr(sensor_pb2, kind.value) for kind in MessageKind
}
_KIND_OF_CLASS: dict[type, MessageKind] = {cls: kind for kind, cls in _PROTO_CLASSES.items()}


def proto_class(kind: MessageKind) -> type[SensorProto]:
    """The generated protobuf class of a message kind."""
    return _PROTO_CLASSES[kind]


# --- the value fields, from the table ---------------------------------------------------------


def _groups(layout: MessageLayout) -> list[tuple[str, tuple[str, ...]]]:
    """The value fields as runs of the same parent message (``""``: top-level fields)."""
    out: list[tuple[str, list[str]]] = []
    for path in layout.value_fields:
        parent, _, leaf = path.rpartition(".")
        if out and out[-1][0] == parent:
            out[-1][1].append(leaf)
        else:
            out.append((parent, [leaf]))
    return [(p, tuple(leaves)) for p, leaves in out]


def _tuple_getter(names: tuple[str, ...]) -> Callable[[Any], tuple[Any, ...]]:
    get: Callable[[Any], Any] = operator.attrgetter(*names)
    if len(names) == 1:
        return lambda pb: (get(pb),)
    return get


def values_getter(kind: MessageKind) -> Callable[[SensorProto], Sequence[float]]:
    """Reads the kind's values off a protobuf message (a field run of one sub-message is read
    through the sub-message taken once; an optional sub-message absent reads as NaN)."""
    layout = MESSAGE_LAYOUTS[kind]
    optional = {
        layout.value_fields[layout.value_names.index(n)].rpartition(".")[0]
        for n in layout.optional_values
    }
    parts: list[Callable[[Any], tuple[Any, ...]]] = []
    for parent, leaves in _groups(layout):
        leaf_get = _tuple_getter(leaves)
        if not parent:
            parts.append(leaf_get)
        elif parent in optional:
            nan = (math.nan,) * len(leaves)
            sub = operator.attrgetter(parent)

            def get_optional(
                pb: Any, p: str = parent, g: Any = leaf_get, s: Any = sub, none: Any = nan
            ) -> tuple[Any, ...]:
                return g(s(pb)) if pb.HasField(p) else none  # type: ignore[no-any-return]

            parts.append(get_optional)
        else:
            sub = operator.attrgetter(parent)

            def get_part(pb: Any, g: Any = leaf_get, s: Any = sub) -> tuple[Any, ...]:
                return g(s(pb))  # type: ignore[no-any-return]

            parts.append(get_part)
    if len(parts) == 1:
        return parts[0]
    if len(parts) == 2:
        a, b = parts
        return lambda pb: a(pb) + b(pb)
    return lambda pb: sum((p(pb) for p in parts), ())


def values_setter(kind: MessageKind) -> Callable[[SensorProto, Sequence[float]], None]:
    """Writes the kind's values into a protobuf message (integer fields as int; an optional
    sub-message whose values are NaN is left absent)."""
    layout = MESSAGE_LAYOUTS[kind]
    integer = {layout.value_fields[layout.value_names.index(n)] for n in layout.integer_values}
    optional = {
        layout.value_fields[layout.value_names.index(n)].rpartition(".")[0]
        for n in layout.optional_values
    }
    plan: list[tuple[str, tuple[str, ...], int, tuple[bool, ...]]] = []
    at = 0
    for parent, leaves in _groups(layout):
        ints = tuple((f"{parent}.{leaf}" if parent else leaf) in integer for leaf in leaves)
        plan.append((parent, leaves, at, ints))
        at += len(leaves)

    def set_values(pb: SensorProto, v: Sequence[float]) -> None:
        for parent, leaves, start, ints in plan:
            if parent and parent in optional and math.isnan(v[start]):  # not given
                pb.ClearField(parent)  # type: ignore[arg-type]
                continue
            target = getattr(pb, parent) if parent else pb
            for k, leaf in enumerate(leaves):
                x = v[start + k]
                setattr(target, leaf, int(x) if ints[k] else x)

    return set_values


_VALUES_OF = {kind: values_getter(kind) for kind in MessageKind}
_SET_VALUES = {kind: values_setter(kind) for kind in MessageKind}


def _kind_of(pb: object) -> MessageKind:
    kind = _KIND_OF_CLASS.get(type(pb))
    if kind is None:
        raise MessageError(
            f"expected one of the {len(_PROTO_CLASSES)} sensor messages, got {type(pb).__name__}"
        )
    return kind


def _covariance_of(kind: MessageKind, pb: SensorProto) -> list[float]:
    cov = pb.covariance[:]
    dim = MESSAGE_LAYOUTS[kind].dim
    if len(cov) != dim * dim:
        raise MessageError(
            f"{kind.value}.covariance: expected {dim * dim} values (row-major {dim}x{dim}), "
            f"got {len(cov)}"
        )
    return cov


def validate_proto(pb: SensorProto) -> None:
    """Validate a received protobuf sensor message in place; raises MessageError."""
    kind = _kind_of(pb)
    spec = MESSAGE_LAYOUTS[kind]
    mask = pb.mask if pb.HasField("mask") else spec.full_mask
    cov = _covariance_of(kind, pb)
    checked_values(kind, pb.header.stamp_ns, _VALUES_OF[kind](pb), cov, mask)


def from_proto(pb: SensorProto) -> SensorMessage:
    """Validated numpy view of a protobuf sensor message; raises MessageError."""
    kind = _kind_of(pb)
    spec = MESSAGE_LAYOUTS[kind]
    mask = pb.mask if pb.HasField("mask") else spec.full_mask
    h = pb.header
    cov = _covariance_of(kind, pb)
    values = checked_values(kind, h.stamp_ns, _VALUES_OF[kind](pb), cov, mask)
    return new_message(
        kind,
        h.stamp_ns,
        _readonly(np.array(values, dtype=np.float64)),
        _readonly(np.array(cov, dtype=np.float64).reshape(spec.dim, spec.dim)),
        mask,
        h.frame_id,
        h.source_id,
        h.seq,
        h.clock,
    )


def head(m: SensorMessage, seq: int) -> SensorProto:
    """The message's protobuf form without covariance and mask."""
    pb = _PROTO_CLASSES[m.kind]()
    h = pb.header
    h.stamp_ns = m.stamp_ns
    h.frame_id = m.frame_id
    h.source_id = m.source_id
    h.seq = seq
    h.clock = m.clock  # type: ignore[assignment]
    _SET_VALUES[m.kind](pb, m.values.tolist())
    return pb


def to_proto(m: SensorMessage) -> SensorProto:
    """Protobuf form of a :class:`SensorMessage` (already validated when built)."""
    pb = head(m, m.seq)
    pb.covariance.extend(m.covariance.reshape(-1).tolist())
    if m.mask != MESSAGE_LAYOUTS[m.kind].full_mask:
        pb.mask = m.mask
    return pb
