"""A subscriber's connections: one SUB socket per publisher of its topic, made, replaced and
closed as the directory's publisher list changes, each pinning its publisher's key in secure
mode. :class:`~vind.transport.subscriber.Subscriber` reads from them."""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import zmq

from vind.errors import SecurityError, TransportError
from vind.transport.codec import MessageType
from vind.transport.framing import topic_frame
from vind.transport.options import TransportOptions
from vind.transport.records import PublisherEntry
from vind.transport.security import CurveContext
from vind.transport.sockets import configure, connect
from vind.transport.stats import StreamStats

__all__ = ["MAX_CONNECTIONS_PER_TOPIC", "Connection", "PublisherLinks"]

#: Most publisher connections (one socket each) a subscriber keeps for one topic: a directory
#: listing more (a hostile or broken registration) must not exhaust the process's files.
MAX_CONNECTIONS_PER_TOPIC = 64

# the subscriber's logger: connecting and disconnecting are part of what a subscriber logs
log = logging.getLogger("vind.transport.subscriber")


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


class PublisherLinks:
    """The publisher connections of one topic's subscriber (see
    :class:`~vind.transport.subscriber.Subscriber` for the arguments)."""

    def __init__(
        self,
        context: zmq.Context[zmq.Socket[bytes]],
        topic: str,
        mtype: MessageType | None,
        options: TransportOptions,
        hwm: int,
        latest_only: bool,
        security: CurveContext | None,
        on_socket: Callable[[zmq.Socket[bytes], bool], None] | None,
        stats: StreamStats,
    ) -> None:
        self._context = context
        self.options = options
        self.topic = topic
        self.type = mtype
        self.hwm = hwm
        self.latest_only = latest_only
        self.security = security
        self.secure = security is not None
        self._on_socket = on_socket
        self._topic_frame = topic_frame(topic)
        self.stats = stats
        self._conns: dict[zmq.Socket[bytes], Connection] = {}
        self._by_endpoint: dict[str, Connection] = {}
        self._poller = zmq.Poller()
        self._closed = False
        self._single: Connection | None = None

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
        if len(self._by_endpoint) >= MAX_CONNECTIONS_PER_TOPIC:
            raise TransportError(
                f"topic {self.topic!r}: already {len(self._by_endpoint)} publisher connections, "
                f"at most {MAX_CONNECTIONS_PER_TOPIC}; not connecting to {endpoint}"
            )
        authenticated = False
        allowed = True
        try:
            sock = self._context.socket(zmq.SUB)
        except zmq.ZMQError as err:  # EMFILE: too many open files
            raise TransportError(
                f"topic {self.topic!r}: cannot open a socket for {endpoint}: {err}"
            ) from err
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
        if len(wanted) > MAX_CONNECTIONS_PER_TOPIC:
            # keep the connections there are, then the first listed, up to the cap
            keep = [e for e in wanted if e in self._by_endpoint]
            keep += [e for e in wanted if e not in self._by_endpoint]
            dropped = len(wanted) - MAX_CONNECTIONS_PER_TOPIC
            wanted = {e: wanted[e] for e in keep[:MAX_CONNECTIONS_PER_TOPIC]}
            self.stats.last_error = (
                f"topic {self.topic!r}: the directory lists {dropped + len(wanted)} publisher "
                f"endpoints, at most {MAX_CONNECTIONS_PER_TOPIC} are connected"
            )
            log.warning("%s", self.stats.last_error)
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

    def close(self) -> None:
        for endpoint in list(self._by_endpoint):
            self.disconnect(endpoint)
        self._closed = True

    @property
    def closed(self) -> bool:
        return self._closed
