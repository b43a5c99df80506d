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
from collections.abc import Callable

import numpy as np
import zmq

from vind.errors import MessageError, ReceiveTimeout, TransportError
from vind.msg import MessageBatch, MessageKind, SensorMessage, decode_rows
from vind.msg import new_message as _new_message
from vind.transport.codec import KindOrType, MessageType, message_type
from vind.transport.framing import FRAME_COUNT, META, RawMessage, message_prefix
from vind.transport.links import Connection, PublisherLinks
from vind.transport.options import TransportOptions
from vind.transport.security import CurveContext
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
_META_SIZE = META.size


def _position_of(reject: tuple[int, str, Connection, bool]) -> int:
    return reject[0]


class Subscriber(PublisherLinks):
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
        opts = options or TransportOptions()
        mtype = None if kind_or_type is None else message_type(kind_or_type)
        super().__init__(
            context,
            topic,
            mtype,
            opts,
            hwm if hwm is not None else opts.hwm_of(topic),
            latest_only,
            security,
            on_socket,
            StreamStats(topic, mtype.name if mtype else "", outgoing=False),
        )
        # what every message must start with: topic and type (generic mode: topic only)
        self._prefix = (
            self._topic_frame if self.type is None else message_prefix(topic, self.type.name)
        )
        self._typed = self.type is not None
        self._decode = None if self.type is None else self.type.decode
        self._seq_of = None if self.type is None else self.type.seq_of
        self._last_seq: dict[bytes, int] = {}
        self._last_log = -_LOG_EVERY_S
        self._buffer: collections.deque[object] = collections.deque()
        #: the sensor kind ``recv`` reads ahead in batches (None: not a typed sensor subscriber)
        self._batch_kind: MessageKind | None = (
            None if self.type is None or self.type.kind is None else self.type.kind
        )
        self._unpack = META.unpack_from
        self._meta_at = len(self._prefix)
        # scratch of the receive path: where the message just checked has its metadata and
        # payload; position in the batch being read and its rejections (recv_batch)
        self._at = self._start = self._position = self._read_count = 0
        self._deferred: list[tuple[int, str, Connection, bool]] | None = None

    # --- the receive path ---------------------------------------------------------------------

    def _reject(self, reason: str, conn: Connection, *, unauthorised: bool = False) -> None:
        deferred = self._deferred
        if deferred is not None:  # recv_batch: applied in message order once the batch is read
            deferred.append((self._position, reason, conn, unauthorised))
            return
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

    def _read_rest(self, recv: Callable[..., zmq.Frame], first: int) -> str:
        """Read the other frames of a multipart message (malformed: a message is one frame);
        returns the reason to reject it. Its frames arrive together, so none is left behind."""
        count, size = 1, first
        while True:
            f = recv(_NOBLOCK, copy=False)
            count += 1
            size += len(f.bytes)
            if not f.more:
                break
        self.stats.bytes += size
        return f"expected {FRAME_COUNT} frame, got {count}"

    def _prefix_problem(self, data: bytes) -> str:
        topic0 = self._topic_frame
        if not data.startswith(topic0):
            end = data.find(b"\0")
            return f"topic {data[: end + 1 if 0 <= end < 60 else 60]!r}, expected {topic0!r}"
        at = len(topic0)
        end = data.find(b"\0", at)
        got = data[at : end if 0 <= end - at < 60 else at + 60].decode(errors="replace")
        return f"type {got!r}, expected {self.type.name!r}"  # type: ignore[union-attr]

    def _check(self, data: bytes, conn: Connection) -> int:
        """Framing, identity and sequence checks; returns the seq, or -1 if rejected.

        Sets ``_at`` (where the metadata starts) and ``_start`` (where the payload starts) for
        the message just checked.
        """
        st = self.stats
        st.bytes += len(data)
        if not data.startswith(self._prefix):
            self._reject(self._prefix_problem(data), conn)
            return -1
        at = self._meta_at
        if not self._typed:
            end = data.find(b"\0", at)
            if end <= at:
                why = "empty type" if end == at else "no NUL-terminated type after the topic"
                self._reject(why, conn)
                return -1
            at = end + 1
        size = len(data)
        if size < at + _META_SIZE:
            self._reject(f"metadata of {size - at} bytes, expected ≥ {_META_SIZE}", conn)
            return -1
        seq: int
        seq, _instance, n = self._unpack(data, at)
        start = at + _META_SIZE + n
        if size < start:
            self._reject(
                f"node name of {n} bytes, only {size - at - _META_SIZE} left in the message", conn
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
            if conn.name_bytes and data[at + _META_SIZE : start] != conn.name_bytes:
                claimed = data[at + _META_SIZE : start].decode(errors="replace")
                self._reject(
                    f"message claims publisher {claimed!r} on the connection authenticated as "
                    f"{conn.publisher!r}",
                    conn,
                    unauthorised=True,
                )
                return -1
        key = data[at + 8 : start]  # instance and node name
        seqs = self._last_seq
        last = seqs.get(key)
        if last is not None:
            if seq > last + 1:
                st.lost += seq - last - 1
        elif len(seqs) >= _SEQ_KEYS_MAX:
            seqs.clear()
        seqs[key] = seq
        st.messages += 1
        self._at = at
        self._start = start
        return seq

    def _value(self, data: bytes, seq: int, at: int, start: int, conn: Connection) -> object:
        """The decoded value of a message that passed ``_check``, or ``_REJECTED``."""
        decode = self._decode
        if decode is None:
            return RawMessage(
                self.topic,
                data[len(self._topic_frame) : at - 1].decode(errors="replace"),
                data[start:],
                seq,
                data[at + _META_SIZE : start].decode(errors="replace"),
                self._unpack(data, at)[1],
            )
        try:
            value = decode(data[start:])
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

    def drain(self, sock: zmq.Socket[bytes], sink: Sink, limit: int = 256) -> int:
        """Read what is queued on one of this subscriber's sockets (at most ``limit``).

        Valid messages go to ``sink`` (only the newest in latest-only mode); returns the number
        of messages read. Never raises on bad input.
        """
        conn = self._conns.get(sock)
        if conn is None:
            return 0
        recv = sock.recv
        check, value_of = self._check, self._value
        latest = self.latest_only
        newest: tuple[bytes, int, int, int] | None = None
        n = 0
        while n < limit:
            # One message is the common case at sensor rates: ask whether another is queued
            # rather than finding out by a failing read, whose exception costs several times
            # more (tens of µs when the process wakes up cold). Floods pay this once per call.
            if n == 1 and not int(sock.getsockopt(_EVENTS)) & _POLLIN:
                break
            try:
                # a Frame rather than bytes: Frame.more (read in C) tells a message of more
                # than one frame, whose other frames must not be taken for the next message
                f = recv(_NOBLOCK, copy=False)
            except zmq.Again:
                break
            except zmq.ZMQError as err:
                self.stats.last_error = f"receive failed: {err}"
                log.warning("topic %r: receive from %s failed: %s", self.topic, conn.endpoint, err)
                break
            n += 1
            data = f.bytes
            if f.more:
                self._reject(self._read_rest(recv, len(data)), conn)
                continue
            seq = check(data, conn)
            if seq < 0:
                continue
            if latest:
                if newest is not None:
                    self.stats.dropped += 1
                newest = (data, seq, self._at, self._start)
            else:
                value = value_of(data, seq, self._at, self._start, conn)
                if value is not _REJECTED:
                    sink(value)
        if newest is not None:
            value = value_of(*newest, conn)
            if value is not _REJECTED:
                sink(value)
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

        A backlog (a message already queued when ``recv`` is called, i.e. the consumer is behind)
        is read ahead: up to 255 more queued messages are decoded together, as
        :meth:`recv_batch` decodes them (one vectorised validation, the same checks, rejections
        and gap counts, in message order), and handed out one by one by the next calls. A
        consumer that keeps up never waits for that: after a wake-up nothing is read ahead.
        """
        deadline = -1.0
        recv = conn.socket.recv
        check, value_of = self._check, self._value
        waited = False
        while True:
            try:
                f = recv(_NOBLOCK, copy=False)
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
                waited = True
                continue
            data = f.bytes
            if f.more:
                self._reject(self._read_rest(recv, len(data)), conn)
                continue
            seq = check(data, conn)
            if seq >= 0:
                value = value_of(data, seq, self._at, self._start, conn)
                if value is not _REJECTED:
                    if not waited and self._batch_kind is not None:
                        self._read_ahead(self._batch_kind)
                    return value

    def _read_ahead(self, kind: MessageKind) -> None:
        """Decode what is queued together (:meth:`_read_batch`) into the buffer, in order."""
        batch = self._read_batch(kind, 255)
        if batch is None:
            return
        buf = self._buffer
        rest = list(buf)  # what the batch left (a frame, source, clock or stamp-order change)
        buf.clear()
        values, cov = batch.values, batch.covariance
        values.flags.writeable = False  # as every SensorMessage's arrays
        cov.flags.writeable = False
        stamps, masks = batch.stamps_ns.tolist(), batch.mask.tolist()
        seqs = batch.seq.tolist() if batch.seq is not None else list(range(len(stamps)))
        frame, source, clock = batch.frame_id, batch.source_id, batch.clock
        new = _new_message  # the dataclass constructor without its frozen __init__ (0.8 µs less)
        buf.extend(
            new(kind, t, v, c, mask, frame, source, seq, clock)
            for t, v, c, mask, seq in zip(stamps, list(values), list(cov), masks, seqs, strict=True)
        )
        buf.extend(rest)

    # --- batches ------------------------------------------------------------------------------

    def recv_batch(self, max_messages: int = 256, timeout_s: float | None = None) -> MessageBatch:
        """The valid messages queued now, at most ``max_messages``, as one :class:`MessageBatch`.

        Waits up to ``timeout_s`` for the first message, then takes what is queued without
        waiting more. Every message gets the checks of :meth:`recv` (framing, identity, the
        sequence gap count, the payload's validation): the payloads are decoded together
        (:func:`vind.msg.decode_rows`, one vectorised validation), and a bad message is rejected,
        counted and logged with the reason :meth:`recv` would give, in message order. A
        ``MessageBatch`` shares its frame id, source id and clock base and has non-decreasing
        stamps: the batch ends before the first valid message that would break this, which
        (with the ones after it) the next call returns first. In latest-only mode the batch is
        the newest message alone. Only for sensor kinds.

        Raises:
            ReceiveTimeout: nothing valid arrived within ``timeout_s`` (default:
                ``options.receive_timeout_s``).
            TransportError: the subscriber's type is not a sensor kind.
            ValueError: ``max_messages`` < 1.
        """
        kind = None if self.type is None else self.type.kind
        if kind is None:
            what = "the generic mode" if self.type is None else self.type.name
            raise TransportError(
                f"recv_batch on the subscriber of {self.topic!r} ({what}): batches are of "
                "sensor kinds; use recv"
            )
        if max_messages < 1:
            raise ValueError(f"recv_batch: max_messages must be ≥ 1, got {max_messages}")
        if self.latest_only:
            value = self.recv(timeout_s)
            assert isinstance(value, SensorMessage)
            return MessageBatch.from_messages([value])
        if self._buffer:
            return self._batch_of_buffer(max_messages)
        timeout = self.options.receive_timeout_s if timeout_s is None else timeout_s
        deadline = -1.0
        woke = False
        while True:
            single = self._single
            if woke and single is not None:
                # after a wake-up (a consumer that keeps up) the message is delivered at once,
                # decoded alone, as recv delivers it; a backlog is read together
                batch = self._read_one(single)
            else:
                batch = self._read_batch(kind, max_messages)
            if batch is not None:
                return batch
            if self._buffer:  # everything read was rejected but a split left messages
                return self._batch_of_buffer(max_messages)
            if self._read_count:  # read something, all rejected: more may be queued
                continue
            now = time.monotonic()
            if deadline < 0:
                deadline = now + timeout
            left = deadline - now
            if left < 0 or self._closed:
                raise self._timeout(timeout)
            self._poller.poll(max(1, round(left * 1000)))
            woke = True

    def _read_one(self, conn: Connection) -> MessageBatch | None:
        """One queued message of the only connection as a batch of one, through the per-message
        checks and decode of :meth:`recv`; None if nothing valid was read (``_read_count`` says
        whether something was)."""
        self._read_count = 0
        try:
            f = conn.socket.recv(_NOBLOCK, copy=False)
        except zmq.ZMQError as err:
            if not isinstance(err, zmq.Again):
                self.stats.last_error = f"receive failed: {err}"
                log.warning("topic %r: receive from %s failed: %s", self.topic, conn.endpoint, err)
            return None
        self._read_count = 1
        data = f.bytes
        if f.more:
            self._reject(self._read_rest(conn.socket.recv, len(data)), conn)
            return None
        seq = self._check(data, conn)
        if seq < 0:
            return None
        m = self._value(data, seq, self._at, self._start, conn)
        if not isinstance(m, SensorMessage):
            return None
        return MessageBatch(
            m.kind,
            np.array([m.stamp_ns], dtype=np.int64),
            m.values[None],
            m.covariance[None],
            np.array([m.mask], dtype=np.int64),
            m.frame_id,
            m.source_id,
            np.array([m.seq], dtype=np.uint64),
            m.clock,
        )

    def _read_batch(self, kind: MessageKind, limit: int) -> MessageBatch | None:
        """Read up to ``limit`` queued messages from every connection and decode them together;
        None if none was valid (``_read_count`` says how many were read)."""
        payloads: list[bytes] = []
        seqs: list[int] = []
        positions: list[int] = []
        conns: list[Connection] = []
        deferred: list[tuple[int, str, Connection, bool]] = []
        self._deferred = deferred
        check = self._check
        n = 0
        try:
            for conn in list(self._conns.values()):
                sock = conn.socket
                recv = sock.recv
                first = n
                while n < limit:
                    # as in drain: after the first message ask whether another is queued, so
                    # that at sensor rates no failing read (an exception) delays the delivery
                    if n == first + 1 and not int(sock.getsockopt(_EVENTS)) & _POLLIN:
                        break
                    try:
                        f = recv(_NOBLOCK, copy=False)
                    except zmq.Again:
                        break
                    except zmq.ZMQError as err:
                        self.stats.last_error = f"receive failed: {err}"
                        log.warning(
                            "topic %r: receive from %s failed: %s", self.topic, conn.endpoint, err
                        )
                        break
                    self._position = n
                    n += 1
                    data = f.bytes
                    if f.more:
                        self._reject(self._read_rest(recv, len(data)), conn)
                        continue
                    seq = check(data, conn)
                    if seq < 0:
                        continue
                    payloads.append(data[self._start :])
                    seqs.append(seq)
                    positions.append(n - 1)
                    conns.append(conn)
        finally:
            self._deferred = None
        self._read_count = n
        if not payloads:
            self._apply_rejects(deferred)
            return None
        rows = decode_rows(kind, payloads)
        st = self.stats
        errors, header_seqs = rows.errors, rows.seqs
        good: list[int] = []
        for i, seq in enumerate(seqs):
            error = errors[i]
            if error is not None:
                deferred.append((positions[i], f"invalid payload: {error}", conns[i], False))
            elif header_seqs[i] != seq:
                deferred.append(
                    (
                        positions[i],
                        f"header.seq {header_seqs[i]} differs from the frame's seq {seq}",
                        conns[i],
                        False,
                    )
                )
            else:
                good.append(i)
                continue
            st.messages -= 1
        if deferred:
            deferred.sort(key=_position_of)
            self._apply_rejects(deferred)
        if not good:
            return None
        stamps = rows.stamps_ns
        st.last_stamp_ns = stamps[good[-1]]
        # the batch: the first valid messages sharing frame, source and clock, stamps in order
        g0 = good[0]
        frame_ids, source_ids, clocks = rows.frame_ids, rows.source_ids, rows.clocks
        frame_id, source_id, clock = frame_ids[g0], source_ids[g0], clocks[g0]
        k, last = 1, stamps[g0]
        for i in good[1:]:
            t = stamps[i]
            if (
                t < last
                or frame_ids[i] != frame_id
                or source_ids[i] != source_id
                or clocks[i] != clock
            ):
                break
            last = t
            k += 1
        masks = rows.masks
        if k < len(good):  # the rest waits for the next call, as messages
            values, cov = rows.values, rows.covariance
            self._buffer.extend(
                SensorMessage(
                    kind,
                    stamps[i],
                    values[i],
                    cov[i],
                    masks[i],
                    frame_ids[i],
                    source_ids[i],
                    header_seqs[i],
                    clocks[i],
                )
                for i in good[k:]
            )
        idx = good[:k]
        if k == len(payloads):
            return MessageBatch(
                kind,
                np.array(stamps, dtype=np.int64),
                rows.values,
                rows.covariance,
                np.array(masks, dtype=np.int64),
                frame_id,
                source_id,
                np.array(header_seqs, dtype=np.uint64),
                clock,
            )
        return MessageBatch(
            kind,
            np.array([stamps[i] for i in idx], dtype=np.int64),
            rows.values[idx],
            rows.covariance[idx],
            np.array([masks[i] for i in idx], dtype=np.int64),
            frame_id,
            source_id,
            np.array([header_seqs[i] for i in idx], dtype=np.uint64),
            clock,
        )

    def _apply_rejects(self, rejects: list[tuple[int, str, Connection, bool]]) -> None:
        for _pos, reason, conn, unauthorised in rejects:
            self._reject(reason, conn, unauthorised=unauthorised)

    def _batch_of_buffer(self, limit: int) -> MessageBatch:
        """A batch of the buffered messages (left by a split, or by ``recv`` with several
        connections), under the same rules as a batch read from the sockets."""
        buf = self._buffer
        first = buf.popleft()
        assert isinstance(first, SensorMessage)
        out = [first]
        last = first.stamp_ns
        while buf and len(out) < limit:
            m = buf[0]
            assert isinstance(m, SensorMessage)
            if (
                m.stamp_ns < last
                or m.frame_id != first.frame_id
                or m.source_id != first.source_id
                or m.clock != first.clock
            ):
                break
            out.append(buf.popleft())  # type: ignore[arg-type]
            last = m.stamp_ns
        return MessageBatch.from_messages(out)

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

    def __repr__(self) -> str:
        t = self.type.name if self.type else "any type"
        return f"Subscriber({self.topic!r}, {t}, {len(self._conns)} publisher(s))"
