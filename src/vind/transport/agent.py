"""A node's side of the directory protocol, non-blocking, driven by the node's own loop.

Every ``refresh_s`` the agent refreshes the node's registration and looks up every topic the
node subscribes to (the safety net behind the events); it registers again at once when the
directory answers with a new epoch, when a refresh finds the node unknown, or when the node's
publications change. Requests time out and are retried without ever blocking the node: while
the directory is down, data keeps flowing on the connections already made.

Lookups made before a restarted directory is one TTL old may miss nodes that have not yet
registered again; they only add connections (``authoritative=False``). Later lookups also close
connections to publishers that are gone.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import zmq

from vind.msg.directory import (
    DIRECTORY_EVENT_KIND_NODE_DOWN,
    DirectoryReply,
    DirectoryRequest,
    NodeRegistration,
)
from vind.transport.client import DirectoryChannel, parse_event
from vind.transport.options import DirectoryOptions, TransportOptions
from vind.transport.records import PublisherEntry
from vind.transport.security import CurveContext

__all__ = ["DirectoryAgent"]

log = logging.getLogger(__name__)

#: ``on_publishers(topic, publishers, authoritative)``
PublishersCallback = Callable[[str, list[PublisherEntry], bool], None]


@dataclass(slots=True)
class _Pending:
    kind: str
    request: DirectoryRequest
    deadline: float
    retries: int
    gen: int = 0


class DirectoryAgent:
    """Registration, refresh, lookups and events of one node.

    Args:
        context: the ``zmq.Context``.
        options: directory options (endpoint, refresh period, timeouts, retries).
        transport: socket options.
        curve: the node's CURVE context (None: plain).
        name, instance: the node.
        registration: builds the node's full registration (called when registering).
        on_publishers: the publishers of a watched topic, from a lookup.
        on_node_down: ``(node, instance)`` went down (unregistered, expired or replaced).
        on_socket: ``(socket, added)`` for the node's poller.
        on_fatal: the node's name was taken over by a newer instance.
    """

    def __init__(
        self,
        context: zmq.Context[zmq.Socket[bytes]],
        options: DirectoryOptions,
        transport: TransportOptions,
        curve: CurveContext | None,
        *,
        name: str,
        instance: int,
        registration: Callable[[], NodeRegistration],
        on_publishers: PublishersCallback,
        on_node_down: Callable[[str, int], None],
        on_socket: Callable[[zmq.Socket[bytes], bool], None],
        on_fatal: Callable[[str], None],
    ) -> None:
        assert options.endpoint is not None
        self.options = options
        self.name = name
        self.instance = instance
        self._registration = registration
        self._on_publishers = on_publishers
        self._on_node_down = on_node_down
        self._on_socket = on_socket
        self._on_fatal = on_fatal
        self.channel = DirectoryChannel(context, options.endpoint, transport, curve)
        on_socket(self.channel.socket, True)
        self._events: zmq.Socket[bytes] | None = None
        self.events_endpoint = ""
        self.epoch = 0
        self._gen = 0
        self._registered_gen = -1
        self._register_now = True
        self._lookup_due = True
        self._next_tick = 0.0
        self._pending: dict[int, _Pending] = {}
        self._watched: set[str] = set()
        self._last_reply = -1e9
        self.superseded = False
        self.registrations = 0
        self.epoch_changes = 0
        self.failures = 0
        self.last_error = ""

    # --- what the node tells the agent --------------------------------------------------------

    def registration_changed(self) -> None:
        """The node's publications or subscriptions changed: register again soon."""
        self._gen += 1
        self._register_now = True

    def watch(self, topic: str) -> None:
        """Look ``topic`` up from now on."""
        if topic not in self._watched:
            self._watched.add(topic)
            self._lookup_due = True

    def unwatch(self, topic: str) -> None:
        self._watched.discard(topic)

    @property
    def registered(self) -> bool:
        """The directory of the current epoch holds the node's current registration."""
        return self.epoch != 0 and self._registered_gen == self._gen

    def connected(self, now: float | None = None) -> bool:
        """A reply came within the last two refresh periods."""
        t = time.monotonic() if now is None else now
        return t - self._last_reply < 2 * self.options.refresh_s + self.options.request_timeout_s

    @property
    def sockets(self) -> list[zmq.Socket[bytes]]:
        return [s for s in (self.channel.socket, self._events) if s is not None]

    # --- the loop -----------------------------------------------------------------------------

    def _send(
        self, kind: str, req: DirectoryRequest, now: float, retries: int, gen: int = 0
    ) -> bool:
        rid = self.channel.send(req)
        if rid is None:
            self.last_error = f"directory {self.channel.endpoint} not reachable"
            return False
        self._pending[rid] = _Pending(kind, req, now + self.options.request_timeout_s, retries, gen)
        return True

    def _in_flight(self, kind: str) -> bool:
        return any(p.kind == kind for p in self._pending.values())

    def tick(self, now: float) -> float:
        """Time-driven work; returns when it next needs to run (``time.monotonic`` seconds)."""
        for rid, p in list(self._pending.items()):
            if now >= p.deadline:
                del self._pending[rid]
                if p.retries > 0:
                    self._send(p.kind, p.request, now, p.retries - 1, p.gen)
                else:
                    self.failures += 1
                    self.last_error = (
                        f"directory {self.channel.endpoint}: no reply to {p.kind} "
                        f"within {self.options.request_timeout_s} s"
                    )
                    log.debug("%s", self.last_error)
        periodic = now >= self._next_tick
        if periodic:
            self._next_tick = now + self.options.refresh_s
        if not self.superseded:
            if self._registered_gen != self._gen:
                if (periodic or self._register_now) and not self._in_flight("register"):
                    req = DirectoryRequest()
                    req.register.CopyFrom(self._registration())
                    if self._send("register", req, now, self.options.retries, self._gen):
                        self._register_now = False
            elif periodic and not self._in_flight("refresh"):
                req = DirectoryRequest()
                req.refresh.name = self.name
                req.refresh.instance = self.instance
                self._send("refresh", req, now, 0)
        if (periodic or self._lookup_due) and self._watched and not self._in_flight("lookup"):
            req = DirectoryRequest()
            req.lookup.topics.extend(sorted(self._watched))
            if self._send("lookup", req, now, self.options.retries):
                self._lookup_due = False
        nxt = self._next_tick
        for p in self._pending.values():
            nxt = min(nxt, p.deadline)
        return nxt

    def handle(self, sock: zmq.Socket[bytes]) -> None:
        """Read a socket of the agent that the node's poller found readable."""
        if sock is self.channel.socket:
            for reply in self.channel.read():
                self._on_reply(reply)
        elif sock is self._events:
            for _ in range(1000):
                try:
                    frames = sock.recv_multipart(zmq.NOBLOCK)
                except zmq.Again:
                    break
                self._on_event(frames)

    def _on_reply(self, reply: DirectoryReply) -> None:
        p = self._pending.pop(reply.request_id, None)
        if p is None:
            return  # a reply to a request given up on
        self._last_reply = time.monotonic()
        if reply.epoch != self.epoch:
            if self.epoch:
                log.info(
                    "%s: directory %s restarted (epoch %016x → %016x): registering again",
                    self.name,
                    self.channel.endpoint,
                    self.epoch,
                    reply.epoch,
                )
            self.epoch_changes += 1
            self.epoch = reply.epoch
            self._registered_gen = -1
            self._register_now = True
            self._lookup_due = True
        if reply.events_endpoint and reply.events_endpoint != self.events_endpoint:
            self._connect_events(reply.events_endpoint)
        if reply.superseded:
            self._fatal(
                f"node name {self.name!r} was taken over by a newer instance at the directory; "
                "this instance stops registering"
            )
            return
        if reply.error:
            self.last_error = f"directory {self.channel.endpoint}: {reply.error}"
            log.warning("%s: %s", self.name, self.last_error)
            return
        if p.kind == "register":
            self._registered_gen = p.gen
            self.registrations += 1
            self._register_now = self._gen != p.gen
        elif p.kind == "refresh" and not reply.known:
            log.info(
                "%s: directory does not know this node (expired?): registering again", self.name
            )
            self._registered_gen = -1
            self._register_now = True
        elif p.kind == "lookup":
            authoritative = reply.uptime_s >= reply.ttl_s
            for t in reply.topics:
                if t.topic in self._watched:
                    entries = [PublisherEntry.from_proto(x) for x in t.publishers]
                    self._on_publishers(t.topic, entries, authoritative)

    def _on_event(self, frames: list[bytes]) -> None:
        ev = parse_event(frames)
        if ev is None:
            return
        if ev.epoch != self.epoch:
            self._next_tick = 0.0  # a new directory: refresh now, learn its epoch
            self._lookup_due = True
            return
        if ev.node == self.name and ev.instance == self.instance:
            if ev.kind == DIRECTORY_EVENT_KIND_NODE_DOWN and ev.reason == "expired":
                self._registered_gen = -1
                self._register_now = True
            return
        if ev.kind == DIRECTORY_EVENT_KIND_NODE_DOWN:
            self._on_node_down(ev.node, ev.instance)
        if self._watched.intersection(ev.topics):
            self._lookup_due = True

    def _connect_events(self, endpoint: str) -> None:
        if self._events is not None:
            self._on_socket(self._events, False)
            self._events.close(0)
            self._events = None
        try:
            self._events = self.channel.events_socket(endpoint)
        except Exception as err:  # a bad endpoint must not stop the node; lookups go on
            self.last_error = f"directory events {endpoint}: {err}"
            log.warning("%s: %s", self.name, self.last_error)
            return
        self.events_endpoint = endpoint
        self._on_socket(self._events, True)

    def _fatal(self, message: str) -> None:
        if not self.superseded:
            self.superseded = True
            self.last_error = message
            log.error("%s: %s", self.name, message)
            self._on_fatal(message)

    @property
    def wants_tick(self) -> bool:
        """Work is waiting that need not wait for the period (registration, lookup)."""
        return (self._register_now and not self._in_flight("register")) or (
            self._lookup_due and bool(self._watched) and not self._in_flight("lookup")
        )

    def close(self, *, unregister: bool = True, timeout_s: float = 0.2) -> None:
        """Unregister (best effort, waits at most ``timeout_s``) and close the sockets."""
        if unregister and self.epoch and not self.superseded:
            req = DirectoryRequest()
            req.unregister.name = self.name
            req.unregister.instance = self.instance
            rid = self.channel.send(req)
            deadline = time.monotonic() + timeout_s
            while rid is not None:
                left = deadline - time.monotonic()
                if left <= 0 or not self.channel.socket.poll(max(1, round(left * 1000))):
                    break
                if any(r.request_id == rid for r in self.channel.read()):
                    break
        for sock in self.sockets:
            self._on_socket(sock, False)
        if self._events is not None:
            self._events.close(0)
            self._events = None
        self.channel.close()
