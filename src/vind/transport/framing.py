"""The wire format of a data message: four ZeroMQ frames.

====  ==============================================================================
0     topic, UTF-8, terminated by one NUL byte (``b"imu0\\0"``): a subscription to
      ``b"imu0\\0"`` cannot match ``imu0_raw``, and the receiver also checks equality
1     full protobuf name of the payload's type (``b"vind.v1.Pose2D"``)
2     payload: the serialized protobuf message (its ``header.seq`` equals the seq below)
3     publisher frame: ``seq`` (u64 big-endian), ``instance`` (u64 big-endian), node name
      (UTF-8). ``seq`` counts per publisher and topic from 0; ``instance`` is random per
      node start, so a restarted publisher is a new sequence, not a gap
====  ==============================================================================

The sequence number travels in frame 3 as well as in the header so that every receiver, tools
included, counts gaps without decoding the payload.
"""

from __future__ import annotations

import re
import struct
from typing import NamedTuple

from vind.errors import TransportError

__all__ = [
    "FRAME_COUNT",
    "PUBLISHER_FRAME",
    "TOPIC_MAX_BYTES",
    "RawMessage",
    "check_node_name",
    "check_topic",
    "publisher_frame",
    "split_publisher_frame",
    "topic_frame",
]

FRAME_COUNT = 4
TOPIC_MAX_BYTES = 200
#: seq, instance; followed by the node name.
PUBLISHER_FRAME = struct.Struct(">QQ")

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
    """Frame 0 of a topic (also the SUB filter): the UTF-8 name and a NUL."""
    return check_topic(topic).encode() + b"\0"


def publisher_frame(seq: int, instance: int, name: bytes) -> bytes:
    """Frame 3."""
    return PUBLISHER_FRAME.pack(seq, instance) + name


def split_publisher_frame(frame: bytes) -> tuple[int, int, str]:
    """(seq, instance, node name) of frame 3 (``TransportError`` if too short or not UTF-8)."""
    if len(frame) < PUBLISHER_FRAME.size:
        raise TransportError(
            f"publisher frame: expected at least {PUBLISHER_FRAME.size} bytes, got {len(frame)}"
        )
    seq, instance = PUBLISHER_FRAME.unpack_from(frame)
    try:
        name = frame[PUBLISHER_FRAME.size :].decode()
    except UnicodeDecodeError as err:
        raise TransportError(f"publisher frame: node name is not UTF-8: {err}") from err
    return seq, instance, name
