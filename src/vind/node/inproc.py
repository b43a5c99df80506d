"""Several nodes in one process: one ``zmq.Context`` and an in-process directory, for tests,
notebooks and the embedded demo."""

from __future__ import annotations

import secrets
import time
from collections.abc import Callable

import zmq

from vind.errors import ReceiveTimeout
from vind.node.clock import Clock
from vind.node.handles import NodeOptions
from vind.node.node import Node
from vind.transport.directory import DirectoryServer
from vind.transport.options import DirectoryOptions, TransportKind, TransportOptions

__all__ = ["InprocSystem"]


class InprocSystem:
    """Several nodes in one process: one ``zmq.Context``, one in-process directory.

    For tests, notebooks and the embedded demo. Nodes made with :meth:`node` use ``inproc``
    transport (or ``kind``) and the system's directory; spin them together with
    :meth:`spin_once` / :meth:`spin_until` on one thread, or each in its own with
    :meth:`start`.

    Args:
        kind: transport of the nodes (``inproc`` by default; ``tcp``/``ipc`` for loopback).
        ttl_s, refresh_s: directory soft-state timing.
        status_period_s: period of each node's ``NodeStatus`` (0: none).
        transport: base transport options (``kind`` overrides their kind).
    """

    def __init__(
        self,
        *,
        kind: TransportKind = "inproc",
        ttl_s: float = 3.0,
        refresh_s: float = 1.0,
        status_period_s: float = 1.0,
        transport: TransportOptions | None = None,
    ) -> None:
        import dataclasses

        self.context: zmq.Context[zmq.Socket[bytes]] = zmq.Context()
        base = transport or TransportOptions()
        self.transport = dataclasses.replace(base, kind=kind)
        token = secrets.token_hex(4)
        address = {
            "inproc": f"inproc://vind-directory-{token}",
            "ipc": f"ipc:///tmp/vind-ipc/directory-{token}",
            "tcp": f"tcp://{base.bind_host}:*",
        }[kind]
        self.directory = DirectoryServer(
            address, ttl_s=ttl_s, context=self.context, transport=self.transport
        )
        self.directory.start()
        self.options = NodeOptions(
            transport=self.transport,
            directory=DirectoryOptions(
                endpoint=self.directory.endpoint, ttl_s=ttl_s, refresh_s=refresh_s
            ),
            status_period_s=status_period_s,
        )
        self.nodes: list[Node] = []

    def node(
        self, name: str, *, clock: Clock | None = None, options: NodeOptions | None = None
    ) -> Node:
        """A new node of the system (closed with it)."""
        n = Node(name, options or self.options, context=self.context, clock=clock)
        self.nodes.append(n)
        return n

    def spin_once(self, timeout_s: float = 0.01) -> int:
        """One iteration of every node not running in a thread (``timeout_s`` shared)."""
        manual = [n for n in self.nodes if n._thread is None and not n.closed]
        if not manual:
            time.sleep(timeout_s)
            return 0
        each = timeout_s / len(manual)
        return sum(n.spin_once(each) for n in manual)

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float = 5.0) -> None:
        """Spin every node until ``predicate()`` holds (``ReceiveTimeout`` otherwise)."""
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                raise ReceiveTimeout(f"condition not met within {timeout_s} s")
            self.spin_once(0.01)

    def start(self) -> None:
        """Run every node in its own background thread."""
        for n in self.nodes:
            if n._thread is None and not n.closed:
                n.start()

    def close(self) -> None:
        for n in reversed(self.nodes):
            n.close()
        self.nodes.clear()
        self.directory.stop()
        if not self.context.closed:
            self.context.destroy(linger=0)

    def __enter__(self) -> InprocSystem:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
