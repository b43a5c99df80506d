"""Socket options and endpoints shared by every Vind socket.

Every socket gets linger, reconnect intervals and ZMTP heartbeats: without heartbeats a TCP
connection across a cut link survives and later delivers a burst of stale messages; with them the
receiver notices the silence within ``heartbeat_timeout_s`` and reconnects.
"""

from __future__ import annotations

import re
import secrets
import socket as _socket
import tempfile
from pathlib import Path

import zmq

from vind.errors import TransportError
from vind.transport.options import TransportOptions

__all__ = [
    "bind",
    "bind_address",
    "configure",
    "connect",
    "connectable",
    "host_of",
    "replace_wildcard_host",
]

_IPC_PATH_MAX = 107
_WILDCARD_HOSTS = {"0.0.0.0", "*", "::", "[::]", ""}
_TCP_RE = re.compile(r"tcp://(?P<host>\[[^\]]*\]|[^:/]*):(?P<port>\d+|\*)$")


def _ms(seconds: float) -> int:
    return round(seconds * 1000.0)


def configure(
    sock: zmq.Socket[bytes], options: TransportOptions, *, hwm: int | None = None
) -> None:
    """Linger, reconnect backoff, heartbeats and (if given) high-water marks of a socket."""
    sock.setsockopt(zmq.LINGER, _ms(options.linger_s))
    sock.setsockopt(zmq.RECONNECT_IVL, _ms(options.reconnect_ivl_s))
    sock.setsockopt(zmq.RECONNECT_IVL_MAX, _ms(options.reconnect_ivl_max_s))
    sock.setsockopt(zmq.HEARTBEAT_IVL, _ms(options.heartbeat_ivl_s))
    sock.setsockopt(zmq.HEARTBEAT_TIMEOUT, _ms(options.heartbeat_timeout_s))
    sock.setsockopt(zmq.HEARTBEAT_TTL, _ms(options.heartbeat_ttl_s))
    if hwm is not None:
        sock.setsockopt(zmq.SNDHWM, hwm)
        sock.setsockopt(zmq.RCVHWM, hwm)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")[:24] or "t"


def bind_address(options: TransportOptions, node: str, topic: str, instance: int) -> str:
    """The address a publisher of ``topic`` binds to (ports and ipc names chosen at bind)."""
    if options.kind == "tcp":
        host = options.bind_host
        if ":" in host and not host.startswith("["):
            host = f"[{host}]"
        return f"tcp://{host}:*"
    if options.kind == "ipc":
        folder = Path(options.ipc_dir or Path(tempfile.gettempdir()) / "vind-ipc")
        name = f"{_slug(node)}-{_slug(topic)}-{instance:016x}-{secrets.token_hex(3)}.ipc"
        return f"ipc://{folder / name}"
    return f"inproc://vind/{node}/{topic}/{instance:016x}/{secrets.token_hex(4)}"


def bind(sock: zmq.Socket[bytes], address: str) -> str:
    """Bind and return the endpoint actually bound (``TransportError`` on failure)."""
    if address.startswith("ipc://") and address != "ipc://*":
        if len(address) - 6 > _IPC_PATH_MAX:
            raise TransportError(
                f"cannot bind {address}: ipc paths are limited to {_IPC_PATH_MAX} bytes "
                "(choose a shorter TransportOptions.ipc_dir)"
            )
        Path(address[6:]).parent.mkdir(parents=True, exist_ok=True)
    try:
        sock.bind(address)
    except zmq.ZMQError as err:
        raise TransportError(f"cannot bind {address}: {err}") from err
    last = sock.getsockopt(zmq.LAST_ENDPOINT)
    assert isinstance(last, bytes)
    return last.decode()


def connect(sock: zmq.Socket[bytes], endpoint: str) -> None:
    """Connect (``TransportError`` naming the endpoint on a malformed one)."""
    try:
        sock.connect(endpoint)
    except zmq.ZMQError as err:
        raise TransportError(f"cannot connect to {endpoint}: {err}") from err


def host_of(endpoint: str) -> str | None:
    """Host part of a tcp endpoint, None for ipc/inproc."""
    m = _TCP_RE.match(endpoint)
    return m.group("host") if m else None


def replace_wildcard_host(endpoint: str, host: str) -> str:
    """A tcp endpoint bound to a wildcard host, with ``host`` put in its place."""
    m = _TCP_RE.match(endpoint)
    if m is None or m.group("host") not in _WILDCARD_HOSTS:
        return endpoint
    if ":" in host and not host.startswith("["):
        host = f"[{host}]"
    return f"tcp://{host}:{m.group('port')}"


def connectable(bound: str, options: TransportOptions) -> str:
    """An endpoint others can connect to, from the one bound (wildcard host replaced)."""
    host = options.advertise_host or _socket.gethostname()
    return replace_wildcard_host(bound, host)
