"""Message types on the wire: from a ``MessageKind`` or protobuf class to name, decoder, schema.

Decoding goes through :mod:`vind.msg`, which validates: sensor kinds become
:class:`~vind.msg.SensorMessage`, ``vind.v1.Estimate`` becomes :class:`~vind.msg.EstimateData`,
and other ``vind.v1`` types (``NodeStatus``, ``Header``) are parsed protobuf messages.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from google.protobuf.message import DecodeError, Message

from vind.errors import MessageError, TransportError
from vind.msg import (
    MessageKind,
    decode_estimate,
    kind_from_name,
    message_class,
    schema_of,
    sensor_decoder,
)

__all__ = ["KindOrType", "MessageType", "message_type"]

#: What publishers and subscriptions accept as a type: a sensor kind, a generated class of
#: ``vind.v1`` or its full name.
KindOrType = MessageKind | type[Message] | str


def _parse(cls: type[Message], payload: bytes) -> Message:
    msg = cls()
    try:
        msg.ParseFromString(payload)
    except DecodeError as err:
        name = cls.DESCRIPTOR.full_name
        raise MessageError(f"{name}: cannot parse {len(payload)} bytes: {err}") from err
    return msg


def _seq_attr(obj: Any) -> int:
    return int(obj.seq)


def _seq_header(obj: Any) -> int:
    return int(obj.header.seq)


@dataclass(frozen=True, slots=True)
class MessageType:
    """A message type as the transport handles it.

    Attributes:
        name: full protobuf name (``vind.v1.Pose2D``).
        cls: the generated class.
        kind: the sensor kind, or None for other types.
        decode: payload bytes → validated value (raises ``MessageError``).
        seq_of: the header sequence number of a decoded value.
        frame: ``name`` encoded (frame 1 of the wire format).
    """

    name: str
    cls: type[Message]
    kind: MessageKind | None
    decode: Callable[[bytes], object]
    seq_of: Callable[[Any], int]
    frame: bytes = field(repr=False)

    def schema_bytes(self) -> bytes:
        """Serialized ``FileDescriptorSet`` of the type (what the directory keeps)."""
        return _schema(self.cls)


_SCHEMAS: dict[str, bytes] = {}


def _schema(cls: type[Message]) -> bytes:
    name = cls.DESCRIPTOR.full_name
    schema = _SCHEMAS.get(name)
    if schema is None:
        schema = _SCHEMAS[name] = schema_of(cls)
    return schema


@functools.cache
def _by_name(name: str) -> MessageType:
    try:
        cls = message_class(name)
    except MessageError as err:
        raise TransportError(str(err)) from err
    kind: MessageKind | None
    try:
        kind = kind_from_name(name)
    except ValueError:
        kind = None
    decoder: Callable[[bytes], object]
    seq_of: Callable[[Any], int]
    if kind is not None:
        decoder = sensor_decoder(kind)
        seq_of = _seq_attr
    elif name == "vind.v1.Estimate":
        decoder = decode_estimate
        seq_of = _seq_attr
    else:
        decoder = functools.partial(_parse, cls)
        seq_of = _seq_header if "header" in cls.DESCRIPTOR.fields_by_name else (lambda _m: -1)
    return MessageType(name, cls, kind, decoder, seq_of, name.encode())


def message_type(kind_or_type: KindOrType | MessageType) -> MessageType:
    """Resolve a ``MessageKind``, generated class or full name (``TransportError`` if unknown)."""
    if isinstance(kind_or_type, MessageType):
        return kind_or_type
    if isinstance(kind_or_type, MessageKind):
        return _by_name(kind_or_type.full_name)
    if isinstance(kind_or_type, str):
        return _by_name(kind_or_type)
    if isinstance(kind_or_type, type) and issubclass(kind_or_type, Message):
        return _by_name(kind_or_type.DESCRIPTOR.full_name)
    raise TransportError(
        f"message type: expected a MessageKind, a vind.v1 class or its full name, "
        f"got {kind_or_type!r}"
    )
