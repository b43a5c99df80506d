"""Sensor messages to and from their generated protobuf classes (``vind.v1.sensor_pb2``).

Which protobuf field holds which value comes from the layout table
(:attr:`vind.layouts.MessageLayout.value_fields`); what a valid message is, from
:func:`vind.msg.message.validate_rows`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, Union

import numpy as np

from vind.errors import MessageError
from vind.layouts import MESSAGE_LAYOUTS, MessageKind, MessageLayout
from vind.msg.message import SensorMessage, _readonly, new_message
from vind.msg.validation import checked_values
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


def _optional_parents(layout: MessageLayout) -> set[str]:
    return {
        layout.value_fields[layout.value_names.index(n)].rpartition(".")[0]
        for n in layout.optional_values
    }


def _compile(name: str, source: str) -> Any:
    """A function compiled from generated source (the table's field paths written out, so a
    decoder reads the values with plain attribute accesses, as hand-written code would)."""
    namespace: dict[str, Any] = {"nan": math.nan, "isnan": math.isnan}
    exec(compile(source, f"<vind.msg.proto {name}>", "exec"), namespace)
    return namespace[name]


def values_getter(kind: MessageKind) -> Callable[[SensorProto], Sequence[float]]:
    """Reads the kind's values off a protobuf message, generated from the layout table: each
    sub-message is taken once; an optional sub-message that is absent reads as NaN."""
    layout = MESSAGE_LAYOUTS[kind]
    optional = _optional_parents(layout)
    lines = ["def get_values(pb):"]
    items: list[str] = []
    for k, (parent, leaves) in enumerate(_groups(layout)):
        if not parent:
            items.append("".join(f"pb.{leaf}, " for leaf in leaves))
            continue
        var = f"s{k}"
        if parent in optional:
            lines.append(f"    {var} = pb.{parent} if pb.HasField({parent!r}) else None")
            got = "".join(f"{var}.{leaf}, " for leaf in leaves)
            items.append(f"*(({got}) if {var} is not None else {('nan',) * len(leaves)}), ")
        else:
            lines.append(f"    {var} = pb.{parent}")
            items.append("".join(f"{var}.{leaf}, " for leaf in leaves))
    lines.append(f"    return ({''.join(items)})")
    source = "\n".join(lines).replace("('nan', 'nan', 'nan')", "(nan, nan, nan)") + "\n"
    return _compile("get_values", source)  # type: ignore[no-any-return]


def values_setter(kind: MessageKind) -> Callable[[SensorProto, Sequence[float]], None]:
    """Writes the kind's values into a protobuf message, generated from the layout table
    (integer fields as int; an optional sub-message whose values are NaN is left absent)."""
    layout = MESSAGE_LAYOUTS[kind]
    integer = {layout.value_fields[layout.value_names.index(n)] for n in layout.integer_values}
    optional = _optional_parents(layout)
    lines = ["def set_values(pb, v):"]
    at = 0
    for k, (parent, leaves) in enumerate(_groups(layout)):
        indent = "    "
        if parent in optional:
            lines.append(f"    if isnan(v[{at}]):")
            lines.append(f"        pb.ClearField({parent!r})")
            lines.append("    else:")
            indent = "        "
        target = "pb"
        if parent:
            target = f"s{k}"
            lines.append(f"{indent}{target} = pb.{parent}")
        for n, leaf in enumerate(leaves):
            path = f"{parent}.{leaf}" if parent else leaf
            value = f"v[{at + n}]"
            lines.append(
                f"{indent}{target}.{leaf} = {'int(' + value + ')' if path in integer else value}"
            )
        at += len(leaves)
    return _compile("set_values", "\n".join(lines) + "\n")  # type: ignore[no-any-return]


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
