"""Shared pieces of the transport tests: sockets on random loopback ports, messages, waits."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import zmq

from vind.msg import MessageKind, SensorMessage, sensor_message
from vind.transport import Subscriber, TransportOptions
from vind.transport.framing import publisher_frame, topic_frame

#: Fast reconnects and heartbeats for tests.
FAST = TransportOptions(
    reconnect_ivl_s=0.05,
    reconnect_ivl_max_s=0.2,
    heartbeat_ivl_s=0.2,
    heartbeat_timeout_s=0.6,
    heartbeat_ttl_s=0.6,
    receive_timeout_s=2.0,
)


def pose(stamp_ns: int = 1, x: float = 1.0) -> SensorMessage:
    return sensor_message(MessageKind.POSE2D, stamp_ns, [x, 2.0, 0.5], np.eye(3) * 0.1)


def recv_sensor(sub: Subscriber, timeout_s: float = 2.0) -> SensorMessage:
    value = sub.recv(timeout_s)
    assert isinstance(value, SensorMessage), value
    return value


def wait_until(predicate: Callable[[], bool], timeout_s: float = 5.0, what: str = "") -> None:
    """Poll a condition with a deadline (no fixed sleeps)."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"condition not met within {timeout_s} s: {what}")
        time.sleep(0.002)


class RawSender:
    """An XPUB on a random loopback port that sends hand-made frames (malformed on purpose)."""

    def __init__(self, ctx: zmq.Context[zmq.Socket[bytes]]) -> None:
        self.sock = ctx.socket(zmq.XPUB)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.setsockopt(zmq.XPUB_VERBOSER, 1)
        self.sock.bind("tcp://127.0.0.1:*")
        last = self.sock.getsockopt(zmq.LAST_ENDPOINT)
        assert isinstance(last, bytes)
        self.endpoint = last.decode()

    def wait_subscription(self, timeout_s: float = 5.0) -> bytes:
        assert self.sock.poll(round(timeout_s * 1000)), "no subscription arrived"
        return self.sock.recv()

    def send(self, *frames: bytes) -> None:
        self.sock.send_multipart(list(frames))

    def send_valid(
        self,
        topic: str,
        payload: bytes,
        seq: int,
        *,
        type_name: str = "vind.v1.Pose2D",
        node: str = "raw",
        instance: int = 1,
    ) -> None:
        self.send(
            topic_frame(topic),
            type_name.encode(),
            payload,
            publisher_frame(seq, instance, node.encode()),
        )

    def close(self) -> None:
        self.sock.close(0)
