"""Messages read through the directory's schemas: field summaries, and decoded messages as
plain data (:func:`message_to_dict`, JSON-ready) and as text (:func:`format_message`, YAML-like).
No generated code is needed for the types on the wire.
"""

from __future__ import annotations

import base64
import json
import math
from dataclasses import dataclass
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool
from google.protobuf.descriptor import FieldDescriptor
from google.protobuf.message import Message

from vind.errors import MessageError

__all__ = ["FieldSummary", "format_message", "message_to_dict", "schema_fields"]

# --- schemas ----------------------------------------------------------------------------------

_TYPE_NAMES: dict[int, str] = {
    FieldDescriptor.TYPE_DOUBLE: "double",
    FieldDescriptor.TYPE_FLOAT: "float",
    FieldDescriptor.TYPE_INT64: "int64",
    FieldDescriptor.TYPE_UINT64: "uint64",
    FieldDescriptor.TYPE_INT32: "int32",
    FieldDescriptor.TYPE_FIXED64: "fixed64",
    FieldDescriptor.TYPE_FIXED32: "fixed32",
    FieldDescriptor.TYPE_BOOL: "bool",
    FieldDescriptor.TYPE_STRING: "string",
    FieldDescriptor.TYPE_GROUP: "group",
    FieldDescriptor.TYPE_MESSAGE: "message",
    FieldDescriptor.TYPE_BYTES: "bytes",
    FieldDescriptor.TYPE_UINT32: "uint32",
    FieldDescriptor.TYPE_ENUM: "enum",
    FieldDescriptor.TYPE_SFIXED32: "sfixed32",
    FieldDescriptor.TYPE_SFIXED64: "sfixed64",
    FieldDescriptor.TYPE_SINT32: "sint32",
    FieldDescriptor.TYPE_SINT64: "sint64",
}
_MAX_DEPTH = 6


def _repeated(fd: Any) -> bool:  # a FieldDescriptor of any backend
    flag = getattr(fd, "is_repeated", None)  # protobuf ≥ 6.31; ``label`` is deprecated
    if flag is not None:
        return bool(flag)
    return bool(fd.label == FieldDescriptor.LABEL_REPEATED)


def _is_map(fd: Any) -> bool:
    mt = fd.message_type
    return mt is not None and bool(mt.GetOptions().map_entry)


@dataclass(frozen=True, slots=True)
class FieldSummary:
    """One field of a schema, nested messages flattened to dotted paths.

    Attributes:
        path: ``header.stamp_ns``, ``covariance``...
        type: the protobuf type: ``double``, ``string``, ``vind.v1.Header`` (a message field,
            followed by its own fields), ``enum vind.v1.Health``...
        repeated: a list; optional: proto3 ``optional`` (has presence).
    """

    path: str
    type: str
    repeated: bool = False
    optional: bool = False

    def __str__(self) -> str:
        t = f"{self.type}[]" if self.repeated else self.type
        return f"{self.path}: {t}{' (optional)' if self.optional else ''}"


def _descriptor_of(schema: bytes, type_name: str) -> Any:  # a Descriptor
    fds = descriptor_pb2.FileDescriptorSet()
    try:
        fds.ParseFromString(schema)
    except Exception as err:  # DecodeError of whichever backend
        raise MessageError(f"schema of {type_name}: not a FileDescriptorSet: {err}") from err
    pool = descriptor_pool.DescriptorPool()
    for fdp in fds.file:
        pool.Add(fdp)
    try:
        return pool.FindMessageTypeByName(type_name)
    except KeyError:
        raise MessageError(f"schema does not define message type {type_name!r}") from None


def schema_fields(schema: bytes, type_name: str) -> tuple[FieldSummary, ...]:
    """The fields of ``type_name`` as its schema (a ``FileDescriptorSet``) defines them.

    Nested messages are listed as a line of their own followed by their fields (dotted paths);
    repeated and recursive messages are not expanded. Raises ``MessageError``.
    """
    out: list[FieldSummary] = []

    def walk(desc: Any, prefix: str, seen: tuple[str, ...]) -> None:
        for fd in desc.fields:
            path = f"{prefix}{fd.name}"
            repeated = _repeated(fd)
            optional = bool(fd.has_presence) and fd.message_type is None and not repeated
            if _is_map(fd):
                k, v = (
                    fd.message_type.fields_by_name["key"],
                    fd.message_type.fields_by_name["value"],
                )
                out.append(FieldSummary(path, f"map<{_type_of(k)}, {_type_of(v)}>"))
                continue
            out.append(FieldSummary(path, _type_of(fd), repeated, optional))
            mt = fd.message_type
            if (
                mt is not None
                and not repeated
                and mt.full_name not in seen
                and len(seen) < _MAX_DEPTH
            ):
                walk(mt, path + ".", (*seen, mt.full_name))

    desc = _descriptor_of(schema, type_name)
    walk(desc, "", (desc.full_name,))
    return tuple(out)


def _type_of(fd: Any) -> str:
    if fd.message_type is not None:
        return str(fd.message_type.full_name)
    if fd.enum_type is not None:
        return f"enum {fd.enum_type.full_name}"
    return _TYPE_NAMES.get(fd.type, f"type {fd.type}")


# --- decoded messages as data and text --------------------------------------------------------


def _float(x: float) -> float | str:
    if math.isfinite(x):
        return x
    return "NaN" if math.isnan(x) else ("Infinity" if x > 0 else "-Infinity")


def _scalar(fd: Any, value: Any) -> Any:
    t = fd.type
    if t in (FieldDescriptor.TYPE_DOUBLE, FieldDescriptor.TYPE_FLOAT):
        return _float(float(value))
    if t == FieldDescriptor.TYPE_ENUM:
        ev = fd.enum_type.values_by_number.get(int(value))
        return ev.name if ev is not None else int(value)
    if t == FieldDescriptor.TYPE_BYTES:
        return base64.b64encode(bytes(value)).decode()
    if t == FieldDescriptor.TYPE_MESSAGE:
        return message_to_dict(value)
    return value


def message_to_dict(msg: Message) -> dict[str, Any]:
    """A decoded message as plain data for JSON or text (every field, in schema order).

    Like protobuf's JSON mapping, except that 64-bit integers stay integers (``stamp_ns``),
    enums are their names, bytes are base64, and non-finite floats are the strings ``NaN``,
    ``Infinity``, ``-Infinity``. Fields with presence (sub-messages, ``optional``) appear only
    when set; other scalars always appear, with their default.
    """
    out: dict[str, Any] = {}
    fields: Any = msg.DESCRIPTOR.fields
    for fd in fields:
        value = getattr(msg, fd.name)
        if _is_map(fd):
            vfd = fd.message_type.fields_by_name["value"]
            out[fd.name] = {str(k): _scalar(vfd, v) for k, v in value.items()}
        elif _repeated(fd):
            out[fd.name] = [_scalar(fd, v) for v in value]
        elif fd.has_presence and not msg.HasField(fd.name):
            continue
        else:
            out[fd.name] = _scalar(fd, value)
    return out


def _text_scalar(value: Any) -> str:
    if isinstance(value, str):
        return _quote(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def _quote(s: str) -> str:
    return json.dumps(s, ensure_ascii=False)


def _text_lines(d: dict[str, Any], indent: str, lines: list[str]) -> None:
    for key, value in d.items():
        if isinstance(value, dict):
            if value:
                lines.append(f"{indent}{key}:")
                _text_lines(value, indent + "  ", lines)
            else:
                lines.append(f"{indent}{key}: {{}}")
        elif isinstance(value, list):
            if value and isinstance(value[0], dict):
                lines.append(f"{indent}{key}:")
                for item in value:
                    sub: list[str] = []
                    _text_lines(item, indent + "    ", sub)
                    if sub:
                        sub[0] = f"{indent}  - " + sub[0][len(indent) + 4 :]
                    lines.extend(sub or [f"{indent}  - {{}}"])
            else:
                lines.append(f"{indent}{key}: [{', '.join(map(_text_scalar, value))}]")
        else:
            lines.append(f"{indent}{key}: {_text_scalar(value)}")


def format_message(msg: Message | dict[str, Any]) -> str:
    """A decoded message as indented ``key: value`` text (YAML-like, what ``echo`` prints)."""
    d = message_to_dict(msg) if isinstance(msg, Message) else msg
    lines: list[str] = []
    _text_lines(d, "", lines)
    return "\n".join(lines)
