"""Publishers: one XPUB socket per topic, bound; subscribers connect to it.

A publisher stamps its own sequence number (from 0, per topic) into the header and into the
publisher frame, encodes and sends without blocking: over its high-water mark ZeroMQ drops the
message for that subscriber, and the subscriber counts the gap. The XPUB socket also lets the
publisher count its subscribers (``subscriber_count``, ``wait_for_subscribers``) for the cases
where the first messages must not be lost (replay into a filter).
"""

from __future__ import annotations

import dataclasses
import logging
import struct
import time
import types
from collections.abc import Callable

import zmq
import zmq.backend
from google.protobuf.message import Message

from vind.errors import MessageError, ReceiveTimeout, TransportError
from vind.msg import EstimateData, SensorEncoder, SensorMessage, encode_estimate
from vind.transport.codec import KindOrType, MessageType, message_type
from vind.transport.framing import META, check_node_name, message_prefix, topic_frame
from vind.transport.options import TransportOptions
from vind.transport.security import CurveContext
from vind.transport.sockets import bind, bind_address, configure, connectable
from vind.transport.stats import StreamStats

__all__ = ["Publisher"]

log = logging.getLogger(__name__)
_SEQ = struct.Struct(">Q")
# a plain int: zmq.NOBLOCK is an enum member, and turning it into the int the C call takes
# is Python work on every send of the hot path
_NOBLOCK = int(zmq.NOBLOCK)
_BACKEND_SEND = zmq.backend.Socket.send


class Publisher:
    """Publishes one topic with one message type.

    Args:
        context: the ``zmq.Context``.
        topic: the topic (letters, digits, ``_ . / : -``).
        kind_or_type: a ``MessageKind``, a ``vind.v1`` class or its full name.
        node: name of the publishing node (goes into every message's publisher frame).
        instance: the node's instance number (random per start).
        options: transport options (kind, bind host, HWM, heartbeats, linger).
        hwm: high-water mark of this stream; None → ``options.hwm_of(topic)``.
        security: CURVE context: the socket becomes a CURVE server admitting ``allowed``.
        allowed: node names allowed to subscribe (None: any known key); secure mode only.
        address: bind address; None → chosen from ``options`` (random port / ipc name).

    Not thread-safe: publish from one thread at a time.
    """

    def __init__(
        self,
        context: zmq.Context[zmq.Socket[bytes]],
        topic: str,
        kind_or_type: KindOrType | MessageType,
        *,
        node: str,
        instance: int,
        options: TransportOptions | None = None,
        hwm: int | None = None,
        security: CurveContext | None = None,
        allowed: frozenset[str] | None = None,
        address: str | None = None,
    ) -> None:
        self.options = options or TransportOptions()
        self.topic = topic
        self.type = message_type(kind_or_type)
        self.node = check_node_name(node)
        self.instance = instance
        self.hwm = hwm if hwm is not None else self.options.hwm_of(topic)
        self.secure = security is not None and self.options.kind != "inproc"
        self._topic_frame = topic_frame(topic)
        self._prefix = message_prefix(topic, self.type.name)
        name = node.encode()
        # the metadata after seq: instance, name length, name
        self._tail = META.pack(0, instance, len(name))[8:] + name
        self._pack_seq = _SEQ.pack
        # bytes of the frame but the payload (stats)
        self._frames_bytes = len(self._prefix) + 8 + len(self._tail)
        kind = self.type.kind
        self._encoder = None if kind is None else SensorEncoder(kind)
        self._seq = 0
        self._subscribers = 0
        self.stats = StreamStats(topic, self.type.name, outgoing=True)
        sock = context.socket(zmq.XPUB)
        try:
            configure(sock, self.options, hwm=self.hwm)
            sock.setsockopt(zmq.XPUB_VERBOSER, 1)
            if security is not None:
                security.make_server(sock, f"topic {topic!r} of {node}", allowed)
            bound = bind(sock, address or bind_address(self.options, node, topic, instance))
        except BaseException:
            sock.close(0)
            raise
        self._sock: zmq.Socket[bytes] | None = sock
        # the Cython send itself: pyzmq's Socket.send is a Python wrapper (routing ids, groups,
        # copy thresholds) whose work a publisher of single small frames never needs
        self._send: Callable[[bytes, int], object] = types.MethodType(_BACKEND_SEND, sock)
        #: where subscribers connect (wildcard host replaced by the advertised host).
        self.endpoint = connectable(bound, self.options)

    # --- sending ------------------------------------------------------------------------------

    @property
    def seq(self) -> int:
        """Sequence number of the next message."""
        return self._seq

    def publish(self, message: SensorMessage | EstimateData) -> int:
        """Stamp the sequence number, encode and send; returns the seq used.

        Raises:
            MessageError: the message is not of this publisher's type.
        """
        seq = self._seq
        if isinstance(message, SensorMessage):
            encoder = self._encoder
            if encoder is None or message.kind is not encoder.kind:
                raise MessageError(
                    f"topic {self.topic!r} publishes {self.type.name}, got a {message.kind.value}"
                )
            payload = encoder.encode(message, seq)
            self.stats.last_stamp_ns = message.stamp_ns
        elif isinstance(message, EstimateData):
            if self.type.name != "vind.v1.Estimate":
                raise MessageError(
                    f"topic {self.topic!r} publishes {self.type.name}, got an Estimate"
                )
            payload = encode_estimate(dataclasses.replace(message, seq=seq))
            self.stats.last_stamp_ns = message.stamp_ns
        else:
            raise MessageError(
                f"publish: expected a SensorMessage or EstimateData, got {type(message).__name__}"
                " (use publish_raw for protobuf messages)"
            )
        self._emit(payload, seq)
        return seq

    def publish_raw(self, message: Message) -> int:
        """Send a protobuf message of this publisher's type (its ``header.seq`` is stamped)."""
        if message.DESCRIPTOR.full_name != self.type.name:
            raise MessageError(
                f"topic {self.topic!r} publishes {self.type.name}, "
                f"got a {message.DESCRIPTOR.full_name}"
            )
        seq = self._seq
        if "header" in message.DESCRIPTOR.fields_by_name:
            header = message.header  # type: ignore[attr-defined]
            header.seq = seq
            self.stats.last_stamp_ns = header.stamp_ns
        self._emit(message.SerializeToString(), seq)
        return seq

    def publish_payload(self, payload: bytes, seq: int | None = None) -> int:
        """Send already-serialized bytes (replay); the frame carries ``seq`` or the next one.

        The payload's own ``header.seq`` is left as it is: use it only for recorded messages
        whose header you do not want to touch.
        """
        used = self._seq if seq is None else seq
        self._emit(payload, used)
        return used

    def _emit(self, payload: bytes, seq: int) -> None:
        if self._sock is None:
            raise TransportError(f"publisher of {self.topic!r} is closed")
        try:
            self._send(b"".join((self._prefix, self._pack_seq(seq), self._tail, payload)), _NOBLOCK)
        except zmq.Again:  # XPUB does not block; be safe if a transport ever pushes back
            self.stats.dropped += 1
        except zmq.ZMQError as err:
            raise TransportError(f"cannot send on {self.topic!r} ({self.endpoint}): {err}") from err
        self._seq = seq + 1
        st = self.stats
        st.messages += 1
        st.bytes += len(payload) + self._frames_bytes

    # --- subscribers --------------------------------------------------------------------------

    def subscriber_count(self) -> int:
        """Subscribers of this topic now connected (reads pending (un)subscriptions)."""
        sock = self._sock
        if sock is None:
            return 0
        while True:
            try:
                event = sock.recv(zmq.NOBLOCK)
            except zmq.Again:
                return self._subscribers
            if event[1:] == self._topic_frame:
                if event[:1] == b"\x01":
                    self._subscribers += 1
                elif event[:1] == b"\x00":
                    self._subscribers = max(0, self._subscribers - 1)

    def wait_for_subscribers(self, count: int = 1, timeout_s: float = 5.0) -> None:
        """Block until at least ``count`` subscribers are connected (``ReceiveTimeout``)."""
        deadline = time.monotonic() + timeout_s
        sock = self._sock
        while self.subscriber_count() < count:
            left = deadline - time.monotonic()
            if left <= 0 or sock is None:
                raise ReceiveTimeout(
                    f"topic {self.topic!r}: {self._subscribers} subscriber(s) after "
                    f"{timeout_s} s, expected {count}"
                )
            sock.poll(max(1, round(min(left, 0.1) * 1000)), zmq.POLLIN)

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close(round(self.options.linger_s * 1000))
            self._sock = None

    @property
    def closed(self) -> bool:
        return self._sock is None

    def __repr__(self) -> str:
        return f"Publisher({self.topic!r}, {self.type.name}, {self.endpoint}, seq={self._seq})"
