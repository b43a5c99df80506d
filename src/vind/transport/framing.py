"""The wire format of a data message: one ZeroMQ frame.

=================  ===========================================================================
topic              UTF-8, terminated by one NUL byte (``b"imu0\\0"``): a SUB filter on
                   ``b"imu0\\0"`` cannot match ``imu0_raw``, and the receiver checks it again
type               full protobuf name of the payload's type (``b"vind.v1.Pose2D"``), then a NUL
seq                u64 big-endian: counts per publisher and topic from 0 (equals the payload's
                   ``header.seq``)
instance           u64 big-endian: random per node start, so a restarted publisher is a new
                   sequence, not a gap
name length        u8: length of the node name that follows
node name          UTF-8, 1-100 bytes
payload            the serialized protobuf message: the rest of the frame
=================  ===========================================================================

One frame, not one per part: pyzmq can only tell where a multipart message ends through a
``Frame`` object or a ``RCVMORE`` query, each costing more than reading a small frame, so
four frames cost four times one. The SUB prefix filter needs only the start of the frame.
A message of more than one frame is malformed: the receiver reads all its frames and
rejects it, so it cannot swallow the next message.

The sequence number travels in the metadata as well as in the header so that every receiver,
tools included, counts gaps without decoding the payload.
"""

from __future__ import annotations

import re
import struct
from typing import NamedTuple

from vind.errors import TransportError

__all__ = [
    "FRAME_COUNT",
    "META",
    "TOPIC_MAX_BYTES",
    "RawMessage",
    "check_node_name",
    "check_topic",
    "message_frame",
    "message_prefix",
    "publisher_meta",
    "split_message",
    "topic_frame",
]

FRAME_COUNT = 1
TOPIC_MAX_BYTES = 200
#: seq, instance, length of the node name; followed by the node name and the payload.
META = struct.Struct(">QQB")

_TOPIC_RE = re.compile(r"[A-Za-z0-9_./:\-]+")
_NAME_RE = re.compile(r"[A-Za-z0-9_.\-]+")


class RawMessage(NamedTuple):
    """One received message, not decoded: what the generic subscriber hands to tools.

    Attributes:
        topic: the topic.
        type_name: full protobuf name of the payload's type; decode it with the schema the
            directory keeps (:class:`~vind.transport.SchemaDecoder`).
        payload: the serialized message.
        seq: the publisher's sequence number.
        publisher: name of the publishing node (authenticated by CURVE in secure mode).
        instance: the publishing node's instance (random per start).
    """

    topic: str
    type_name: str
    payload: bytes
    seq: int
    publisher: str
    instance: int


def check_topic(topic: str) -> str:
    """Validate a topic name (``TransportError`` naming the problem); returns it."""
    if not isinstance(topic, str) or not topic:
        raise TransportError(f"topic: expected a non-empty name, got {topic!r}")
    if len(topic.encode()) > TOPIC_MAX_BYTES:
        raise TransportError(
            f"topic {topic[:40]!r}...: expected at most {TOPIC_MAX_BYTES} bytes, "
            f"got {len(topic.encode())}"
        )
    if not _TOPIC_RE.fullmatch(topic):
        raise TransportError(
            f"topic {topic!r}: expected letters, digits and _ . / : - only (no spaces or NUL)"
        )
    return topic


def check_node_name(name: str) -> str:
    """Validate a node name: letters, digits, ``_ . -`` (it names key files too)."""
    if not isinstance(name, str) or not _NAME_RE.fullmatch(name) or len(name) > 100:
        raise TransportError(f"node name {name!r}: expected 1-100 letters, digits, '_', '.' or '-'")
    return name


def topic_frame(topic: str) -> bytes:
    """The start of every message of a topic (also the SUB filter): the UTF-8 name and a NUL."""
    return check_topic(topic).encode() + b"\0"


def message_prefix(topic: str, type_name: str) -> bytes:
    """Topic and type, each NUL-terminated: how every message of a typed stream starts."""
    return topic_frame(topic) + type_name.encode() + b"\0"


def publisher_meta(seq: int, instance: int, name: bytes) -> bytes:
    """seq, instance, name length and node name (between the type and the payload)."""
    return META.pack(seq, instance, len(name)) + name


def message_frame(
    topic: str, type_name: str, payload: bytes, seq: int, instance: int, node: str
) -> bytes:
    """The whole frame of one message (what a publisher sends)."""
    return message_prefix(topic, type_name) + publisher_meta(seq, instance, node.encode()) + payload


def split_message(frame: bytes) -> RawMessage:
    """The parts of one message frame; ``TransportError`` naming what is malformed."""
    end = frame.find(b"\0")
    if end <= 0:
        raise TransportError(f"message of {len(frame)} bytes: no NUL-terminated topic")
    type_end = frame.find(b"\0", end + 1)
    if type_end <= end + 1:
        raise TransportError("message: no NUL-terminated type after the topic")
    at = type_end + 1
    if len(frame) < at + META.size:
        raise TransportError(
            f"message: metadata of {len(frame) - at} bytes, expected ≥ {META.size}"
        )
    seq, instance, n = META.unpack_from(frame, at)
    start = at + META.size
    if len(frame) < start + n:
        raise TransportError(f"message: node name of {n} bytes, only {len(frame) - start} left")
    try:
        topic = frame[:end].decode()
        type_name = frame[end + 1 : type_end].decode()
        name = frame[start : start + n].decode()
    except UnicodeDecodeError as err:
        raise TransportError(f"message: a name is not UTF-8: {err}") from err
    return RawMessage(topic, type_name, frame[start + n :], seq, name, instance)
