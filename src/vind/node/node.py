"""The Node API: publishers, subscriptions, timers and a clock, on one thread.

A :class:`Node` owns its sockets and runs every callback on its own thread, one at a time, so
user code needs no locks. It registers with the directory (if one is configured), connects its
subscriptions to the publishers the directory names, follows them as they come and go, and
publishes its :class:`~vind.msg.NodeStatus` on ``/vind/status``. Run it with :meth:`Node.spin`
(this thread), :meth:`Node.start` (a background thread) or :meth:`Node.run_until_signal`
(SIGINT/SIGTERM stop it cleanly).

Its handles (:class:`~vind.node.handles.NodeOptions`, :class:`~vind.node.handles.Timer`,
:class:`~vind.node.handles.Subscription`) are in :mod:`vind.node.handles`; several nodes in
one process are :class:`vind.node.inproc.InprocSystem`.
"""

from __future__ import annotations

import collections
import contextlib
import heapq
import itertools
import logging
import os
import queue
import secrets
import signal
import socket as _socket
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from types import FrameType
from typing import Any

import zmq

from vind.errors import ReceiveTimeout, SecurityError, TransportError
from vind.msg import NodeStatus
from vind.msg.directory import NodeRegistration
from vind.node.clock import Clock, ReplayClock, WallClock
from vind.node.handles import NodeOptions, Subscription, Timer
from vind.node.status import (
    HEALTH_DEGRADED,
    HEALTH_ERROR,
    HEALTH_OK,
    HEALTH_STOPPING,
    build_status,
)
from vind.transport.agent import DirectoryAgent
from vind.transport.codec import KindOrType
from vind.transport.framing import check_node_name, check_topic
from vind.transport.publisher import Publisher
from vind.transport.records import PublisherEntry
from vind.transport.security import CurveContext
from vind.transport.stats import StreamStats
from vind.transport.subscriber import Subscriber

__all__ = ["Node", "NodeOptions", "Subscription", "Timer"]

log = logging.getLogger(__name__)

_ERROR_LOG_EVERY_S = 5.0


def _is_queue(sink: object) -> bool:
    return hasattr(sink, "put_nowait") or hasattr(sink, "append")


class Node:
    """A Vind node: publishers, subscriptions, timers and a clock on one thread.

    Args:
        name: node name (letters, digits, ``_ . -``), unique in the system; in secure mode the
            name its key authenticates (``keys_dir/NAME.key_secret``).
        options: transport, directory and security options.
        context: a ``zmq.Context`` to share (single-process mode); None → the node makes one.
        clock: :class:`WallClock` (default) or a :class:`ReplayClock`.

    The node's loop must run (:meth:`spin`, :meth:`spin_once` regularly, :meth:`start` or
    :meth:`run_until_signal`) for it to stay registered: refreshes, lookups and status are
    done by the loop. Publishing from another thread while the loop runs in the background is
    fine (one thread per publisher).

    Raises:
        SecurityError: security enabled and the keys are missing or unreadable.
    """

    def __init__(
        self,
        name: str,
        options: NodeOptions | None = None,
        *,
        context: zmq.Context[zmq.Socket[bytes]] | None = None,
        clock: Clock | None = None,
    ) -> None:
        self.name = check_node_name(name)
        self.options = options or NodeOptions()
        self.instance = secrets.randbits(64) | 1
        self.clock: Clock = clock or WallClock()
        self.host = self.options.host or _socket.gethostname()
        self.pid = os.getpid()
        self._own_context = context is None
        self.context: zmq.Context[zmq.Socket[bytes]] = (
            context if context is not None else zmq.Context()
        )
        self._started_s = time.monotonic()
        self._closed = False
        self._closing = False
        self._stop_flag = False
        self._thread: threading.Thread | None = None
        self._loop_ident: int | None = None
        self._lock = threading.RLock()
        self._calls: collections.deque[Callable[[], None]] = collections.deque()
        self._publishers: list[Publisher] = []
        self._subscriptions: list[Subscription] = []
        self._timers: list[tuple[int, int, Timer]] = []
        self._timer_ids = itertools.count()
        self._last_timer_ns = self.clock.monotonic_ns()
        self._handlers: dict[Any, Callable[[Any], int]] = {}
        self._poller = zmq.Poller()
        self.last_error = ""
        self.last_error_stamp_ns = 0
        #: messages refused above the transport (by a filter: future, stale, implausible, a
        #: diverged belief), by reason; NodeStatus adds the subscribers' own rejections
        self.rejections: dict[str, int] = {}
        self._last_error_s = -1e9
        #: lasting problems by key (:meth:`set_condition`): DEGRADED while any is set
        self._conditions: dict[str, str] = {}
        self._error_log_s = -1e9
        self._fatal = False
        self._problems_seen = 0
        self._curve: CurveContext | None = None
        self._agent: DirectoryAgent | None = None
        self._status_pub: Publisher | None = None
        self._wake_r, self._wake_w = _socket.socketpair()
        try:
            self._setup()
        except BaseException:
            self._teardown()
            raise

    def _setup(self) -> None:
        opts = self.options
        for s in (self._wake_r, self._wake_w):
            s.setblocking(False)
        self._poller.register(self._wake_r.fileno(), zmq.POLLIN)
        self._handlers[self._wake_r.fileno()] = self._drain_wake
        if opts.security.enabled:
            self._curve = CurveContext(opts.security, self.name, self.context)
            if self._curve.identity != self.name:
                raise SecurityError(
                    f"node {self.name!r} would authenticate as {self._curve.identity!r}: "
                    "a node's key must carry its name"
                )
            if opts.transport.kind == "inproc":
                log.warning(
                    "%s: security enabled but the transport is inproc: ZeroMQ applies no CURVE "
                    "in-process (the access lists still apply)",
                    self.name,
                )
        else:
            log.info(
                "%s: plain mode: no CURVE keys configured, traffic is not encrypted", self.name
            )
        #: CURVE on this node's data sockets.
        self.secure = self._curve is not None and opts.transport.kind != "inproc"
        if opts.directory.endpoint is not None:
            self._agent = DirectoryAgent(
                self.context,
                opts.directory,
                opts.transport,
                self._curve,
                name=self.name,
                instance=self.instance,
                registration=self._registration,
                on_publishers=self._on_publishers,
                on_node_down=self._on_node_down,
                on_socket=self._on_agent_socket,
                on_fatal=self._on_fatal,
            )
        self._agent_due = 0.0
        self._next_status = time.monotonic() + min(0.1, opts.status_period_s)
        if opts.status_period_s > 0:
            self._status_pub = self.publisher(opts.status_topic, NodeStatus)
        if isinstance(self.clock, ReplayClock):
            self.clock.add_listener(self._on_clock)

    # --- publishers and subscriptions ---------------------------------------------------------

    def publisher(
        self, topic: str, kind_or_type: KindOrType, *, hwm: int | None = None
    ) -> Publisher:
        """A publisher of ``topic``, bound now and registered at the directory.

        Args:
            topic: the topic.
            kind_or_type: ``MessageKind`` (publish :class:`~vind.msg.SensorMessage`), or a
                ``vind.v1`` class such as ``Estimate`` / ``NodeStatus`` (``publish_raw``).
            hwm: high-water mark of this stream (default ``options.transport.hwm_of(topic)``).

        Raises:
            SecurityError: secure mode and the policy does not let this node publish ``topic``.
            TransportError: the node already publishes ``topic``, or the bind failed.
        """
        self._check_open()
        check_topic(topic)
        sec = self.options.security
        if sec.enabled and not sec.may_publish(topic, self.name):
            raise SecurityError(
                f"the access list of {topic!r} ({', '.join(sec.topic_publishers[topic])}) "
                f"does not let {self.name!r} publish it"
            )
        with self._lock:
            if any(p.topic == topic for p in self._publishers):
                raise TransportError(f"node {self.name!r} publishes {topic!r} already")
            pub = Publisher(
                self.context,
                topic,
                kind_or_type,
                node=self.name,
                instance=self.instance,
                options=self.options.transport,
                hwm=hwm,
                security=self._curve,
                allowed=sec.subscribers_of(topic) if sec.enabled else None,
            )
            self._publishers.append(pub)
        log.debug("%s: publishes %r (%s) on %s", self.name, topic, pub.type.name, pub.endpoint)
        if self._agent is not None:
            self._agent.registration_changed()
            self.wake()
        return pub

    def subscribe(
        self,
        topic: str,
        sink: Callable[[Any], object] | Any,
        kind_or_type: KindOrType | None = None,
        *,
        latest_only: bool = False,
        hwm: int | None = None,
        endpoints: Iterable[str | tuple[str, str]] = (),
    ) -> Subscription:
        """Subscribe to ``topic``: the directory's publishers of it are connected and followed.

        Args:
            topic: the topic.
            sink: a callback ``f(message)`` (run on the node's thread), or a queue
                (``queue.Queue``: ``put_nowait``, a full queue counts ``stats.dropped``;
                ``collections.deque``: ``append``).
            kind_or_type: the expected type: a ``MessageKind`` hands on validated
                :class:`~vind.msg.SensorMessage`, ``Estimate`` an
                :class:`~vind.msg.EstimateData`, other ``vind.v1`` classes parsed messages.
                None: the generic mode, any type, as :class:`~vind.transport.RawMessage`
                (topic, type name, payload, seq, publisher, instance).
            latest_only: hand on only the newest message of what is queued.
            hwm: high-water mark per publisher (default ``options.transport.hwm_of(topic)``).
            endpoints: publishers to connect by hand (``endpoint`` or ``(endpoint, node)``;
                secure mode needs the node name to pin its key), besides the directory's.
        """
        self._check_open()
        sub = Subscriber(
            self.context,
            topic,
            kind_or_type,
            options=self.options.transport,
            hwm=hwm,
            latest_only=latest_only,
            security=self._curve,
        )
        subscription = Subscription(self, sub)
        subscription.sink = self._make_sink(sink, subscription)
        max_batch = self.options.max_batch

        def on_socket(sock: zmq.Socket[bytes], added: bool) -> None:
            if added:
                drain = sub.drain
                deliver = subscription.sink
                self._handlers[sock] = lambda s: drain(s, deliver, max_batch)
                self._poller.register(sock, zmq.POLLIN)
            else:
                self._handlers.pop(sock, None)
                self._poller.unregister(sock)

        sub._on_socket = on_socket
        manual = [(e, "") if isinstance(e, str) else (e[0], e[1]) for e in endpoints]

        def attach() -> None:
            with self._lock:
                self._subscriptions.append(subscription)
            for endpoint, publisher in manual:
                sub.connect(endpoint, publisher=publisher)
            if self._agent is not None:
                self._agent.watch(topic)
                self._agent.registration_changed()

        self._in_loop(attach)
        return subscription

    def _make_sink(self, sink: Any, subscription: Subscription) -> Callable[[object], None]:
        stats = subscription.subscriber.stats
        if callable(sink) and not _is_queue(sink):
            callback = sink
            where = f"callback of {subscription.topic!r}"

            def call(value: object) -> None:
                try:
                    callback(value)
                except Exception as err:
                    self._callback_error(where, err)

            return call
        put = getattr(sink, "put_nowait", None)
        if put is not None:

            def enqueue(value: object) -> None:
                try:
                    put(value)
                except queue.Full:
                    stats.dropped += 1

            return enqueue
        append = getattr(sink, "append", None)
        if append is not None:
            return append  # type: ignore[no-any-return]
        raise TransportError(
            f"subscribe({subscription.topic!r}): expected a callback or a queue, got {sink!r}"
        )

    def _unsubscribe(self, subscription: Subscription) -> None:
        def detach() -> None:
            with self._lock:
                if subscription in self._subscriptions:
                    self._subscriptions.remove(subscription)
            subscription.subscriber.close()
            if self._agent is not None:
                if not any(s.topic == subscription.topic for s in self._subscriptions):
                    self._agent.unwatch(subscription.topic)
                self._agent.registration_changed()

        self._in_loop(detach)

    def timer(
        self, period_s: float, callback: Callable[[], object], *, oneshot: bool = False
    ) -> Timer:
        """Call ``callback()`` every ``period_s`` of the node's clock (once if ``oneshot``).

        With a :class:`ReplayClock` the timer follows the replayed time. A late timer skips the
        periods it missed instead of firing in a burst.
        """
        if not period_s > 0:
            raise ValueError(f"timer period_s: expected a positive number, got {period_s}")
        t = Timer(period_s, callback, oneshot, 0)

        def arm() -> None:
            t.due_ns = self.clock.monotonic_ns() + t.period_ns
            heapq.heappush(self._timers, (t.due_ns, next(self._timer_ids), t))

        self._in_loop(arm)
        return t

    # --- the loop -----------------------------------------------------------------------------

    def wake(self) -> None:
        """Wake the node's loop (thread-safe, signal-safe)."""
        with contextlib.suppress(OSError):  # a full pipe wakes the loop already
            self._wake_w.send(b"\0")

    def call_soon(self, fn: Callable[[], object]) -> None:
        """Run ``fn()`` on the node's thread at its next iteration (thread-safe)."""

        def call() -> None:
            fn()

        self._calls.append(call)
        self.wake()

    def _in_loop(self, fn: Callable[[], None]) -> None:
        me = threading.get_ident()
        thread = self._thread
        foreign = (thread is not None and thread.ident != me) or (
            self._loop_ident is not None and self._loop_ident != me
        )
        if foreign:
            self._calls.append(fn)
            self.wake()
        else:
            fn()

    def _drain_wake(self, _fd: Any) -> int:
        try:
            while self._wake_r.recv(4096):
                pass
        except (BlockingIOError, OSError):
            pass
        return 0

    def _on_clock(self) -> None:
        timers = self._timers
        if timers and timers[0][0] <= self.clock.monotonic_ns():
            self.wake()

    def _on_agent_socket(self, sock: zmq.Socket[bytes], added: bool) -> None:
        if added:

            def handle(s: zmq.Socket[bytes]) -> int:
                if self._agent is not None:
                    self._agent.handle(s)
                return 0

            self._handlers[sock] = handle
            self._poller.register(sock, zmq.POLLIN)
        else:
            self._handlers.pop(sock, None)
            self._poller.unregister(sock)

    def _run_calls(self) -> None:
        calls = self._calls
        while calls:
            fn = calls.popleft()
            try:
                fn()
            except Exception as err:
                self._callback_error("call_soon", err)

    def _run_timers(self) -> int:
        timers = self._timers
        if not timers:
            return 0
        now = self.clock.monotonic_ns()
        if now < self._last_timer_ns:  # a replay went back in time: re-arm every timer
            for _, _, t in timers:
                t.due_ns = now + t.period_ns
            self._timers = timers = [(t.due_ns, i, t) for _, i, t in timers]
            heapq.heapify(timers)
        self._last_timer_ns = now
        n = 0
        while timers and timers[0][0] <= now:
            due, _, t = heapq.heappop(timers)
            if t.cancelled or due != t.due_ns:
                continue
            n += 1
            t.fired += 1
            try:
                t.callback()
            except Exception as err:
                self._callback_error(f"timer {t.name}", err)
            if not t.oneshot and not t.cancelled:
                nxt = due + t.period_ns
                t.due_ns = nxt if nxt > now else now + t.period_ns
                heapq.heappush(timers, (t.due_ns, next(self._timer_ids), t))
        return n

    def _timer_wait_s(self, cap: float) -> float:
        if not self._timers or not self.clock.live:
            return cap
        return min(cap, max(0.0, (self._timers[0][0] - self.clock.monotonic_ns()) / 1e9))

    def _housekeeping(self, now: float) -> float:
        agent = self._agent
        nxt = now + 1.0
        if agent is not None:
            if now >= self._agent_due or agent.wants_tick:
                try:
                    self._agent_due = agent.tick(now)
                except (zmq.ZMQError, TransportError) as err:
                    self._agent_due = now + 0.5
                    self._callback_error("directory", err)
            nxt = self._agent_due
        if self._status_pub is not None:
            if now >= self._next_status:
                self._next_status = now + self.options.status_period_s
                self._publish_status()
            nxt = min(nxt, self._next_status)
        return nxt

    def spin_once(self, timeout_s: float = 0.1) -> int:
        """Wait up to ``timeout_s`` for messages or timers, handle them; returns how many."""
        self._check_open()
        self._loop_ident = threading.get_ident()
        try:
            self._run_calls()
            now = time.monotonic()
            wait = min(timeout_s, max(0.0, self._housekeeping(now) - now))
            wait = self._timer_wait_s(wait)
            handled = 0
            handlers = self._handlers
            for sock, _ in self._poller.poll(round(wait * 1000)):
                handler = handlers.get(sock)
                if handler is not None:
                    try:
                        handled += handler(sock)
                    except (zmq.ZMQError, TransportError) as err:
                        # what the directory or a peer sends must not end the node: a transport
                        # error becomes the node's last error (status), and the loop goes on
                        self._callback_error("transport", err)
            handled += self._run_timers()
            agent = self._agent
            if agent is not None and agent.wants_tick:
                try:
                    self._agent_due = agent.tick(time.monotonic())
                except (zmq.ZMQError, TransportError) as err:
                    self._callback_error("directory", err)
            return handled
        finally:
            self._loop_ident = None

    def spin(self) -> None:
        """Run until :meth:`stop` (from a callback, another thread or a signal handler)."""
        self._stop_flag = False
        while not self._stop_flag and not self._closed:
            self.spin_once(0.5)

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float = 5.0) -> None:
        """Spin (or, in background mode, wait) until ``predicate()`` holds.

        Raises:
            ReceiveTimeout: it did not hold within ``timeout_s``.
        """
        deadline = time.monotonic() + timeout_s
        while not predicate():
            left = deadline - time.monotonic()
            if left <= 0:
                raise ReceiveTimeout(f"{self.name}: condition not met within {timeout_s} s")
            if self._thread is not None:
                time.sleep(min(left, 0.005))
            else:
                self.spin_once(min(left, 0.05))

    def start(self) -> Node:
        """Run the loop in a background thread (callbacks then run on that thread)."""
        self._check_open()
        if self._thread is not None:
            raise TransportError(f"node {self.name!r} runs already")
        self._stop_flag = False
        self._thread = threading.Thread(target=self._thread_main, name=f"vind-{self.name}")
        self._thread.daemon = True
        self._thread.start()
        return self

    def _thread_main(self) -> None:
        try:
            self.spin()
        except Exception as err:  # pragma: no cover - a bug in the loop itself
            log.exception("%s: loop stopped by an error", self.name)
            self.set_error(f"loop stopped: {err}")
            self._fatal = True

    def stop(self) -> None:
        """Ask the loop to stop (thread-safe and signal-safe)."""
        self._stop_flag = True
        self.wake()

    def join(self, timeout_s: float | None = None) -> None:
        if self._thread is not None and self._thread.ident != threading.get_ident():
            self._thread.join(timeout_s)

    def run_until_signal(
        self, signals: Sequence[signal.Signals] = (signal.SIGINT, signal.SIGTERM)
    ) -> int:
        """Spin until one of ``signals`` arrives, then close; returns the signal number.

        Must be called from the main thread (Python delivers signals there).
        """
        got: list[int] = []

        def handler(signum: int, _frame: FrameType | None) -> None:
            got.append(signum)
            self.stop()

        if threading.current_thread() is not threading.main_thread():
            raise TransportError("run_until_signal must be called from the main thread")
        previous = {s: signal.signal(s, handler) for s in signals}
        try:
            self.spin()
        finally:
            for s, h in previous.items():
                signal.signal(s, h)
            self.close()
        if got:
            log.info("%s: stopped by signal %s", self.name, signal.Signals(got[0]).name)
        return got[0] if got else 0

    # --- directory callbacks ------------------------------------------------------------------

    def _registration(self) -> NodeRegistration:
        reg = NodeRegistration(
            name=self.name,
            host=self.host,
            pid=self.pid,
            instance=self.instance,
            secure=self.secure,
            public_key=self._curve.public_key.decode() if self._curve else "",
        )
        with self._lock:
            pubs = list(self._publishers)
            topics = sorted({s.topic for s in self._subscriptions})
        for p in pubs:
            reg.publications.add(
                topic=p.topic,
                message_type=p.type.name,
                endpoint=p.endpoint,
                schema=p.type.schema_bytes(),
            )
        reg.subscriptions.extend(topics)
        return reg

    def _on_publishers(
        self, topic: str, entries: list[PublisherEntry], authoritative: bool
    ) -> None:
        for s in list(self._subscriptions):
            if s.topic == topic:
                s.subscriber.update_publishers(entries, prune=authoritative)

    def _on_node_down(self, node: str, instance: int) -> None:
        for s in list(self._subscriptions):
            s.subscriber.drop_instance(node, instance)

    def _on_fatal(self, message: str) -> None:
        self._fatal = True
        self.set_error(message)

    # --- status -------------------------------------------------------------------------------

    def set_error(self, message: str) -> None:
        """Record an error for ``NodeStatus.last_error`` (health DEGRADED for a while)."""
        self.last_error = message
        self.last_error_stamp_ns = self.clock.now_ns()
        self._last_error_s = time.monotonic()

    def set_condition(self, key: str, message: str | None) -> None:
        """Set (or, with None, clear) a lasting problem under ``key``: a sensor a filter has
        not heard from, a driver whose data ended. The node is DEGRADED while any is set, not
        just for a while as after :meth:`set_error`, and a new or changed one becomes its last
        error."""
        if message is None:
            self._conditions.pop(key, None)
        elif self._conditions.get(key) != message:
            self._conditions[key] = message
            self.set_error(message)

    def note_rejection(self, reason: str) -> None:
        """Count one message refused for ``reason`` (shown in ``NodeStatus``)."""
        self.rejections[reason] = self.rejections.get(reason, 0) + 1

    def rejected_by_reason(self) -> dict[str, int]:
        """Every message this node refused, by reason: the subscribers' ``malformed`` and
        ``unauthorised``, what :meth:`note_rejection` counted and the peers CURVE refused
        (``"curve: unknown key"``, ``"curve: not in allow list"``: connections, not messages)."""
        out = dict(self.rejections)
        curve = self._curve
        if curve is not None:
            for reason, n in curve.refused_by_reason().items():
                out[reason] = out.get(reason, 0) + n
        for s in self.subscriptions:
            st = s.subscriber.stats
            for reason, n in (
                ("malformed", st.rejected_malformed),
                ("unauthorised", st.rejected_unauthorised),
            ):
                if n:
                    out[reason] = out.get(reason, 0) + n
        return out

    def _callback_error(self, where: str, err: Exception) -> None:
        self.set_error(f"{where}: {type(err).__name__}: {err}")
        now = time.monotonic()
        if now - self._error_log_s >= _ERROR_LOG_EVERY_S:
            self._error_log_s = now
            log.error("%s: %s raised", self.name, where, exc_info=err)

    @property
    def publishers(self) -> list[Publisher]:
        with self._lock:
            return list(self._publishers)

    @property
    def subscriptions(self) -> list[Subscription]:
        with self._lock:
            return list(self._subscriptions)

    def stream_stats(self) -> list[StreamStats]:
        """Counters of every stream: publishers first, then subscriptions."""
        with self._lock:
            return [p.stats for p in self._publishers] + [
                s.subscriber.stats for s in self._subscriptions
            ]

    @property
    def registered(self) -> bool:
        """The directory holds this node's current registration."""
        return self._agent is not None and self._agent.registered

    @property
    def directory(self) -> DirectoryAgent | None:
        """The node's directory agent (None without a directory)."""
        return self._agent

    def health(self) -> int:
        """``Health`` value: STOPPING, ERROR, DEGRADED or OK."""
        if self._closing:
            return HEALTH_STOPPING
        if self._fatal:
            return HEALTH_ERROR
        if self._conditions:
            return HEALTH_DEGRADED
        now = time.monotonic()
        period = max(self.options.status_period_s, 1.0)
        if now - self._last_error_s < 2 * period:
            return HEALTH_DEGRADED
        agent = self._agent
        grace = 2 * self.options.directory.refresh_s + self.options.directory.request_timeout_s
        if agent is not None and now - self._started_s > grace and not agent.connected(now):
            return HEALTH_DEGRADED
        problems = sum(s.lost + s.rejected for s in self.stream_stats())
        seen, self._problems_seen = self._problems_seen, problems
        return HEALTH_DEGRADED if problems > seen else HEALTH_OK

    def status(self) -> NodeStatus:
        """This node's ``NodeStatus`` now."""
        agent = self._agent
        last_error = self.last_error
        if not last_error and agent is not None and not agent.connected():
            last_error = agent.last_error
        return build_status(
            node=self.name,
            host=self.host,
            pid=self.pid,
            health=self.health(),
            uptime_s=time.monotonic() - self._started_s,
            streams=self.stream_stats(),
            last_error=last_error,
            last_error_stamp_ns=self.last_error_stamp_ns,
            secure=self.secure,
            stamp_ns=self.clock.now_ns(),
            clock_base=self.clock.clock_base,
            rejected_by_reason=self.rejected_by_reason(),
        )

    def _publish_status(self) -> None:
        pub = self._status_pub
        if pub is None or pub.closed:
            return
        try:
            pub.publish_raw(self.status())
        except TransportError as err:  # pragma: no cover - PUB sockets do not fail to send
            log.warning("%s: status not published: %s", self.name, err)

    # --- shutdown -----------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise TransportError(f"node {self.name!r} is closed")

    def close(self) -> None:
        """Stop, publish a last status (STOPPING), unregister, close every socket."""
        if self._closed:
            return
        thread = self._thread
        if thread is not None and thread.ident == threading.get_ident():
            self.stop()  # from a callback: the loop closes after it returns
            self._calls.append(self.close)
            return
        self.stop()
        if thread is not None:
            thread.join(10.0)
            self._thread = None
        self._closing = True
        self._publish_status()
        self._teardown()

    def _teardown(self) -> None:
        self._closed = True
        if isinstance(self.clock, ReplayClock):
            self.clock.remove_listener(self._on_clock)
        if self._agent is not None:
            try:
                self._agent.close(unregister=True)
            except zmq.ZMQError as err:  # pragma: no cover
                log.debug("%s: directory agent close: %s", self.name, err)
            self._agent = None
        for s in self._subscriptions:
            s.subscriber.close()
        for p in self._publishers:
            p.close()
        self._subscriptions.clear()
        self._publishers.clear()
        self._handlers.clear()
        if self._curve is not None:
            self._curve.close()
            self._curve = None
        for sk in (self._wake_r, self._wake_w):
            sk.close()
        if self._own_context and not self.context.closed:
            self.context.destroy(linger=0)

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> Node:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return (
            f"Node({self.name!r}, {len(self._publishers)} publisher(s), "
            f"{len(self._subscriptions)} subscription(s){', secure' if self.secure else ''})"
        )
