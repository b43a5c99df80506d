"""Options of the middleware, as frozen dataclasses.

The configuration package maps YAML onto these; they validate themselves on construction and
raise :class:`ValueError` naming the field (the config layer turns it into a ``ConfigError`` with
file and line).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Literal

__all__ = [
    "DEFAULT_DIRECTORY_ENDPOINT",
    "STATUS_TOPIC",
    "DirectoryOptions",
    "SecurityOptions",
    "TransportKind",
    "TransportOptions",
    "check_endpoint",
]

TransportKind = Literal["tcp", "ipc", "inproc"]

#: Where ``vind directory`` listens by default.
DEFAULT_DIRECTORY_ENDPOINT = "tcp://127.0.0.1:5550"
#: The well-known topic of ``NodeStatus``.
STATUS_TOPIC = "/vind/status"


def _positive(owner: str, name: str, value: float, *, zero_ok: bool = False) -> None:
    ok = math.isfinite(value) and (value >= 0 if zero_ok else value > 0)
    if not ok:
        want = "a finite number ≥ 0" if zero_ok else "a positive finite number"
        raise ValueError(f"{owner}.{name}: expected {want}, got {value!r}")


@dataclass(frozen=True, slots=True)
class TransportOptions:
    """How data sockets are made.

    Attributes:
        kind: ``tcp`` between hosts, ``ipc`` between processes of one host, ``inproc`` within
            one process (needs one shared ``zmq.Context``).
        bind_host: interface publishers bind to (tcp); ``0.0.0.0`` for all interfaces.
        advertise_host: host put in registered endpoints when ``bind_host`` is a wildcard; None
            → the machine's host name.
        ipc_dir: folder of ipc socket files; None → ``$TMPDIR/vind-ipc``.
        hwm: default high-water mark [messages] of every stream, per peer; a PUB over it drops.
        hwm_per_topic: high-water marks of particular topics.
        heartbeat_ivl_s: ZMTP heartbeat interval (PING every so often).
        heartbeat_timeout_s: a connection with no traffic for this long is closed.
        heartbeat_ttl_s: asks the peer to close after this long without traffic from us.
        reconnect_ivl_s / reconnect_ivl_max_s: first and longest reconnect interval (backoff).
        linger_s: how long a closing socket tries to deliver what it queued (0: drop).
        receive_timeout_s: default timeout of a blocking receive (``ReceiveTimeout``).
    """

    kind: TransportKind = "tcp"
    bind_host: str = "127.0.0.1"
    advertise_host: str | None = None
    ipc_dir: Path | None = None
    hwm: int = 1000
    hwm_per_topic: Mapping[str, int] = field(default_factory=lambda: MappingProxyType({}))
    heartbeat_ivl_s: float = 0.5
    heartbeat_timeout_s: float = 1.5
    heartbeat_ttl_s: float = 1.5
    reconnect_ivl_s: float = 0.1
    reconnect_ivl_max_s: float = 1.0
    linger_s: float = 0.0
    receive_timeout_s: float = 1.0

    def __post_init__(self) -> None:
        o = "TransportOptions"
        if self.kind not in ("tcp", "ipc", "inproc"):
            raise ValueError(f"{o}.kind: expected 'tcp', 'ipc' or 'inproc', got {self.kind!r}")
        if not self.bind_host:
            raise ValueError(f"{o}.bind_host: expected a host or address, got ''")
        for name in ("hwm",):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{o}.{name}: expected an integer ≥ 1 [messages], got {value!r}")
        for topic, value in self.hwm_per_topic.items():
            if not isinstance(value, int) or value < 1:
                raise ValueError(
                    f"{o}.hwm_per_topic[{topic!r}]: expected an integer ≥ 1, got {value!r}"
                )
        object.__setattr__(self, "hwm_per_topic", MappingProxyType(dict(self.hwm_per_topic)))
        for name in ("heartbeat_ivl_s", "heartbeat_timeout_s", "heartbeat_ttl_s"):
            _positive(o, name, getattr(self, name))
        _positive(o, "reconnect_ivl_s", self.reconnect_ivl_s)
        _positive(o, "reconnect_ivl_max_s", self.reconnect_ivl_max_s)
        if self.reconnect_ivl_max_s < self.reconnect_ivl_s:
            raise ValueError(
                f"{o}.reconnect_ivl_max_s: expected ≥ reconnect_ivl_s ({self.reconnect_ivl_s}), "
                f"got {self.reconnect_ivl_max_s}"
            )
        if self.heartbeat_ttl_s > 6553.0:
            raise ValueError(f"{o}.heartbeat_ttl_s: expected ≤ 6553 s, got {self.heartbeat_ttl_s}")
        _positive(o, "linger_s", self.linger_s, zero_ok=True)
        _positive(o, "receive_timeout_s", self.receive_timeout_s)

    def hwm_of(self, topic: str) -> int:
        """High-water mark of a topic."""
        return self.hwm_per_topic.get(topic, self.hwm)


def check_endpoint(endpoint: str, name: str = "DirectoryOptions.endpoint") -> str:
    """``endpoint`` if it has the form of a directory endpoint, else a ``ConfigError`` (a
    ``ValueError``, as the config layer expects) naming ``name`` (where the value came from;
    "": argparse names the option)
    and the forms: a value from the command line or ``$VIND_DIRECTORY`` reaches here too, and
    must be one line, not a traceback."""
    from vind.errors import ConfigError

    if "://" not in endpoint:
        raise ConfigError(
            (f"{name}: " if name else "")
            + f"expected 'tcp://host:port', 'ipc://path' or 'inproc://name', got {endpoint!r}"
        )
    return endpoint


@dataclass(frozen=True, slots=True)
class DirectoryOptions:
    """Where the directory is and how nodes talk to it.

    Attributes:
        endpoint: the directory's ROUTER endpoint; None → no directory (connect by hand).
        ttl_s: time-to-live of a registration at the directory (the server's setting).
        refresh_s: period of a node's refresh and of its safety-net re-lookup (< ttl_s).
        request_timeout_s: how long one request waits for its reply.
        retries: how many times a request is sent again after a timeout.
    """

    endpoint: str | None = DEFAULT_DIRECTORY_ENDPOINT
    ttl_s: float = 3.0
    refresh_s: float = 1.0
    request_timeout_s: float = 0.5
    retries: int = 2

    def __post_init__(self) -> None:
        o = "DirectoryOptions"
        if self.endpoint is not None:
            check_endpoint(self.endpoint)
        _positive(o, "ttl_s", self.ttl_s)
        _positive(o, "refresh_s", self.refresh_s)
        _positive(o, "request_timeout_s", self.request_timeout_s)
        if self.refresh_s >= self.ttl_s:
            raise ValueError(
                f"{o}.refresh_s: expected less than ttl_s ({self.ttl_s} s), got {self.refresh_s}"
            )
        if not isinstance(self.retries, int) or self.retries < 0:
            raise ValueError(f"{o}.retries: expected an integer ≥ 0, got {self.retries!r}")


@dataclass(frozen=True, slots=True)
class SecurityOptions:
    """ZeroMQ CURVE: encryption and authentication, with per-topic access lists.

    Attributes:
        enabled: CURVE on every socket of the node (and of the directory).
        keys_dir: folder of key files (``NAME.key`` public, ``NAME.key_secret`` secret). Every
            public key in it is a known identity: ``NAME`` is the node name it authenticates.
        key_name: name of this node's (or the directory's) key pair; None → the node name.
        directory_key_name: name of the directory's key pair (its public key is pinned).
        topic_publishers: topic → node names allowed to publish it. A topic not listed may be
            published by any known node, unless ``open_unlisted`` is false (then by none; every
            node's status topic excepted).
        open_unlisted: whether topics ``topic_publishers`` does not list are open.
        subscribers: node names allowed to subscribe to this node's topics; None → any known
            node.
        topic_subscribers: per-topic override of ``subscribers``.
    """

    enabled: bool = False
    keys_dir: Path = Path("keys")
    key_name: str | None = None
    directory_key_name: str = "directory"
    topic_publishers: Mapping[str, tuple[str, ...]] = field(
        default_factory=lambda: MappingProxyType({})
    )
    open_unlisted: bool = True
    subscribers: tuple[str, ...] | None = None
    topic_subscribers: Mapping[str, tuple[str, ...]] = field(
        default_factory=lambda: MappingProxyType({})
    )

    def __post_init__(self) -> None:
        object.__setattr__(self, "keys_dir", Path(self.keys_dir))
        object.__setattr__(
            self,
            "topic_publishers",
            MappingProxyType({t: tuple(n) for t, n in self.topic_publishers.items()}),
        )
        object.__setattr__(
            self,
            "topic_subscribers",
            MappingProxyType({t: tuple(n) for t, n in self.topic_subscribers.items()}),
        )
        if self.subscribers is not None:
            object.__setattr__(self, "subscribers", tuple(self.subscribers))
        for owner, mapping in (
            ("topic_publishers", self.topic_publishers),
            ("topic_subscribers", self.topic_subscribers),
        ):
            for topic, names in mapping.items():
                for n in names:
                    if not isinstance(n, str) or not n:
                        raise ValueError(
                            f"SecurityOptions.{owner}[{topic!r}]: expected node names, got {n!r}"
                        )

    def may_publish(self, topic: str, node: str) -> bool:
        """Whether the policy lets ``node`` publish ``topic``."""
        allowed = self.topic_publishers.get(topic)
        if allowed is None:
            return self.open_unlisted or topic == STATUS_TOPIC
        return node in allowed

    def subscribers_of(self, topic: str) -> frozenset[str] | None:
        """Node names allowed to subscribe to ``topic`` (None: any known node)."""
        names = self.topic_subscribers.get(topic, self.subscribers)
        return None if names is None else frozenset(names)
