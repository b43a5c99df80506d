"""What a :class:`~vind.node.Node` hands out and is configured with: its options, its timers
and its subscriptions."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from vind.transport.codec import MessageType
from vind.transport.framing import check_topic
from vind.transport.options import STATUS_TOPIC, DirectoryOptions, SecurityOptions, TransportOptions
from vind.transport.stats import StreamStats
from vind.transport.subscriber import Subscriber

if TYPE_CHECKING:
    from vind.node.node import Node

__all__ = ["NodeOptions", "Subscription", "Timer"]


@dataclass(frozen=True, slots=True)
class NodeOptions:
    """Everything a node is configured with.

    Attributes:
        transport: data sockets (kind, bind host, HWM, heartbeats, linger, timeouts).
        directory: where the directory is (``endpoint=None``: no directory, connect by hand).
        security: CURVE keys and access lists.
        status_period_s: period of ``NodeStatus`` on ``status_topic`` (0: none).
        status_topic: the well-known status topic.
        host: host name registered at the directory (None: this machine's).
        max_batch: messages read from one socket before the loop looks at the others.
    """

    transport: TransportOptions = field(default_factory=TransportOptions)
    directory: DirectoryOptions = field(default_factory=DirectoryOptions)
    security: SecurityOptions = field(default_factory=SecurityOptions)
    status_period_s: float = 1.0
    status_topic: str = STATUS_TOPIC
    host: str | None = None
    max_batch: int = 256

    def __post_init__(self) -> None:
        if not self.status_period_s >= 0:
            raise ValueError(
                f"NodeOptions.status_period_s: expected ≥ 0 s, got {self.status_period_s}"
            )
        if self.max_batch < 1:
            raise ValueError(f"NodeOptions.max_batch: expected ≥ 1, got {self.max_batch}")
        check_topic(self.status_topic)


class Timer:
    """A periodic (or one-shot) callback on the node's clock; see :meth:`Node.timer`."""

    __slots__ = ("callback", "cancelled", "due_ns", "fired", "name", "oneshot", "period_ns")

    def __init__(
        self, period_s: float, callback: Callable[[], object], oneshot: bool, due_ns: int
    ) -> None:
        self.period_ns = round(period_s * 1e9)
        self.callback = callback
        self.oneshot = oneshot
        self.due_ns = due_ns
        self.cancelled = False
        self.fired = 0
        self.name = getattr(callback, "__qualname__", repr(callback))

    def cancel(self) -> None:
        """Stop the timer (it will not fire again)."""
        self.cancelled = True

    def __repr__(self) -> str:
        return f"Timer({self.period_ns / 1e9:g} s, {self.name}, fired={self.fired})"


class Subscription:
    """A node's subscription to one topic; see :meth:`Node.subscribe`."""

    def __init__(self, node: Node, subscriber: Subscriber) -> None:
        self._node = node
        self.subscriber = subscriber
        self.sink: Callable[[object], None] = lambda _v: None

    @property
    def topic(self) -> str:
        return self.subscriber.topic

    @property
    def type(self) -> MessageType | None:
        return self.subscriber.type

    @property
    def latest_only(self) -> bool:
        return self.subscriber.latest_only

    @property
    def stats(self) -> StreamStats:
        return self.subscriber.stats

    @property
    def endpoints(self) -> list[str]:
        """Endpoints of the publishers connected now."""
        return self.subscriber.endpoints

    @property
    def publishers(self) -> list[str]:
        """Names of the publishers connected now."""
        return [c.publisher for c in self.subscriber.connections]

    def close(self) -> None:
        """Unsubscribe."""
        self._node._unsubscribe(self)

    def __repr__(self) -> str:
        return f"Subscription({self.topic!r}, {self.subscriber!r})"
