"""Subscribers: one SUB socket per publisher of a topic, connected to the publisher's endpoint.

One socket per publisher connection keeps the identity of every message: in secure mode the
socket pins the publisher's public key, so whatever it reads was sent by that node, and the
subscriber checks each message against the topic's publisher allow list. It also lets a dead
publisher's connection be closed for good instead of being retried for ever.

The receive path never raises on bad input: a message with the wrong frame count, topic, type or
publisher frame, or a payload that fails ``vind.msg`` validation, is rejected, counted
(``stats.rejected_malformed`` / ``stats.rejected_unauthorised``) and logged (rate-limited), and the
subscriber goes on. Gaps in each publisher's sequence numbers are counted in ``stats.lost``.
"""

from __future__ import annotations

import collections
import logging
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import zmq

from vind.errors import MessageError, ReceiveTimeout, SecurityError, TransportError
from vind.transport.codec import KindOrType, MessageType, message_type
from vind.transport.framing import FRAME_COUNT, PUBLISHER_FRAME, RawMessage, topic_frame
from vind.transport.options import TransportOptions
from vind.transport.records import PublisherEntry
from vind.transport.security import CurveContext
from vind.transport.sockets import configure, connect
from vind.transport.stats import StreamStats

__all__ = ["Connection", "Sink", "Subscriber"]

log = logging.getLogger(__name__)

#: Where a subscriber hands its messages.
Sink = Callable[[object], None]

_LOG_EVERY_S = 5.0
_SEQ_KEYS_MAX = 4096
_NOBLOCK = int(zmq.NOBLOCK)  # plain ints: flag enums are slow in the hot path
_POLLIN = int(zmq.POLLIN)
_EVENTS = zmq.EVENTS
_REJECTED = object()  # a message was read and rejected


@dataclass(slots=True)
class Connection:
    """One publisher connection of a subscriber.

    Attributes:
        endpoint: the publisher's endpoint.
        publisher: node name expected ("" if unknown: a connection made by hand, plain mode).
        instance: the node's instance (0 if unknown).
        authenticated: CURVE pinned the publisher's key.
        allowed: the policy allows ``publisher`` on this topic.
    """

    socket: zmq.Socket[bytes]
    endpoint: str
    publisher: str
    instance: int
    authenticated: bool
    allowed: bool
    name_bytes: bytes


class Subscriber:
    """Subscribes to one topic, from any number of publishers.

    Args:
        context: the ``zmq.Context``.
        topic: the topic.
        kind_or_type: the expected type (messages of another type are rejected) or None for
            the generic mode: any type, handed on as :class:`RawMessage`.
        options: transport options (HWM, heartbeats, reconnect intervals, linger, timeout).
        hwm: high-water mark of this stream per publisher; None → ``options.hwm_of(topic)``.
        latest_only: keep only the newest message: each read drains what is queued and
            hands on the newest only (the others count as ``stats.dropped``).
        security: CURVE context; connections pin the publisher's key and messages are checked
            against ``security.options.topic_publishers``.
        on_socket: called with ``(socket, added)`` when a connection is made or closed (a node
            uses it to poll the sockets).
    """

    def __init__(
        self,
        context: zmq.Context[zmq.Socket[bytes]],
        topic: str,
        kind_or_type: KindOrType | MessageType | None = None,
        *,
        options: TransportOptions | None = None,
        hwm: int | None = None,
        latest_only: bool = False,
        security: CurveContext | None = None,
        on_socket: Callable[[zmq.Socket[bytes], bool], None] | None = None,
    ) -> None:
        self._context = context
        self.options = options or TransportOptions()
        self.topic = topic
        self.type: MessageType | None = None if kind_or_type is None else message_type(kind_or_type)
        self.hwm = hwm if hwm is not None else self.options.hwm_of(topic)
        self.latest_only = latest_only
        self.security = security
        self.secure = security is not None
        self._on_socket = on_socket
        self._topic_frame = topic_frame(topic)
        self._type_frame = None if self.type is None else self.type.frame
        self._decode = None if self.type is None else self.type.decode
        self._seq_of = None if self.type is None else self.type.seq_of
        self.stats = StreamStats(topic, self.type.name if self.type else "", outgoing=False)
        self._conns: dict[zmq.Socket[bytes], Connection] = {}
        self._by_endpoint: dict[str, Connection] = {}
        self._last_seq: dict[bytes, int] = {}
        self._last_log = -_LOG_EVERY_S
        self._poller = zmq.Poller()
        self._buffer: collections.deque[object] = collections.deque()
        self._closed = False
        self._single: Connection | None = None
        self._unpack = PUBLISHER_FRAME.unpack_from

    # --- connections --------------------------------------------------------------------------

    @property
    def connections(self) -> list[Connection]:
        return list(self._by_endpoint.values())

    @property
    def endpoints(self) -> list[str]:
        return list(self._by_endpoint)

    @property
    def sockets(self) -> list[zmq.Socket[bytes]]:
        return list(self._conns)

    def connect(self, endpoint: str, *, publisher: str = "", instance: int = 0) -> bool:
        """Connect to a publisher; returns False if already connected to ``endpoint``.

        Raises:
            SecurityError: secure mode, and the publisher's public key is unknown.
            TransportError: malformed endpoint.
        """
        if self._closed:
            raise TransportError(f"subscriber of {self.topic!r} is closed")
        if endpoint in self._by_endpoint:
            return False
        authenticated = False
        allowed = True
        sock = self._context.socket(zmq.SUB)
        try:
            configure(sock, self.options, hwm=self.hwm)
            if self.security is not None:
                allowed = self.security.options.may_publish(self.topic, publisher)
                if not endpoint.startswith("inproc://"):
                    if not publisher:
                        raise SecurityError(
                            f"topic {self.topic!r}: secure mode needs the publisher's node name "
                            f"to pin its key when connecting to {endpoint}"
                        )
                    key = self.security.keyring.public_key(publisher)
                    if key is None:
                        raise SecurityError(
                            f"topic {self.topic!r}: no public key of publisher {publisher!r} in "
                            f"{self.security.keyring.keys_dir}; not connecting to {endpoint}"
                        )
                    self.security.make_client(sock, key)
                    authenticated = True
                if not allowed:
                    log.warning(
                        "topic %r: publisher %r is not allowed by the policy; its messages "
                        "will be rejected",
                        self.topic,
                        publisher,
                    )
            sock.setsockopt(zmq.SUBSCRIBE, self._topic_frame)
            connect(sock, endpoint)
        except BaseException:
            sock.close(0)
            raise
        conn = Connection(
            sock, endpoint, publisher, instance, authenticated, allowed, publisher.encode()
        )
        self._conns[sock] = conn
        self._by_endpoint[endpoint] = conn
        self._update_single()
        self._poller.register(sock, zmq.POLLIN)
        if self._on_socket is not None:
            self._on_socket(sock, True)
        log.debug("topic %r: connected to %s (%s)", self.topic, endpoint, publisher or "?")
        return True

    def _update_single(self) -> None:
        # recv reads the only connection directly (not in latest-only mode, which drains)
        conns = self._conns
        only = len(conns) == 1 and not self.latest_only
        self._single = next(iter(conns.values())) if only else None

    def disconnect(self, endpoint: str) -> bool:
        """Close the connection to ``endpoint``; returns False if there was none."""
        conn = self._by_endpoint.pop(endpoint, None)
        if conn is None:
            return False
        del self._conns[conn.socket]
        self._update_single()
        self._poller.unregister(conn.socket)
        if self._on_socket is not None:
            self._on_socket(conn.socket, False)
        conn.socket.close(0)
        log.debug("topic %r: disconnected from %s", self.topic, endpoint)
        return True

    def update_publishers(
        self, publishers: Iterable[PublisherEntry], *, prune: bool = True
    ) -> tuple[int, int]:
        """Connect to the publishers listed, close connections to the others.

        Args:
            publishers: the topic's publishers as the directory lists them.
            prune: close connections to publishers not listed. Without it only connections
                replaced by a newer instance of the same node are closed (used while a freshly
                restarted directory may not know every node yet).

        Returns:
            (connections made, connections closed).
        """
        wanted = {p.endpoint: p for p in publishers if p.endpoint}
        by_node: dict[str, set[str]] = {}
        for p in wanted.values():
            by_node.setdefault(p.node, set()).add(p.endpoint)
        closed = made = 0
        for endpoint, conn in list(self._by_endpoint.items()):
            if endpoint in wanted:
                conn.instance = wanted[endpoint].instance
                continue
            if prune or conn.publisher in by_node:
                closed += self.disconnect(endpoint)
        for endpoint, p in wanted.items():
            if endpoint in self._by_endpoint:
                continue
            if self.type is not None and p.message_type and p.message_type != self.type.name:
                log.warning(
                    "topic %r: publisher %s sends %s, this subscription expects %s; its "
                    "messages will be rejected",
                    self.topic,
                    p.node,
                    p.message_type,
                    self.type.name,
                )
            try:
                made += self.connect(endpoint, publisher=p.node, instance=p.instance)
            except (SecurityError, TransportError) as err:
                self.stats.last_error = str(err)
                log.warning("%s", err)
        return made, closed

    def drop_instance(self, node: str, instance: int) -> int:
        """Close the connections to one instance of a node (it went down); returns how many."""
        gone = [
            c.endpoint
            for c in self._by_endpoint.values()
            if c.publisher == node and (instance == 0 or c.instance in (0, instance))
        ]
        for endpoint in gone:
            self.disconnect(endpoint)
        return len(gone)

    # --- the receive path ---------------------------------------------------------------------

    def _reject(self, reason: str, conn: Connection, *, unauthorised: bool = False) -> None:
        st = self.stats
        if unauthorised:
            st.rejected_unauthorised += 1
        else:
            st.rejected_malformed += 1
        st.last_error = reason
        now = time.monotonic()
        if now - self._last_log >= _LOG_EVERY_S:
            self._last_log = now
            log.warning(
                "topic %r from %s (%s): rejected a message: %s "
                "(%d malformed, %d unauthorised so far)",
                self.topic,
                conn.endpoint,
                conn.publisher or "?",
                reason,
                st.rejected_malformed,
                st.rejected_unauthorised,
            )

    def _check(self, frames: list[bytes], conn: Connection) -> int:
        """Framing, identity and sequence checks; returns the seq, or -1 if rejected."""
        st = self.stats
        st.bytes += sum(map(len, frames))
        if len(frames) != FRAME_COUNT:
            self._reject(f"expected {FRAME_COUNT} frames, got {len(frames)}", conn)
            return -1
        f0, f1, _f2, f3 = frames
        if f0 != self._topic_frame:
            self._reject(f"topic frame {f0[:60]!r}, expected {self._topic_frame!r}", conn)
            return -1
        if self._type_frame is not None:
            if f1 != self._type_frame:
                self._reject(
                    f"type {f1[:60].decode(errors='replace')!r}, expected {self.type.name!r}",  # type: ignore[union-attr]
                    conn,
                )
                return -1
        elif not f1:
            self._reject("empty type frame", conn)
            return -1
        if len(f3) < PUBLISHER_FRAME.size:
            self._reject(
                f"publisher frame of {len(f3)} bytes, expected ≥ {PUBLISHER_FRAME.size}", conn
            )
            return -1
        if self.secure:
            if not conn.allowed:
                self._reject(
                    f"publisher {conn.publisher!r} may not publish {self.topic!r}",
                    conn,
                    unauthorised=True,
                )
                return -1
            if conn.name_bytes and f3[PUBLISHER_FRAME.size :] != conn.name_bytes:
                claimed = f3[PUBLISHER_FRAME.size :].decode(errors="replace")
                self._reject(
                    f"message claims publisher {claimed!r} on the connection authenticated as "
                    f"{conn.publisher!r}",
                    conn,
                    unauthorised=True,
                )
                return -1
        seq: int = self._unpack(f3)[0]
        key = f3[8:]
        seqs = self._last_seq
        last = seqs.get(key)
        if last is not None:
            if seq > last + 1:
                st.lost += seq - last - 1
        elif len(seqs) >= _SEQ_KEYS_MAX:
            seqs.clear()
        seqs[key] = seq
        st.messages += 1
        return seq

    def _value(self, frames: list[bytes], seq: int, conn: Connection) -> object:
        """The decoded value of a message that passed ``_check``, or ``_REJECTED``."""
        decode = self._decode
        if decode is None:
            f3 = frames[3]
            return RawMessage(
                self.topic,
                frames[1].decode(errors="replace"),
                frames[2],
                seq,
                f3[PUBLISHER_FRAME.size :].decode(errors="replace"),
                self._unpack(f3)[1],
            )
        try:
            value = decode(frames[2])
        except MessageError as err:
            self.stats.messages -= 1
            self._reject(f"invalid payload: {err}", conn)
            return _REJECTED
        header_seq = self._seq_of(value)  # type: ignore[misc]
        if header_seq != seq and header_seq >= 0:
            self.stats.messages -= 1
            self._reject(f"header.seq {header_seq} differs from the frame's seq {seq}", conn)
            return _REJECTED
        stamp = getattr(value, "stamp_ns", None)
        if stamp is not None:
            self.stats.last_stamp_ns = stamp
        return value

    def _deliver(self, frames: list[bytes], seq: int, conn: Connection, sink: Sink) -> None:
        value = self._value(frames, seq, conn)
        if value is not _REJECTED:
            sink(value)

    def drain(self, sock: zmq.Socket[bytes], sink: Sink, limit: int = 256) -> int:
        """Read what is queued on one of this subscriber's sockets (at most ``limit``).

        Valid messages go to ``sink`` (only the newest in latest-only mode); returns the number
        of messages read. Never raises on bad input.
        """
        conn = self._conns.get(sock)
        if conn is None:
            return 0
        recv = sock.recv
        check = self._check
        latest = self.latest_only
        newest: list[bytes] | None = None
        newest_seq = -1
        n = 0
        while n < limit:
            # One message is the common case at sensor rates: ask whether another is queued
            # rather than finding out by a failing read, whose exception costs several times
            # more (tens of µs when the process wakes up cold). Floods pay this once per call.
            if n == 1 and not int(sock.getsockopt(_EVENTS)) & _POLLIN:
                break
            try:
                # frame by frame rather than recv_multipart: Frame.more is read in C, while
                # recv_multipart asks getsockopt(RCVMORE) per frame through an enum (twice the
                # cost of the whole read for four small frames). The parts of a message arrive
                # together, so only the first read can find nothing.
                f = recv(_NOBLOCK, copy=False)
                frames = [f.bytes]
                while f.more:
                    f = recv(_NOBLOCK, copy=False)
                    frames.append(f.bytes)
            except zmq.Again:
                break
            except zmq.ZMQError as err:
                self.stats.last_error = f"receive failed: {err}"
                log.warning("topic %r: receive from %s failed: %s", self.topic, conn.endpoint, err)
                break
            n += 1
            seq = check(frames, conn)
            if seq < 0:
                continue
            if latest:
                if newest is not None:
                    self.stats.dropped += 1
                newest, newest_seq = frames, seq
            else:
                self._deliver(frames, seq, conn, sink)
        if newest is not None:
            self._deliver(newest, newest_seq, conn, sink)
        return n

    # --- blocking use (without a node) --------------------------------------------------------

    def recv(self, timeout_s: float | None = None) -> object:
        """The next valid message (the newest one in latest-only mode).

        Returns a :class:`~vind.msg.SensorMessage`, :class:`~vind.msg.EstimateData`, protobuf
        message or, in the generic mode, a :class:`RawMessage`.

        Raises:
            ReceiveTimeout: nothing valid arrived within ``timeout_s`` (default:
                ``options.receive_timeout_s``).
        """
        buf = self._buffer
        if buf and not self.latest_only:
            return buf.popleft()
        timeout = self.options.receive_timeout_s if timeout_s is None else timeout_s
        single = self._single
        if single is not None and not buf:
            return self._recv_single(single, timeout)
        deadline = time.monotonic() + timeout
        while True:
            if buf:
                if self.latest_only:
                    value = buf.pop()
                    self.stats.dropped += len(buf)
                    buf.clear()
                    return value
                return buf.popleft()
            left = deadline - time.monotonic()
            if left < 0 or self._closed:
                raise self._timeout(timeout)
            for sock, _ in self._poller.poll(max(1, round(left * 1000))):
                self.drain(sock, buf.append, limit=1_000_000 if self.latest_only else 256)

    def _recv_single(self, conn: Connection, timeout: float) -> object:
        """``recv`` from the only connection, one message at a time.

        It reads first and waits only if nothing is queued: in a flood every call is one read,
        and at sensor rates the read that finds nothing (an exception, the slow part) happens
        before the wait, not between the message's arrival and its delivery. After a wake-up
        the message is read and returned at once, without asking whether another is queued.
        """
        deadline = -1.0
        recv = conn.socket.recv
        check, value_of = self._check, self._value
        while True:
            try:
                f = recv(_NOBLOCK, copy=False)
                frames = [f.bytes]
                while f.more:
                    f = recv(_NOBLOCK, copy=False)
                    frames.append(f.bytes)
            except zmq.ZMQError as err:
                if not isinstance(err, zmq.Again):
                    self.stats.last_error = f"receive failed: {err}"
                    log.warning(
                        "topic %r: receive from %s failed: %s", self.topic, conn.endpoint, err
                    )
                now = time.monotonic()
                if deadline < 0:
                    deadline = now + timeout
                left = deadline - now
                if left < 0 or self._closed:
                    raise self._timeout(timeout) from None
                self._poller.poll(max(1, round(left * 1000)))
                continue
            seq = check(frames, conn)
            if seq >= 0:
                value = value_of(frames, seq, conn)
                if value is not _REJECTED:
                    return value

    def _timeout(self, timeout: float) -> ReceiveTimeout:
        where = ", ".join(self._by_endpoint) or "no publisher connected"
        return ReceiveTimeout(
            f"topic {self.topic!r}: no valid message within {timeout} s ({where})"
        )

    def recv_raw(self, timeout_s: float | None = None) -> RawMessage:
        """The next message of a generic subscriber (``kind_or_type=None``)."""
        if self.type is not None:
            raise TransportError(
                f"recv_raw on the typed subscriber of {self.topic!r}; create it with "
                "kind_or_type=None"
            )
        value = self.recv(timeout_s)
        assert isinstance(value, RawMessage)
        return value

    def close(self) -> None:
        for endpoint in list(self._by_endpoint):
            self.disconnect(endpoint)
        self._closed = True

    @property
    def closed(self) -> bool:
        return self._closed

    def __repr__(self) -> str:
        t = self.type.name if self.type else "any type"
        return f"Subscriber({self.topic!r}, {t}, {len(self._conns)} publisher(s))"
