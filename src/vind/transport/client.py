"""Talking to the directory: a DEALER with request ids, timeouts and retries.

:class:`DirectoryClient` blocks (tools, the CLI, tests); nodes use the non-blocking
:class:`~vind.transport.agent.DirectoryAgent` on the same channel. No REQ socket: a REQ wedges
for ever when the server dies mid-request, a DEALER does not, and a reply to an abandoned
request is recognised by its id and dropped.
"""

from __future__ import annotations

import logging
import secrets
import time
from collections.abc import Sequence
from dataclasses import dataclass

import zmq
from google.protobuf.message import DecodeError

from vind.errors import DirectoryError, ReceiveTimeout
from vind.msg.directory import (
    DirectoryEvent,
    DirectoryReply,
    DirectoryRequest,
    NodeRegistration,
)
from vind.transport.directory import EVENT_TOPIC
from vind.transport.options import DirectoryOptions, SecurityOptions, TransportOptions
from vind.transport.records import NodeEntry, TopicEntry
from vind.transport.security import CurveContext
from vind.transport.sockets import configure, connect, host_of, replace_wildcard_host

__all__ = ["DirectoryChannel", "DirectoryClient", "DirectoryEvents", "DirectoryInfo"]

log = logging.getLogger(__name__)


def resolve_events_endpoint(directory_endpoint: str, events_endpoint: str) -> str:
    """The events endpoint as this client reaches it (a wildcard host → the directory's host)."""
    host = host_of(directory_endpoint)
    if host is None:
        return events_endpoint
    return replace_wildcard_host(events_endpoint, host)


class DirectoryChannel:
    """A DEALER socket to the directory: send requests, read replies, never block.

    Args:
        context: the ``zmq.Context``.
        endpoint: the directory's endpoint.
        transport: heartbeats, reconnect intervals, linger.
        curve: CURVE context of the client (None: plain); the directory's key is pinned.
    """

    def __init__(
        self,
        context: zmq.Context[zmq.Socket[bytes]],
        endpoint: str,
        transport: TransportOptions,
        curve: CurveContext | None = None,
    ) -> None:
        self.endpoint = endpoint
        self._curve = curve
        self._context = context
        self._transport = transport
        self._next_id = secrets.randbits(48) + 1
        sock = context.socket(zmq.DEALER)
        try:
            configure(sock, transport, hwm=100)
            if curve is not None:
                curve.make_client(
                    sock, curve.keyring.require_public_key(curve.options.directory_key_name)
                )
            connect(sock, endpoint)
        except BaseException:
            sock.close(0)
            raise
        self.socket: zmq.Socket[bytes] = sock

    def send(self, request: DirectoryRequest) -> int | None:
        """Give the request a new id and send it; None if it cannot go out now."""
        rid = self._next_id
        self._next_id += 1
        request.request_id = rid
        try:
            self.socket.send(request.SerializeToString(), zmq.NOBLOCK)
        except zmq.Again:
            return None
        return rid

    def read(self) -> list[DirectoryReply]:
        """Replies waiting now (malformed ones logged and dropped)."""
        out: list[DirectoryReply] = []
        while True:
            try:
                data = self.socket.recv(zmq.NOBLOCK)
            except zmq.Again:
                return out
            reply = DirectoryReply()
            try:
                reply.ParseFromString(data)
            except DecodeError as err:
                log.warning("directory %s: malformed reply dropped: %s", self.endpoint, err)
                continue
            out.append(reply)

    def events_socket(self, events_endpoint: str) -> zmq.Socket[bytes]:
        """A SUB socket on the directory's events (CURVE-pinned like the channel)."""
        sock = self._context.socket(zmq.SUB)
        try:
            configure(sock, self._transport, hwm=10_000)
            if self._curve is not None:
                self._curve.make_client(
                    sock,
                    self._curve.keyring.require_public_key(self._curve.options.directory_key_name),
                )
            sock.setsockopt(zmq.SUBSCRIBE, EVENT_TOPIC)
            connect(sock, resolve_events_endpoint(self.endpoint, events_endpoint))
        except BaseException:
            sock.close(0)
            raise
        return sock

    def close(self) -> None:
        self.socket.close(0)


def parse_event(frames: list[bytes]) -> DirectoryEvent | None:
    """The event in a message of the events socket, None if malformed."""
    if len(frames) != 2 or frames[0] != EVENT_TOPIC:
        return None
    ev = DirectoryEvent()
    try:
        ev.ParseFromString(frames[1])
    except DecodeError:
        return None
    return ev


@dataclass(frozen=True, slots=True)
class DirectoryInfo:
    """What every reply says about the directory."""

    endpoint: str
    epoch: int
    uptime_s: float
    ttl_s: float
    events_endpoint: str


class DirectoryEvents:
    """Change events of the directory (node up / changed / down), for tools."""

    def __init__(self, socket: zmq.Socket[bytes], endpoint: str) -> None:
        self._socket = socket
        self.endpoint = endpoint

    def recv(self, timeout_s: float = 1.0) -> DirectoryEvent:
        """The next event (``ReceiveTimeout`` if none within ``timeout_s``)."""
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left < 0 or not self._socket.poll(max(1, round(left * 1000))):
                raise ReceiveTimeout(f"no directory event within {timeout_s} s ({self.endpoint})")
            ev = parse_event(self._socket.recv_multipart())
            if ev is not None:
                return ev

    def close(self) -> None:
        self._socket.close(0)


class DirectoryClient:
    """Blocking requests to the directory, for tools and tests.

    Args:
        options: the directory options (endpoint, timeouts, retries) or an endpoint.
        context: ``zmq.Context`` (None → a new one, terminated by :meth:`close`).
        transport: heartbeats, reconnect intervals, linger.
        security: CURVE options; the client authenticates with ``security.key_name or name``.
        name: the identity of the client in secure mode (its key name).
    """

    def __init__(
        self,
        options: DirectoryOptions | str | None = None,
        *,
        context: zmq.Context[zmq.Socket[bytes]] | None = None,
        transport: TransportOptions | None = None,
        security: SecurityOptions | None = None,
        name: str = "vind-tool",
    ) -> None:
        if isinstance(options, str):
            options = DirectoryOptions(endpoint=options)
        self.options = options or DirectoryOptions()
        if self.options.endpoint is None:
            raise DirectoryError("DirectoryOptions.endpoint is None: no directory to talk to")
        self.endpoint = self.options.endpoint
        self._own_context = context is None
        self._context = context if context is not None else zmq.Context()
        self._curve = (
            CurveContext(security, name, self._context)
            if security is not None and security.enabled
            else None
        )
        try:
            self._channel = DirectoryChannel(
                self._context, self.endpoint, transport or TransportOptions(), self._curve
            )
        except BaseException:
            self._close_rest()
            raise
        self.last: DirectoryInfo | None = None

    def request(
        self, request: DirectoryRequest, *, timeout_s: float | None = None
    ) -> DirectoryReply:
        """Send a request and wait for its reply, retrying after each timeout.

        Raises:
            DirectoryError: no reply after ``1 + retries`` attempts, or the directory refused.
        """
        per_try = self.options.request_timeout_s if timeout_s is None else timeout_s
        attempts = 1 + self.options.retries
        sock = self._channel.socket
        what = request.WhichOneof("request")
        sent: set[int] = set()  # a late reply to an earlier attempt is as good
        for _ in range(attempts):
            deadline = time.monotonic() + per_try
            rid = self._channel.send(request)
            while rid is None and time.monotonic() < deadline:
                sock.poll(10, zmq.POLLOUT)
                rid = self._channel.send(request)
            if rid is not None:
                sent.add(rid)
            while sent:
                left = deadline - time.monotonic()
                if left <= 0 or not sock.poll(max(1, round(left * 1000)), zmq.POLLIN):
                    break
                for reply in self._channel.read():
                    if reply.request_id in sent:
                        self.last = DirectoryInfo(
                            self.endpoint,
                            reply.epoch,
                            reply.uptime_s,
                            reply.ttl_s,
                            reply.events_endpoint,
                        )
                        if reply.error and not reply.superseded:
                            raise DirectoryError(f"directory {self.endpoint}: {reply.error}")
                        return reply
        raise DirectoryError(
            f"directory {self.endpoint}: no reply to {what} within {per_try} s "
            f"({attempts} attempt(s)); is `vind directory` running there?"
        )

    # --- the requests -------------------------------------------------------------------------

    def ping(self) -> DirectoryInfo:
        """Epoch, uptime, TTL and events endpoint of the directory."""
        req = DirectoryRequest()
        req.ping.SetInParent()
        self.request(req)
        assert self.last is not None
        return self.last

    def register(self, registration: NodeRegistration) -> DirectoryReply:
        req = DirectoryRequest()
        req.register.CopyFrom(registration)
        return self.request(req)

    def refresh(self, name: str, instance: int) -> DirectoryReply:
        req = DirectoryRequest()
        req.refresh.name = name
        req.refresh.instance = instance
        return self.request(req)

    def unregister(self, name: str, instance: int) -> None:
        req = DirectoryRequest()
        req.unregister.name = name
        req.unregister.instance = instance
        self.request(req)

    def lookup(
        self, topics: Sequence[str] | str | None = None, *, with_schemas: bool = False
    ) -> list[TopicEntry]:
        """Publishers and subscribers of some topics (all topics if None)."""
        if isinstance(topics, str):
            topics = [topics]
        req = DirectoryRequest()
        req.lookup.topics.extend(topics or [])
        req.lookup.with_schemas = with_schemas
        reply = self.request(req)
        schemas = {s.message_type: s.schema for s in reply.schemas} if with_schemas else None
        return [TopicEntry.from_proto(t, schemas) for t in reply.topics]

    def list_topics(self, *, with_schemas: bool = True) -> list[TopicEntry]:
        """Every topic published or subscribed: type, publishers with endpoints, schema."""
        return self.lookup(None, with_schemas=with_schemas)

    def list_nodes(self) -> list[NodeEntry]:
        """Every registered node."""
        req = DirectoryRequest()
        req.list_nodes.SetInParent()
        return [NodeEntry.from_proto(n) for n in self.request(req).nodes]

    def schemas(self) -> dict[str, bytes]:
        """Schemas (``FileDescriptorSet``) of the types of every published topic, by type."""
        return {t.message_type: t.schema for t in self.list_topics() if t.schema}

    def events(self) -> DirectoryEvents:
        """Subscribe to the directory's change events (asks the directory where they are)."""
        info = self.last or self.ping()
        return DirectoryEvents(
            self._channel.events_socket(info.events_endpoint), info.events_endpoint
        )

    def close(self) -> None:
        self._channel.close()
        self._close_rest()

    def _close_rest(self) -> None:
        if self._curve is not None:
            self._curve.close()
            self._curve = None
        if self._own_context and not self._context.closed:
            self._context.term()

    def __enter__(self) -> DirectoryClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
