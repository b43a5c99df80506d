"""The recorder behind ``vind record``: a node that writes what it receives to a Vind MCAP file.

It registers at the directory as a node subscribing the recorded topics (``--all``: every topic
the directory lists, looked up again every ``refresh_s``, so topics that appear later are
recorded too), receives in the generic mode (payloads are not decoded) and writes each message
with its topic, type, publisher, instance, sequence number, send stamp and receive time
(:mod:`vind.interop.mcap_file`). A topic named on the command line that no publisher serves
(a typo, a node not started) is reported after ``publisher_wait_s`` and in the summary, rather
than leaving the user to find an empty channel in the file later.

Two threads: the node's loop receives and stamps the receive time; the writer (the caller's
thread) writes and finishes a chunk every ``flush_s``, so a recorder killed by SIGKILL leaves a
file whose messages up to the last flush are readable. Between them sits a queue of at most
``queue_size`` messages: a writer that falls behind drops what does not fit (counted per topic
and reported) rather than letting the memory grow.
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vind.errors import ConfigError, DirectoryError, MessageError
from vind.interop.mcap_file import RecordingWriter
from vind.msg import message_class, schema_of
from vind.node.node import Node, NodeOptions, Subscription
from vind.transport import DirectoryClient, RawMessage, check_topic

__all__ = ["RecordOptions", "RecordSummary", "Recorder"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class RecordOptions:
    """What ``vind record`` is told.

    Attributes:
        topics: topics to record.
        all_topics: also every topic the directory lists (now and later).
        include_status: with ``all_topics``, record ``/vind/status`` too.
        duration_s: stop after this long (None: until :meth:`Recorder.stop`).
        max_messages: stop after writing this many (None: no limit).
        queue_size: messages waiting for the writer at most; more are dropped and counted.
        flush_s: the writer finishes a chunk at least this often (what a kill may lose).
        chunk_size: bytes of a chunk before it is finished anyway.
        compression: ``zstd``, ``lz4`` or ``none``.
        refresh_s: how often ``all_topics`` looks for new topics.
        hwm: ZeroMQ high-water mark of each subscription (messages queued per publisher).
        name: the recorder's node name.
        publisher_wait_s: how long a named topic may have no publisher before the recorder
            says so (the directory answers in milliseconds; a second or two is a publisher
            that is not there, or a misspelt topic).
    """

    topics: tuple[str, ...] = ()
    all_topics: bool = False
    include_status: bool = False
    duration_s: float | None = None
    max_messages: int | None = None
    queue_size: int = 100_000
    flush_s: float = 0.5
    chunk_size: int = 1 << 20
    compression: str = "zstd"
    refresh_s: float = 1.0
    hwm: int = 10_000
    name: str = "vind-record"
    publisher_wait_s: float = 2.0

    def __post_init__(self) -> None:
        if not self.topics and not self.all_topics:
            raise ConfigError("record: name the topics to record, or --all")
        for t in self.topics:
            check_topic(t)
        if self.duration_s is not None and not self.duration_s > 0:
            raise ConfigError(f"--duration-s: expected a positive duration, got {self.duration_s}")
        if self.max_messages is not None and self.max_messages < 1:
            raise ConfigError(f"--max-messages: expected ≥ 1, got {self.max_messages}")
        if self.queue_size < 1:
            raise ConfigError(f"--queue-size: expected ≥ 1 message, got {self.queue_size}")
        if not self.flush_s > 0:
            raise ConfigError(f"--flush-s: expected a positive period, got {self.flush_s}")
        if not self.publisher_wait_s > 0:
            raise ConfigError(
                f"publisher_wait_s: expected a positive duration, got {self.publisher_wait_s}"
            )


@dataclass(slots=True)
class RecordSummary:
    """What a recorder did, per topic.

    Attributes:
        path: the file written.
        written: messages written per topic.
        dropped: messages received but dropped because the writer fell behind, per topic.
        lost: messages missing from the publishers' sequence numbers (not received: lost on
            the way, e.g. over a subscription's high-water mark), per topic.
        rejected: malformed or unauthorised messages rejected, per topic.
        no_schema: messages of a type whose schema neither this build nor the directory
            has, per topic (not recorded).
        duration_s: how long it recorded.
        publishers: publisher names seen per topic.
        no_publisher: the named topics (not those ``all_topics`` found) that never had a
            publisher while recording, in the order named: nothing was recorded from them.
    """

    path: str
    written: dict[str, int] = field(default_factory=dict)
    dropped: dict[str, int] = field(default_factory=dict)
    lost: dict[str, int] = field(default_factory=dict)
    rejected: dict[str, int] = field(default_factory=dict)
    no_schema: dict[str, int] = field(default_factory=dict)
    duration_s: float = 0.0
    publishers: dict[str, list[str]] = field(default_factory=dict)
    no_publisher: list[str] = field(default_factory=list)

    @property
    def messages(self) -> int:
        return sum(self.written.values())

    @property
    def total_dropped(self) -> int:
        return sum(self.dropped.values())

    @property
    def total_lost(self) -> int:
        return sum(self.lost.values())

    def as_metadata(self) -> dict[str, Any]:
        return {
            "written": self.written,
            "dropped": self.dropped,
            "lost": self.lost,
            "rejected": self.rejected,
            "no_schema": self.no_schema,
            "duration_s": self.duration_s,
            "publishers": self.publishers,
            "no_publisher": self.no_publisher,
        }


class Recorder:
    """Records topics of a running system into a Vind MCAP file.

    Args:
        path: the ``.mcap`` file (overwritten).
        options: what to record and how.
        node_options: the node's directory, transport and security options.

    Use :meth:`run` (blocks until the duration, the message limit or :meth:`stop`).

    Raises:
        InteropError: the file cannot be written.
        SecurityError: secure mode and the recorder's keys are missing.
    """

    def __init__(
        self, path: str | Path, options: RecordOptions, node_options: NodeOptions | None = None
    ) -> None:
        self.path = Path(path)
        self.options = options
        node_options = node_options or NodeOptions()
        self.node = Node(options.name, node_options)
        try:
            self.writer = RecordingWriter(
                self.path, chunk_size=options.chunk_size, compression=options.compression
            )
        except BaseException:
            self.node.close()
            raise
        self._client: DirectoryClient | None = None
        if options.all_topics and node_options.directory.endpoint is not None:
            self._client = DirectoryClient(
                node_options.directory,
                context=self.node.context,
                transport=node_options.transport,
                security=node_options.security if node_options.security.enabled else None,
                name=options.name,
            )
        # received messages waiting for the writer: (receive time [ns], message); appended by
        # the node's thread, taken by the writer's (deque's append and popleft are atomic)
        self._queue: collections.deque[tuple[int, RawMessage]] = collections.deque()
        self._subs: dict[str, Subscription] = {}
        self._dropped: dict[str, int] = collections.defaultdict(int)
        self._schemas: dict[str, bytes] = {}
        self._directory_schemas: dict[str, bytes] = {}
        self._missing: dict[str, float] = {}  # type name -> when to ask for its schema again
        self._channels: dict[tuple[str, str, str, int], int] = {}
        self._stop = threading.Event()
        # named topics without a publisher seen yet (a dict: ordered as named, no repeats)
        self._unseen: dict[str, None] = dict.fromkeys(options.topics)
        self.summary = RecordSummary(str(self.path))
        self.started_ns = 0
        self._started = False
        for topic in options.topics:
            self._subscribe(topic)

    # --- the node's side ------------------------------------------------------------------------

    def _subscribe(self, topic: str) -> None:
        if topic in self._subs:
            return
        cap = self.options.queue_size
        q = self._queue
        dropped = self._dropped
        now = time.time_ns

        def receive(raw: RawMessage) -> None:
            if len(q) >= cap:
                dropped[raw.topic] += 1
                return
            q.append((now(), raw))

        self._subs[topic] = self.node.subscribe(topic, receive, None, hwm=self.options.hwm)
        log.info("recording %r", topic)

    def _discover(self) -> None:
        if self._client is None:
            return
        try:
            entries = self._client.list_topics(with_schemas=True)
        except DirectoryError as err:
            log.warning("record --all: the directory did not answer: %s", err)
            return
        status = self.node.options.status_topic
        for e in entries:
            if e.schema and e.message_type:
                self._directory_schemas[e.message_type] = e.schema
            if not e.publishers or e.topic in self._subs:
                continue
            if e.topic == status and not self.options.include_status:
                continue
            self._subscribe(e.topic)

    # --- the writer's side ----------------------------------------------------------------------

    def _schema(self, type_name: str) -> bytes:
        schema = self._schemas.get(type_name)
        if schema is None and self._missing.get(type_name, 0.0) > time.monotonic():
            return b""  # asked the directory lately: not again for every message
        if schema is None:
            try:
                schema = schema_of(message_class(type_name))
            except MessageError:
                schema = self._directory_schemas.get(type_name, b"")
                if not schema and self._client is None:
                    try:
                        security = self.node.options.security
                        client = DirectoryClient(
                            self.node.options.directory,
                            context=self.node.context,
                            transport=self.node.options.transport,
                            security=security if security.enabled else None,
                            name=self.options.name,
                        )
                        try:
                            self._directory_schemas.update(client.schemas())
                        finally:
                            client.close()
                    except DirectoryError as err:
                        log.warning("no schema of %s: %s", type_name, err)
                    schema = self._directory_schemas.get(type_name, b"")
            if schema:
                self._schemas[type_name] = schema
            else:
                self._missing[type_name] = time.monotonic() + 5.0
        return schema

    def _write_queued(self, limit: int | None) -> int:
        q = self._queue
        written = self.summary.written
        channels = self._channels
        writer = self.writer
        n = 0
        while q and (limit is None or n < limit):
            receive_ns, raw = q.popleft()
            key = (raw.topic, raw.type_name, raw.publisher, raw.instance)
            cid = channels.get(key)
            if cid is None:
                schema = self._schema(raw.type_name)
                if not schema:
                    self.summary.no_schema[raw.topic] = self.summary.no_schema.get(raw.topic, 0) + 1
                    continue
                cid = channels[key] = writer.channel(
                    raw.topic, raw.type_name, schema, raw.publisher, raw.instance
                )
                pubs = self.summary.publishers.setdefault(raw.topic, [])
                if raw.publisher not in pubs:
                    pubs.append(raw.publisher)
            writer.write(cid, raw.payload, seq=raw.seq, receive_ns=receive_ns)
            written[raw.topic] = written.get(raw.topic, 0) + 1
            n += 1
        return n

    def _look_for_publishers(self) -> None:
        """Forget the named topics that have a publisher now or received anything."""
        for topic in list(self._unseen):
            sub = self._subs[topic]
            # a publisher that came and went between two looks still left messages behind
            if sub.publishers or sub.stats.messages or self._dropped.get(topic):
                del self._unseen[topic]

    def start(self) -> None:
        """Start receiving (the node's loop) now; :meth:`run` writes. Called by :meth:`run`
        if not before."""
        if not self._started:
            self._started = True
            self.node.start()

    def stop(self) -> None:
        """Ask :meth:`run` to finish (from another thread or a signal handler)."""
        self._stop.set()

    def run(
        self,
        on_progress: Callable[[RecordSummary], None] | None = None,
        on_no_publisher: Callable[[str], None] | None = None,
    ) -> RecordSummary:
        """Record until the duration, the message limit or :meth:`stop`; close the file.

        Args:
            on_progress: called with the summary so far about once a second.
            on_no_publisher: called once, ``publisher_wait_s`` after the start, with each named
                topic that has had no publisher until then (the recording goes on: one may
                start later). The summary's ``no_publisher`` lists those still without one at
                the end.
        """
        opts = self.options
        self.start()
        start = time.monotonic()
        self.started_ns = time.time_ns()
        next_flush = start + opts.flush_s
        next_refresh = start
        next_progress = start + 1.0
        next_look = start
        wait_until = start + opts.publisher_wait_s
        warned = False
        limit = opts.max_messages
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                if opts.duration_s is not None and now - start >= opts.duration_s:
                    break
                if now >= next_refresh:
                    self._discover()
                    next_refresh = now + opts.refresh_s
                left = None if limit is None else limit - self.summary.messages
                if left is not None and left <= 0:
                    break
                if not self._write_queued(left):
                    self._stop.wait(0.005)
                if time.monotonic() >= next_flush:
                    self.writer.flush()
                    next_flush = time.monotonic() + opts.flush_s
                if self._unseen and now >= next_look:
                    self._look_for_publishers()
                    next_look = now + 0.1
                if not warned and now >= wait_until:
                    warned = True
                    if on_no_publisher is not None:
                        for topic in self._unseen:
                            on_no_publisher(topic)
                if on_progress is not None and now >= next_progress:
                    self._update_counts(time.monotonic() - start)
                    on_progress(self.summary)
                    next_progress = now + 1.0
        finally:
            self._look_for_publishers()  # before the node closes its connections
            self.node.close()
            # what was received before the node closed is written too (the limit permitting)
            left = None if limit is None else max(0, limit - self.summary.messages)
            self._write_queued(left)
            # what is still queued was dropped only if the limit did not leave it out: past
            # --max-messages it was never to be written, and counting it would warn that the
            # recorder fell behind
            if limit is None or self.summary.messages < limit:
                for _, raw in self._queue:
                    self._dropped[raw.topic] += 1
            self._queue.clear()
            self._update_counts(time.monotonic() - start)
            self.summary.no_publisher = list(self._unseen)
            if self._client is not None:
                self._client.close()
            self.writer.close(self.summary.as_metadata())
        return self.summary

    def _update_counts(self, duration_s: float) -> None:
        s = self.summary
        s.duration_s = duration_s
        s.dropped = {t: n for t, n in self._dropped.items() if n}
        s.lost = {t: sub.stats.lost for t, sub in self._subs.items() if sub.stats.lost}
        s.rejected = {
            t: sub.stats.rejected_malformed + sub.stats.rejected_unauthorised
            for t, sub in self._subs.items()
            if sub.stats.rejected_malformed + sub.stats.rejected_unauthorised
        }

    @property
    def topics(self) -> Sequence[str]:
        return list(self._subs)
