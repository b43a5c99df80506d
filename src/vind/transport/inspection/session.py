"""A tool's connection to a running system: :class:`ToolSession` and :class:`TopicTap`.

A :class:`ToolSession` owns one ``zmq.Context``, a :class:`~vind.transport.DirectoryClient` and
(in secure mode) a CURVE identity; it answers the directory questions
(:meth:`ToolSession.topics`, :meth:`ToolSession.topic_info`, :meth:`ToolSession.nodes`,
:meth:`ToolSession.graph`) and opens a :class:`TopicTap`, a generic subscription that follows
the topic's publishers as they come and go. Tools do not register at the directory: they only
look up, so they never appear in ``vind node list`` and cannot disturb a running system.
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass

import zmq
from google.protobuf.message import Message

from vind.errors import DirectoryError, MessageError
from vind.transport.client import DirectoryClient, DirectoryInfo
from vind.transport.framing import RawMessage, check_topic
from vind.transport.inspection.graph import (
    NodeSummary,
    SystemGraph,
    TopicDetails,
    build_graph,
)
from vind.transport.inspection.messages import (
    FieldSummary,
    message_to_dict,
    schema_fields,
)
from vind.transport.inspection.monitors import (
    wire_size,
)
from vind.transport.options import (
    DEFAULT_DIRECTORY_ENDPOINT,
    STATUS_TOPIC,
    DirectoryOptions,
    SecurityOptions,
    TransportOptions,
    check_endpoint,
)
from vind.transport.records import NodeEntry, PublisherEntry, TopicEntry
from vind.transport.schemas import SchemaDecoder
from vind.transport.security import CurveContext
from vind.transport.subscriber import Subscriber

__all__ = [
    "DIRECTORY_ENV",
    "KEYS_DIR_ENV",
    "Received",
    "ToolSession",
    "TopicTap",
    "default_directory",
    "poll_taps",
    "status_owner",
]

log = logging.getLogger(__name__)


def status_owner(raw: RawMessage, named: str) -> str | None:
    """Whose health a ``NodeStatus`` is: the node that published it, or None (refused) if its
    payload names (``named``) another node.

    The publisher is the name the message arrived under: in CURVE mode the subscriber has
    checked it against the key its connection authenticated (and the directory registers a
    node only under its key's name), so a node cannot report health for another one.
    """
    if named and raw.publisher and named != raw.publisher:
        log.warning(
            "%s: a NodeStatus from %r names node %r: refused", raw.topic, raw.publisher, named
        )
        return None
    return raw.publisher or named or None


#: Environment variable naming the directory (``tcp://host:port``) when no option does.
DIRECTORY_ENV = "VIND_DIRECTORY"
#: Environment variable naming the keys folder of secure mode when no option does.
KEYS_DIR_ENV = "VIND_KEYS_DIR"


def default_directory() -> str:
    """``$VIND_DIRECTORY`` or the default endpoint of :class:`DirectoryOptions`; a
    ``ConfigError`` naming the variable when it is not an endpoint."""
    if os.environ.get(DIRECTORY_ENV):
        return check_endpoint(os.environ[DIRECTORY_ENV], f"${DIRECTORY_ENV}")
    return DirectoryOptions().endpoint or DEFAULT_DIRECTORY_ENDPOINT


# --- the session and the tap ------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Received:
    """A message a tap read, with its arrival time (``time.monotonic_ns()``)."""

    message: RawMessage
    received_ns: int

    @property
    def size_bytes(self) -> int:
        return wire_size(self.message)


class ToolSession:
    """What every tool needs: a ``zmq.Context``, a directory client, schemas, a CURVE identity.

    Args:
        directory: the directory's endpoint (None: :func:`default_directory`).
        timeout_s: how long a directory request may wait for its answer in all (two attempts).
        security: CURVE options (None or disabled: plain mode). The tool authenticates as
            ``security.key_name or name``; publishers must admit that name to be read.
        name: the tool's identity in secure mode.
        transport: heartbeats and reconnect intervals of the tool's sockets.

    Raises:
        SecurityError: secure mode and the tool's keys are missing.
    """

    def __init__(
        self,
        directory: str | None = None,
        *,
        timeout_s: float = 2.0,
        security: SecurityOptions | None = None,
        name: str = "vind-tool",
        transport: TransportOptions | None = None,
    ) -> None:
        if not timeout_s > 0:
            raise ValueError(f"timeout_s: expected a positive number of seconds, got {timeout_s}")
        self.endpoint = directory or default_directory()
        self.timeout_s = float(timeout_s)
        self.transport = transport or TransportOptions()
        self.security = security if security is not None and security.enabled else None
        self.name = name
        self.context: zmq.Context[zmq.Socket[bytes]] = zmq.Context()
        self._curve: CurveContext | None = None
        self._taps: list[TopicTap] = []
        options = DirectoryOptions(
            endpoint=self.endpoint, request_timeout_s=self.timeout_s / 2, retries=1
        )
        try:
            self.client = DirectoryClient(
                options,
                context=self.context,
                transport=self.transport,
                security=self.security,
                name=name,
            )
            if self.security is not None:
                self._curve = CurveContext(self.security, name, self.context)
        except BaseException:
            self.context.destroy(linger=0)
            raise
        self.decoder = SchemaDecoder(self.client)

    @property
    def secure(self) -> bool:
        return self.security is not None

    def _no_answer(self, err: DirectoryError) -> DirectoryError:
        if "no reply to" in str(err):
            return DirectoryError(
                f"directory {self.endpoint}: no answer within {self.timeout_s:g} s"
            )
        return err

    def ping(self) -> DirectoryInfo:
        """Epoch, uptime and TTL of the directory (``DirectoryError`` if it does not answer)."""
        try:
            return self.client.ping()
        except DirectoryError as err:
            raise self._no_answer(err) from err

    def topics(self) -> list[TopicEntry]:
        """Every topic published or subscribed, with type, publishers and subscribers."""
        try:
            return self.client.list_topics(with_schemas=False)
        except DirectoryError as err:
            raise self._no_answer(err) from err

    def lookup(self, topic: str, *, with_schemas: bool = False) -> TopicEntry | None:
        """One topic (None if the directory does not know it)."""
        check_topic(topic)
        try:
            entries = self.client.lookup(topic, with_schemas=with_schemas)
        except DirectoryError as err:
            raise self._no_answer(err) from err
        for e in entries:
            if e.topic == topic and (e.publishers or e.subscribers):
                if with_schemas and e.schema and e.message_type:
                    self.decoder.add(e.message_type, e.schema)
                return e
        return None

    def topic_info(self, topic: str) -> TopicDetails:
        """Type, publishers, subscribers and fields of a topic (``DirectoryError`` if unknown)."""
        entry = self.lookup(topic, with_schemas=True)
        if entry is None:
            raise DirectoryError(f"topic {topic!r}: unknown to the directory {self.endpoint}")
        fields: tuple[FieldSummary, ...] = ()
        if entry.schema and entry.message_type:
            fields = schema_fields(entry.schema, entry.message_type)
        return TopicDetails(
            entry.topic, entry.message_type, entry.publishers, entry.subscribers, fields
        )

    def node_entries(self) -> list[NodeEntry]:
        try:
            return self.client.list_nodes()
        except DirectoryError as err:
            raise self._no_answer(err) from err

    def graph(self, *, include_status: bool = False) -> SystemGraph:
        """Nodes and topics of the system (``/vind/status`` left out unless asked for)."""
        return build_graph(self.node_entries(), include_status=include_status)

    def decode(self, raw: RawMessage) -> Message:
        """Decode through the directory's schema of the message's type (``MessageError``)."""
        return self.decoder.decode(raw)

    def nodes(
        self, *, status_wait_s: float = 1.5, include_status_topic: bool = False
    ) -> list[NodeSummary]:
        """Every registered node with the health its ``NodeStatus`` reports.

        Listens to ``/vind/status`` until every node that publishes it has reported once, or
        for ``status_wait_s`` (a node's status period is 1 s by default).
        """
        entries = self.node_entries()
        expected = {n.name for n in entries if any(p.topic == STATUS_TOPIC for p in n.publications)}
        statuses: dict[str, Message] = {}
        if expected and status_wait_s > 0:
            with self.tap(STATUS_TOPIC) as tap:
                deadline = time.monotonic() + status_wait_s
                while not expected <= statuses.keys():
                    left = deadline - time.monotonic()
                    if left <= 0:
                        break
                    for r in tap.poll(min(left, 0.1)):
                        try:
                            msg = self.decode(r.message)
                        except MessageError:
                            continue
                        owner = status_owner(r.message, str(getattr(msg, "node", "")))
                        if owner is not None:
                            statuses[owner] = msg
        out = []
        for n in sorted(entries, key=lambda e: e.name):
            pubs = tuple(
                p.topic for p in n.publications if include_status_topic or p.topic != STATUS_TOPIC
            )
            subs = tuple(t for t in n.subscriptions if include_status_topic or t != STATUS_TOPIC)
            st = statuses.get(n.name)
            if st is None:
                out.append(
                    NodeSummary(n.name, n.host, n.pid, n.instance, "?", pubs, subs, n.secure)
                )
                continue
            d = message_to_dict(st)
            health = str(d.get("health", "HEALTH_UNKNOWN")).removeprefix("HEALTH_")
            streams = tuple(
                (
                    str(s.get("topic", "")),
                    "out" if s.get("outgoing") else "in",
                    int(s.get("messages", 0)),
                    int(s.get("lost", 0)),
                    int(s.get("rejected", 0)),
                    float(s.get("rate_hz", 0.0)),
                )
                for s in d.get("streams", [])
            )
            out.append(
                NodeSummary(
                    n.name,
                    n.host,
                    n.pid,
                    n.instance,
                    health,
                    pubs,
                    subs,
                    n.secure,
                    str(d.get("last_error", "")),
                    float(d.get("uptime_s", math.nan)),
                    streams,
                    tuple(
                        sorted((str(k), int(v)) for k, v in d.get("rejected_by_reason", {}).items())
                    ),
                )
            )
        return out

    def tap(self, topic: str, *, refresh_s: float = 1.0, hwm: int | None = None) -> TopicTap:
        """A generic subscription to ``topic`` that follows its publishers."""
        tap = TopicTap(self, topic, refresh_s=refresh_s, hwm=hwm)
        self._taps.append(tap)
        return tap

    def close(self) -> None:
        for tap in list(self._taps):
            tap.close()
        self.client.close()
        if self._curve is not None:
            self._curve.close()
            self._curve = None
        if not self.context.closed:
            self.context.destroy(linger=0)

    def __enter__(self) -> ToolSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class TopicTap:
    """A tool's generic subscription to one topic: any type, as :class:`RawMessage`.

    It connects to the publishers the directory lists and looks them up again every
    ``refresh_s``, so publishers that start, restart or stop later are followed. A directory
    that stops answering meanwhile keeps the connections made (data does not go through it).
    Use :meth:`ToolSession.tap`.
    """

    def __init__(
        self, session: ToolSession, topic: str, *, refresh_s: float = 1.0, hwm: int | None = None
    ) -> None:
        self.session = session
        self.topic = check_topic(topic)
        self.refresh_s = refresh_s
        self.subscriber = Subscriber(
            session.context,
            topic,
            None,
            options=session.transport,
            hwm=hwm,
            security=session._curve,
        )
        self._poller = zmq.Poller()
        self._polled: list[zmq.Socket[bytes]] = []
        self._next_lookup = 0.0
        self.directory_error = ""
        self.message_type = ""

    @property
    def publishers(self) -> list[str]:
        """Names of the publishers connected now."""
        return sorted({c.publisher for c in self.subscriber.connections})

    def refresh(self) -> int:
        """Look the topic's publishers up and follow them; returns how many are connected."""
        self._next_lookup = time.monotonic() + self.refresh_s
        try:
            entry = self.session.lookup(self.topic, with_schemas=not self.message_type)
        except DirectoryError as err:
            # each failed lookup blocks for the session's timeout: ask less often meanwhile
            self._next_lookup = time.monotonic() + max(self.refresh_s, 5.0)
            self.directory_error = str(err)
            return len(self.subscriber.connections)
        self.directory_error = ""
        publishers: Sequence[PublisherEntry] = entry.publishers if entry else ()
        if entry is not None and entry.message_type:
            self.message_type = entry.message_type
        self.subscriber.update_publishers(publishers, prune=True)
        return len(self.subscriber.connections)

    def poll(self, timeout_s: float) -> list[Received]:
        """Messages that arrive within ``timeout_s`` (returns as soon as some did)."""
        if time.monotonic() >= self._next_lookup:
            self.refresh()
        socks = self.subscriber.sockets
        if socks != self._polled:
            self._poller = zmq.Poller()
            for s in socks:
                self._poller.register(s, zmq.POLLIN)
            self._polled = socks
        wait = max(0.0, min(timeout_s, self._next_lookup - time.monotonic()))
        out: list[Received] = []
        if not socks:
            time.sleep(wait)
            return out

        def sink(value: object) -> None:
            assert isinstance(value, RawMessage)
            out.append(Received(value, time.monotonic_ns()))

        for sock, _ in self._poller.poll(round(wait * 1000)):
            self.subscriber.drain(sock, sink, limit=10_000)
        return out

    def close(self) -> None:
        self.subscriber.close()
        if self in self.session._taps:
            self.session._taps.remove(self)

    def __enter__(self) -> TopicTap:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def poll_taps(taps: Sequence[TopicTap], timeout_s: float) -> list[tuple[TopicTap, Received]]:
    """Messages of several taps that arrive within ``timeout_s``, polled together.

    One poll over every tap's sockets, so that a tool watching many topics stamps each
    message when it arrives (polling the taps one after the other would batch arrivals and
    show a jitter that is not there). Each tap looks its publishers up again every
    ``refresh_s`` as :meth:`TopicTap.poll` does. Returns as soon as some messages arrived.
    """
    now = time.monotonic()
    poller = zmq.Poller()
    owners: dict[zmq.Socket[bytes], TopicTap] = {}
    next_lookup = now + max(timeout_s, 0.0)
    for tap in taps:
        if now >= tap._next_lookup:
            tap.refresh()
        next_lookup = min(next_lookup, tap._next_lookup)
        for s in tap.subscriber.sockets:
            poller.register(s, zmq.POLLIN)
            owners[s] = tap
    wait = max(0.0, min(timeout_s, next_lookup - time.monotonic()))
    out: list[tuple[TopicTap, Received]] = []
    if not owners:
        time.sleep(wait)
        return out
    for sock, _ in poller.poll(round(wait * 1000)):
        tap = owners[sock]

        def sink(value: object, tap: TopicTap = tap) -> None:
            assert isinstance(value, RawMessage)
            out.append((tap, Received(value, time.monotonic_ns())))

        tap.subscriber.drain(sock, sink, limit=10_000)
    return out
