"""Shared pieces of the transport tests: sockets on random loopback ports, messages, waits."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import zmq

from vind.msg import MessageKind, SensorMessage, encode, sensor_message
from vind.transport import Subscriber, TransportOptions
from vind.transport.framing import message_frame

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
        self.send(message_frame(topic, type_name, payload, seq, instance, node))

    def close(self) -> None:
        self.sock.close(0)


def malformed_messages(topic: str = "imu0") -> list[list[bytes]]:
    """One message (a list of frames) per kind of malformation a typed Pose2D subscriber of
    ``topic`` rejects: frame count, type, metadata, node name, payload, header seq."""
    from vind.msg import to_proto
    from vind.transport.framing import META, message_prefix

    good = encode(pose())
    asym = to_proto(pose())
    asym.covariance[1] = 0.5  # no longer symmetric: fails vind.msg validation
    whole = message_frame(topic, "vind.v1.Pose2D", good, 0, 1, "raw")
    prefix = message_prefix(topic, "vind.v1.Pose2D")
    return [
        [whole[:12], whole[12:]],  # 2 frames
        [whole, b"x", b"y"],  # 3 frames
        [message_frame(topic, "vind.v1.Nope", good, 0, 1, "raw")],  # unknown type
        [message_frame(topic, "vind.v1.Twist2D", good, 0, 1, "raw")],  # another type
        [message_frame(topic, "vind.v1.Pose2D", b"\xff\xff\xff", 0, 1, "raw")],  # not protobuf
        [message_frame(topic, "vind.v1.Pose2D", asym.SerializeToString(), 0, 1, "raw")],
        [prefix + b"short"],  # metadata too short
        [prefix + META.pack(0, 1, 90) + b"raw"],  # node name longer than the message
        [message_frame(topic, "vind.v1.Pose2D", encode(pose().with_seq(3)), 0, 1, "raw")],
    ]
