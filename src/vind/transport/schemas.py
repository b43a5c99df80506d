"""Decoding any topic through the schemas the directory keeps (for tools)."""

from __future__ import annotations

import hashlib
from collections.abc import Mapping

from google.protobuf.message import Message

from vind.errors import MessageError
from vind.msg import message_class_from_schema
from vind.transport.client import DirectoryClient
from vind.transport.framing import RawMessage

__all__ = ["SchemaDecoder"]


class SchemaDecoder:
    """Decodes payloads of any type from its schema, without generated code.

    Classes built from schemas are cached (building one from a ``FileDescriptorSet`` costs far
    more than a parse). A type not yet known is fetched from the directory, if one is given.

    Args:
        client: a directory client to fetch unknown schemas from.
        schemas: schemas known already, by full type name.
    """

    def __init__(
        self, client: DirectoryClient | None = None, schemas: Mapping[str, bytes] | None = None
    ) -> None:
        self._client = client
        self._schemas: dict[str, bytes] = dict(schemas or {})
        self._classes: dict[tuple[str, bytes], type[Message]] = {}

    def add(self, message_type: str, schema: bytes) -> None:
        self._schemas[message_type] = schema

    def schema(self, message_type: str) -> bytes | None:
        """The serialized ``FileDescriptorSet`` of a type (fetched from the directory when
        not known yet; None if no one knows it)."""
        schema = self._schemas.get(message_type)
        if schema is None and self._client is not None:
            self._schemas.update(self._client.schemas())
            schema = self._schemas.get(message_type)
        return schema

    def message_class(self, message_type: str) -> type[Message]:
        """The class of a type (``MessageError`` if no schema is known for it)."""
        schema = self._schemas.get(message_type)
        if schema is None and self._client is not None:
            self._schemas.update(self._client.schemas())
            schema = self._schemas.get(message_type)
        if schema is None:
            raise MessageError(f"no schema of {message_type!r} known (nor at the directory)")
        key = (message_type, hashlib.blake2b(schema, digest_size=16).digest())
        cls = self._classes.get(key)
        if cls is None:
            cls = message_class_from_schema(schema, message_type)
            self._classes[key] = cls
        return cls

    def decode(self, message: RawMessage | tuple[str, bytes]) -> Message:
        """Decode a :class:`RawMessage` (or ``(type name, payload)``); raises MessageError."""
        if isinstance(message, RawMessage):
            type_name, payload = message.type_name, message.payload
        else:
            type_name, payload = message
        msg = self.message_class(type_name)()
        try:
            msg.ParseFromString(payload)
        except Exception as err:  # DecodeError of whichever backend
            raise MessageError(f"{type_name}: cannot parse {len(payload)} bytes: {err}") from err
        return msg
