"""The directory service: who publishes what, where; soft state with a TTL and an epoch.

Nodes register (name, host, pid, instance, endpoints, the topics they publish with type and
schema, the topics they subscribe to) and refresh the registration every ``refresh_s`` (less
than the TTL); a registration not refreshed within ``ttl_s`` expires, so a dead node disappears
by itself. The directory draws a random epoch at start and puts it into every reply and event: a
node that sees a new epoch registers everything again, so a restarted directory loses nothing.
Data never goes through the directory: while it is down, data keeps flowing peer to peer; only
new lookups wait for it.

Requests come in on a ROUTER socket (clients use DEALER with request ids, timeouts and retries),
changes go out on a PUB socket as :class:`~vind.msg.directory.DirectoryEvent`. The directory
keeps each message type's schema (a ``FileDescriptorSet``) so tools decode any topic.

Run it standalone (``vind directory``) or embedded (:meth:`DirectoryServer.start` runs it in a
thread).
"""

from __future__ import annotations

import logging
import secrets
import threading
import time
from dataclasses import dataclass, field

import zmq
from google.protobuf.message import DecodeError

from vind.errors import TransportError, VindError
from vind.msg import MESSAGE_TYPES, schema_of
from vind.msg.directory import (
    DIRECTORY_EVENT_KIND_NODE_CHANGED,
    DIRECTORY_EVENT_KIND_NODE_DOWN,
    DIRECTORY_EVENT_KIND_NODE_UP,
    DirectoryEvent,
    DirectoryReply,
    DirectoryRequest,
    NodeRegistration,
)
from vind.transport.framing import check_node_name, check_topic
from vind.transport.options import (
    DEFAULT_DIRECTORY_ENDPOINT,
    SecurityOptions,
    TransportOptions,
)
from vind.transport.security import CurveContext
from vind.transport.sockets import bind, configure, connectable, host_of

__all__ = [
    "EVENT_TOPIC",
    "MAX_FIELD_BYTES",
    "MAX_PUBLICATIONS",
    "MAX_SCHEMA_BYTES",
    "MAX_SUBSCRIPTIONS",
    "DirectoryServer",
]

log = logging.getLogger(__name__)

#: Frame 0 of every event on the directory's PUB socket.
EVENT_TOPIC = b"vind.directory\0"
_RETIRED_MAX = 16
#: Most node names whose replaced instances are remembered (the oldest are forgotten first):
#: the table must not grow with every name a client ever registered.
_RETIRED_NAMES_MAX = 4096

#: What one registration may hold. A registration beyond these is refused with the reason:
#: one client must not make every subscriber of a topic open a thousand sockets (a subscriber
#: also caps its connections per topic), nor fill the directory's memory.
MAX_PUBLICATIONS = 256
MAX_SUBSCRIPTIONS = 256
MAX_FIELD_BYTES = 1024  # host, endpoint, message type, public key
MAX_SCHEMA_BYTES = 1 << 20


@dataclass(slots=True)
class _Record:
    reg: NodeRegistration
    registered_at: float
    expires_at: float
    authenticated_as: str
    published: frozenset[str] = field(default_factory=frozenset)


def _events_address(endpoint: str) -> str:
    """Default events address next to the ROUTER's bound endpoint."""
    host = host_of(endpoint)
    if host is not None:
        return f"tcp://{host}:*"
    return endpoint + "-events"


def _topics_of(rec: _Record | None, publishing: bool) -> set[str]:
    if rec is None:
        return set()
    if publishing:
        return set(rec.published)
    return set(rec.reg.subscriptions)


def _oversized(reg: NodeRegistration) -> str:
    """What of a registration is beyond the directory's limits ("" if nothing)."""
    if len(reg.publications) > MAX_PUBLICATIONS:
        return f"{len(reg.publications)} publications, at most {MAX_PUBLICATIONS}"
    if len(reg.subscriptions) > MAX_SUBSCRIPTIONS:
        return f"{len(reg.subscriptions)} subscriptions, at most {MAX_SUBSCRIPTIONS}"
    fields = [("host", reg.host), ("public_key", reg.public_key)]
    for p in reg.publications:
        fields += [("endpoint", p.endpoint), ("message_type", p.message_type)]
        if len(p.schema) > MAX_SCHEMA_BYTES:
            return f"a schema of {len(p.schema)} bytes, at most {MAX_SCHEMA_BYTES}"
    for what, value in fields:
        if len(value) > MAX_FIELD_BYTES:
            return f"a {what} of {len(value)} characters, at most {MAX_FIELD_BYTES}"
    return ""


class DirectoryServer:
    """The directory, served by a thread (``start``/``stop``) or the calling thread (``run``).

    Args:
        endpoint: the ROUTER's bind address (``tcp://0.0.0.0:5550``; port ``*`` for a random
            one, see :attr:`endpoint` after start).
        ttl_s: time-to-live of a registration.
        events_endpoint: bind address of the events PUB; None → next to ``endpoint``
            (tcp: same host, random port; ipc/inproc: ``endpoint + "-events"``). Replies carry
            it, so clients need not know it.
        context: ``zmq.Context`` to use (shared with in-process nodes); None → a new one.
        security: CURVE options; when enabled only known keys may talk to the directory and a
            node registers only under the name its key authenticates.
        transport: heartbeats, reconnect intervals and linger of the sockets.
    """

    def __init__(
        self,
        endpoint: str = DEFAULT_DIRECTORY_ENDPOINT,
        *,
        ttl_s: float = 3.0,
        events_endpoint: str | None = None,
        context: zmq.Context[zmq.Socket[bytes]] | None = None,
        security: SecurityOptions | None = None,
        transport: TransportOptions | None = None,
    ) -> None:
        if not ttl_s > 0:
            raise ValueError(f"DirectoryServer.ttl_s: expected a positive number, got {ttl_s}")
        self._address = endpoint
        self._events_address = events_endpoint
        self.ttl_s = float(ttl_s)
        self._own_context = context is None
        self._context = context if context is not None else zmq.Context()
        self._security = security if security is not None and security.enabled else None
        self._transport = transport or TransportOptions()
        self.epoch = 0
        self.endpoint = ""
        self.events_endpoint = ""
        self.secure = self._security is not None
        self._nodes: dict[str, _Record] = {}
        self._schemas: dict[str, bytes] = {}
        self._retired: dict[str, list[int]] = {}
        # topic → names of the nodes publishing / subscribing to it (insertion ordered), so a
        # lookup costs what it returns, not the number of registrations
        self._publishing: dict[str, dict[str, None]] = {}
        self._subscribing: dict[str, dict[str, None]] = {}
        self._started_at = 0.0
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self._ctl_addr = f"inproc://vind-directory-ctl-{secrets.token_hex(6)}"
        self._curve: CurveContext | None = None
        self.requests = 0

    # --- life cycle ---------------------------------------------------------------------------

    def start(self, timeout_s: float = 5.0) -> DirectoryServer:
        """Bind and serve in a thread; returns when bound (``TransportError`` on failure)."""
        if self._thread is not None:
            raise TransportError("directory already started")
        self._stop.clear()
        self._ready.clear()
        self._thread = threading.Thread(target=self.run, name="vind-directory", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise TransportError(f"directory at {self._address} did not start in {timeout_s} s")
        if self._error is not None:
            self._thread.join(timeout_s)
            self._thread = None
            if self._own_context and not self._context.closed:
                self._context.term()
            err = self._error
            if isinstance(err, VindError):
                raise err
            raise TransportError(f"directory at {self._address}: {err}") from err
        return self

    def stop(self) -> None:
        """Stop serving and close the sockets (and the context if the server made it)."""
        thread = self._thread
        if thread is not None:
            self._stop.set()
            ctl = self._context.socket(zmq.PAIR)
            ctl.setsockopt(zmq.LINGER, 0)
            try:
                ctl.connect(self._ctl_addr)
                ctl.send(b"stop", zmq.NOBLOCK)
            except zmq.ZMQError:
                pass
            finally:
                thread.join(5.0)
                ctl.close(0)
            self._thread = None
        if self._own_context and not self._context.closed:
            self._context.term()

    def __enter__(self) -> DirectoryServer:
        if self._thread is None:
            self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def run(self) -> None:
        """Serve in the calling thread until :meth:`stop` (or the stop event) is set."""
        try:
            sockets = self._open()
        except BaseException as err:
            self._error = err
            self._ready.set()
            return
        router, events, ctl = sockets
        self._ready.set()
        log.info(
            "directory: serving on %s, events on %s, TTL %.3g s, epoch %016x%s",
            self.endpoint,
            self.events_endpoint,
            self.ttl_s,
            self.epoch,
            " (CURVE)" if self.secure else " (plain, no CURVE)",
        )
        poller = zmq.Poller()
        poller.register(router, zmq.POLLIN)
        poller.register(ctl, zmq.POLLIN)
        try:
            while not self._stop.is_set():
                wait_s = self._expire(events)
                ready = dict(poller.poll(max(1, round(wait_s * 1000))))
                if ctl in ready:
                    break
                if router in ready:
                    for _ in range(1000):
                        try:
                            frames = router.recv_multipart(zmq.NOBLOCK, copy=False)
                        except zmq.Again:
                            break
                        self._serve(router, events, frames)
        except zmq.ContextTerminated:
            pass
        finally:
            for s in (router, events, ctl):
                s.close(0)
            if self._curve is not None:
                self._curve.close()
                self._curve = None
            log.info("directory: stopped (epoch %016x)", self.epoch)

    def _open(self) -> tuple[zmq.Socket[bytes], zmq.Socket[bytes], zmq.Socket[bytes]]:
        ctx = self._context
        if self._security is not None:
            self._curve = CurveContext(
                self._security, self._security.key_name or self._security.directory_key_name, ctx
            )
        router = ctx.socket(zmq.ROUTER)
        events = ctx.socket(zmq.PUB)
        ctl = ctx.socket(zmq.PAIR)
        try:
            for s in (router, events):
                configure(s, self._transport, hwm=10_000)
            router.setsockopt(zmq.ROUTER_MANDATORY, 0)
            # no ZMTP heartbeats on the ROUTER: libzmq 4.3 can abort (``!_io_error``,
            # stream_engine_base.cpp, libzmq issue 4364) when a heartbeat timer fires on a
            # connection a client flood has just broken; the directory's liveness is the
            # registrations' TTL and the clients' own timeouts and retries
            router.setsockopt(zmq.HEARTBEAT_IVL, 0)
            if self._curve is not None:
                self._curve.make_server(router, "directory", None)
                self._curve.make_server(events, "directory events", None)
            self.endpoint = connectable(bind(router, self._address), self._transport)
            events_address = self._events_address or _events_address(self.endpoint)
            self.events_endpoint = connectable(bind(events, events_address), self._transport)
            ctl.setsockopt(zmq.LINGER, 0)
            ctl.bind(self._ctl_addr)
        except BaseException:
            for s in (router, events, ctl):
                s.close(0)
            if self._curve is not None:
                self._curve.close()
                self._curve = None
            raise
        self.epoch = secrets.randbits(64) | 1
        self._started_at = time.monotonic()
        self._nodes.clear()
        self._schemas.clear()
        # Vind's own message types decode with Vind's own schemas, whoever registers another
        self._schemas.update({name: schema_of(cls) for name, cls in MESSAGE_TYPES.items()})
        self._retired.clear()
        self._publishing.clear()
        self._subscribing.clear()
        return router, events, ctl

    def _index(self, name: str, old: _Record | None, new: _Record | None) -> None:
        """Update the topic index for node ``name`` going from ``old`` to ``new`` (None: none)."""
        for index, publishing in ((self._publishing, True), (self._subscribing, False)):
            before = _topics_of(old, publishing)
            after = _topics_of(new, publishing)
            for t in before - after:
                names = index.get(t)
                if names is not None:
                    names.pop(name, None)
                    if not names:
                        del index[t]
            for t in after - before:
                index.setdefault(t, {})[name] = None

    # --- state --------------------------------------------------------------------------------

    def _emit(
        self,
        events: zmq.Socket[bytes],
        kind: int,
        rec: _Record,
        topics: frozenset[str],
        reason: str = "",
    ) -> None:
        ev = DirectoryEvent(
            epoch=self.epoch,
            kind=kind,  # type: ignore[arg-type]
            node=rec.reg.name,
            instance=rec.reg.instance,
            topics=sorted(topics),
            reason=reason,
        )
        try:
            events.send_multipart([EVENT_TOPIC, ev.SerializeToString()], zmq.NOBLOCK)
        except zmq.ZMQError as err:  # pragma: no cover - PUB does not block
            log.warning("directory: cannot send event: %s", err)

    def _expire(self, events: zmq.Socket[bytes]) -> float:
        """Drop expired registrations; returns seconds until the next expiry (≤ 0.25)."""
        now = time.monotonic()
        wait = 0.25
        for name, rec in list(self._nodes.items()):
            left = rec.expires_at - now
            if left <= 0:
                del self._nodes[name]
                self._index(name, rec, None)
                log.info(
                    "directory: %s (instance %016x, pid %d on %s) expired",
                    name,
                    rec.reg.instance,
                    rec.reg.pid,
                    rec.reg.host,
                )
                self._emit(events, DIRECTORY_EVENT_KIND_NODE_DOWN, rec, rec.published, "expired")
            else:
                wait = min(wait, left)
        return wait

    def _serve(
        self, router: zmq.Socket[bytes], events: zmq.Socket[bytes], frames: list[zmq.Frame]
    ) -> None:
        self.requests += 1
        if len(frames) != 2:
            log.warning("directory: dropped a request of %d frames, expected 1", len(frames) - 1)
            return
        identity, body = frames
        user = ""
        if self.secure:
            try:
                user = str(body.get("User-Id"))
            except zmq.ZMQError:
                user = ""
        req = DirectoryRequest()
        reply = DirectoryReply(
            epoch=self.epoch,
            uptime_s=time.monotonic() - self._started_at,
            ttl_s=self.ttl_s,
            events_endpoint=self.events_endpoint,
        )
        try:
            req.ParseFromString(body.bytes)
        except DecodeError as err:
            reply.error = f"malformed request ({len(body.bytes)} bytes): {err}"
        else:
            reply.request_id = req.request_id
            which = req.WhichOneof("request")
            try:
                if which == "register":
                    self._register(req.register, user, reply, events)
                elif which == "refresh":
                    self._refresh(req.refresh.name, req.refresh.instance, user, reply)
                elif which == "unregister":
                    self._unregister(req.unregister.name, req.unregister.instance, user, events)
                elif which == "lookup":
                    self._lookup(list(req.lookup.topics), req.lookup.with_schemas, reply)
                elif which == "list_nodes":
                    self._list_nodes(reply)
                elif which == "ping":
                    pass
                else:
                    reply.error = "empty request"
            except VindError as err:
                reply.error = str(err)
        if reply.error:
            log.warning("directory: request refused: %s", reply.error)
        try:
            router.send_multipart([identity.bytes, reply.SerializeToString()], zmq.NOBLOCK)
        except zmq.ZMQError as err:
            log.debug("directory: reply not sent: %s", err)

    def _register(
        self,
        reg: NodeRegistration,
        user: str,
        reply: DirectoryReply,
        events: zmq.Socket[bytes],
    ) -> None:
        check_node_name(reg.name)
        if self.secure:
            if reg.name != user:
                reply.error = f"authenticated as {user!r}, cannot register node {reg.name!r}"
                return
            assert self._curve is not None
            key = self._curve.keyring.public_key(user)
            reg.public_key = key.decode() if key else ""
        if reg.instance in self._retired.get(reg.name, ()):
            reply.superseded = True
            reply.error = f"node {reg.name!r}: instance {reg.instance:016x} was replaced"
            return
        too_big = _oversized(reg)
        if too_big:
            reply.error = f"node {reg.name!r}: registration refused: {too_big}"
            return
        published = set()
        for p in reg.publications:
            check_topic(p.topic)
            if self._security is not None and not self._security.may_publish(p.topic, user):
                # the subscribers refuse such messages anyway; refusing the registration keeps
                # the key from being listed as a publisher of the topic at all
                names = self._security.topic_publishers.get(p.topic)
                why = (
                    "not in security.allow, which allow_unlisted: false closes"
                    if names is None
                    else f"security.allow: {', '.join(names) or 'nobody'}"
                )
                reply.error = f"node {reg.name!r}: may not publish {p.topic!r} ({why})"
                return
            if not p.endpoint or not p.message_type:
                reply.error = f"node {reg.name!r}: publication {p.topic!r} lacks endpoint or type"
                return
            if p.schema:
                known = self._schemas.get(p.message_type)
                if p.message_type in MESSAGE_TYPES:
                    if known != p.schema:
                        log.warning(
                            "directory: %s registers another schema of Vind's own %s "
                            "(ignored: Vind's own is kept)",
                            reg.name,
                            p.message_type,
                        )
                else:
                    if known is not None and known != p.schema:
                        log.warning(
                            "directory: %s registers another schema of %s (schema replaced)",
                            reg.name,
                            p.message_type,
                        )
                    self._schemas[p.message_type] = p.schema
                p.schema = b""
            published.add(p.topic)
        for t in reg.subscriptions:
            check_topic(t)
        now = time.monotonic()
        rec = _Record(reg, now, now + self.ttl_s, user, frozenset(published))
        old = self._nodes.get(reg.name)
        self._nodes[reg.name] = rec
        self._index(reg.name, old, rec)
        reply.known = True
        if old is None:
            log.info(
                "directory: %s up (instance %016x, pid %d on %s; publishes %s)",
                reg.name,
                reg.instance,
                reg.pid,
                reg.host,
                ", ".join(sorted(published)) or "nothing",
            )
            self._emit(events, DIRECTORY_EVENT_KIND_NODE_UP, rec, rec.published)
        elif old.reg.instance != reg.instance:
            retired = self._retired.pop(reg.name, [])
            retired.append(old.reg.instance)
            del retired[:-_RETIRED_MAX]
            self._retired[reg.name] = retired  # the most recently used name goes last
            while len(self._retired) > _RETIRED_NAMES_MAX:
                del self._retired[next(iter(self._retired))]
            log.info(
                "directory: %s restarted (instance %016x replaces %016x)",
                reg.name,
                reg.instance,
                old.reg.instance,
            )
            self._emit(events, DIRECTORY_EVENT_KIND_NODE_DOWN, old, old.published, "replaced")
            self._emit(events, DIRECTORY_EVENT_KIND_NODE_UP, rec, rec.published)
        elif old.reg != reg:
            self._emit(
                events, DIRECTORY_EVENT_KIND_NODE_CHANGED, rec, old.published | rec.published
            )

    def _refresh(self, name: str, instance: int, user: str, reply: DirectoryReply) -> None:
        if self.secure and user != name:
            # a key keeping another node's registration alive would hide that node's death
            reply.error = f"authenticated as {user!r}, cannot refresh node {name!r}"
            return
        rec = self._nodes.get(name)
        if rec is not None and rec.reg.instance == instance:
            rec.expires_at = time.monotonic() + self.ttl_s
            reply.known = True
        elif instance in self._retired.get(name, ()):
            reply.superseded = True

    def _unregister(self, name: str, instance: int, user: str, events: zmq.Socket[bytes]) -> None:
        rec = self._nodes.get(name)
        if rec is None or rec.reg.instance != instance:
            return
        if self.secure and user != name:
            raise TransportError(f"authenticated as {user!r}, cannot unregister {name!r}")
        del self._nodes[name]
        self._index(name, rec, None)
        log.info("directory: %s unregistered", name)
        self._emit(events, DIRECTORY_EVENT_KIND_NODE_DOWN, rec, rec.published, "unregistered")

    def registered_nodes(self) -> list[str]:
        """Names of the nodes registered now (read from another thread: a snapshot)."""
        return list(self._nodes)

    def _lookup(self, topics: list[str], with_schemas: bool, reply: DirectoryReply) -> None:
        wanted = topics or sorted(set(self._publishing) | set(self._subscribing))
        types: set[str] = set()
        for topic in wanted:
            info = reply.topics.add(topic=topic)
            for name in self._publishing.get(topic, ()):
                r = self._nodes[name].reg
                for p in r.publications:
                    if p.topic != topic:
                        continue
                    info.publishers.add(
                        node=r.name,
                        instance=r.instance,
                        host=r.host,
                        pid=r.pid,
                        endpoint=p.endpoint,
                        message_type=p.message_type,
                        secure=r.secure,
                        public_key=r.public_key,
                    )
                    types.add(p.message_type)
            info.subscribers.extend(sorted(self._subscribing.get(topic, ())))
        if with_schemas:
            for t in sorted(types):
                if t in self._schemas:
                    reply.schemas.add(message_type=t, schema=self._schemas[t])

    def _list_nodes(self, reply: DirectoryReply) -> None:
        now = time.monotonic()
        for name in sorted(self._nodes):
            rec = self._nodes[name]
            info = reply.nodes.add(
                age_s=now - rec.registered_at,
                expires_in_s=rec.expires_at - now,
                authenticated_as=rec.authenticated_as,
            )
            info.registration.CopyFrom(rec.reg)
