"""Message types by name, their schemas, and the protobuf backend check.

The directory service stores each message type's schema as a serialized
``FileDescriptorSet`` so that tools can decode any topic without generated code.
"""

from __future__ import annotations

from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.internal import api_implementation
from google.protobuf.message import DecodeError, Message

from vind.errors import MessageError
from vind.v1 import estimate_pb2, header_pb2, sensor_pb2

__all__ = [
    "MESSAGE_TYPES",
    "message_class",
    "message_class_from_schema",
    "parse_with_schema",
    "protobuf_backend",
    "require_fast_backend",
    "schema_of",
]

#: Every top-level message type of ``vind.v1``, by full name.
MESSAGE_TYPES: dict[str, type[Message]] = {
    cls.DESCRIPTOR.full_name: cls
    for module in (header_pb2, sensor_pb2, estimate_pb2)
    for cls in (getattr(module, n) for n in module.DESCRIPTOR.message_types_by_name)
}


def message_class(full_name: str) -> type[Message]:
    """Generated class of a ``vind.v1`` type by full name (``MessageError`` if unknown)."""
    try:
        return MESSAGE_TYPES[full_name]
    except KeyError:
        raise MessageError(
            f"unknown message type {full_name!r}; "
            f"expected one of {', '.join(sorted(MESSAGE_TYPES))}"
        ) from None


def _collect(fd: Any, seen: dict[str, Any]) -> None:  # a FileDescriptor of any backend
    if fd.name in seen:
        return
    for dep in fd.dependencies:
        _collect(dep, seen)
    seen[fd.name] = fd


def schema_of(message_type: type[Message]) -> bytes:
    """Serialized ``FileDescriptorSet`` holding a message type's file and all its dependencies."""
    descriptor = message_type.DESCRIPTOR
    files: dict[str, Any] = {}
    _collect(descriptor.file, files)
    fds = descriptor_pb2.FileDescriptorSet()
    for fd in files.values():
        proto = fds.file.add()
        fd.CopyToProto(proto)
    return fds.SerializeToString()


def message_class_from_schema(schema: bytes, full_name: str) -> type[Message]:
    """A message class built from a ``FileDescriptorSet`` (no generated code needed)."""
    fds = descriptor_pb2.FileDescriptorSet()
    try:
        fds.ParseFromString(schema)
    except DecodeError as err:
        raise MessageError(f"schema of {full_name}: not a FileDescriptorSet: {err}") from err
    pool = descriptor_pool.DescriptorPool()
    for fdp in fds.file:
        pool.Add(fdp)
    try:
        desc = pool.FindMessageTypeByName(full_name)
    except KeyError:
        raise MessageError(f"schema does not define message type {full_name!r}") from None
    return message_factory.GetMessageClass(desc)


def parse_with_schema(schema: bytes, full_name: str, payload: bytes) -> Message:
    """Decode a payload with a schema from the directory; raises MessageError."""
    msg = message_class_from_schema(schema, full_name)()
    try:
        msg.ParseFromString(payload)
    except DecodeError as err:
        raise MessageError(f"{full_name}: cannot parse {len(payload)} bytes: {err}") from err
    return msg


def protobuf_backend() -> str:
    """The protobuf implementation in use: ``upb`` (fast), ``cpp`` or ``python`` (slow)."""
    return str(api_implementation.Type())


def require_fast_backend() -> None:
    """Raise ``MessageError`` if protobuf runs its pure-Python backend (about 100× slower)."""
    backend = protobuf_backend()
    if backend == "python":
        raise MessageError(
            "protobuf uses its pure-Python backend (about 100x slower); expected 'upb'. "
            "Unset PROTOCOL_BUFFERS_PYTHON_IMPLEMENTATION or install a protobuf wheel."
        )
