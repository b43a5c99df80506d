"""Decoding any topic through the schemas the directory keeps (for tools)."""

from __future__ import annotations

import hashlib
import time
from collections.abc import Mapping

from google.protobuf.message import Message

from vind.errors import MessageError
from vind.msg import message_class_from_schema
from vind.transport.client import DirectoryClient
from vind.transport.framing import RawMessage

__all__ = ["SchemaDecoder"]

#: A type the directory did not know is asked for again at most this often: tools look a
#: schema up per message, and an unknown type must not cost a directory request each time.
RETRY_UNKNOWN_S = 1.0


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
        #: type -> (its schema, its class): the last class built, found without hashing
        self._last: dict[str, tuple[bytes, type[Message]]] = {}
        self._asked: dict[str, float] = {}  # unknown type -> when the directory was asked

    def add(self, message_type: str, schema: bytes) -> None:
        self._schemas[message_type] = schema

    def schema(self, message_type: str) -> bytes | None:
        """The serialized ``FileDescriptorSet`` of a type (fetched from the directory when
        not known yet; None if no one knows it)."""
        schema = self._schemas.get(message_type)
        if schema is None and self._client is not None:
            now = time.monotonic()
            if now - self._asked.get(message_type, -RETRY_UNKNOWN_S) >= RETRY_UNKNOWN_S:
                self._asked[message_type] = now
                self._schemas.update(self._client.schemas())
                schema = self._schemas.get(message_type)
        return schema

    def message_class(self, message_type: str) -> type[Message]:
        """The class of a type (``MessageError`` if no schema is known for it)."""
        schema = self.schema(message_type)
        if schema is None:
            raise MessageError(f"no schema of {message_type!r} known (nor at the directory)")
        last = self._last.get(message_type)
        if last is not None and last[0] is schema:
            return last[1]
        key = (message_type, hashlib.blake2b(schema, digest_size=16).digest())
        cls = self._classes.get(key)
        if cls is None:
            cls = message_class_from_schema(schema, message_type)
            self._classes[key] = cls
        self._last[message_type] = (schema, cls)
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
