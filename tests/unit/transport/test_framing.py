"""Wire format: topic framing (no prefix collisions), publisher frame, names."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import zmq

from vind.errors import TransportError
from vind.msg import MessageKind, encode
from vind.transport import Subscriber, check_topic
from vind.transport.framing import (
    check_node_name,
    publisher_frame,
    split_publisher_frame,
    topic_frame,
)

from ._helpers import FAST, RawSender, pose, recv_sensor


@pytest.fixture
def ctx() -> Iterator[zmq.Context[zmq.Socket[bytes]]]:
    c: zmq.Context[zmq.Socket[bytes]] = zmq.Context()
    yield c
    c.destroy(linger=0)


def test_topic_frame_is_nul_terminated() -> None:
    assert topic_frame("imu0") == b"imu0\0"
    assert not topic_frame("imu0_raw").startswith(topic_frame("imu0"))


@pytest.mark.parametrize("bad", ["", "a b", "a\0b", "x" * 201, "tab\t"])
def test_bad_topics_rejected(bad: str) -> None:
    with pytest.raises(TransportError, match="topic"):
        check_topic(bad)


def test_good_topics() -> None:
    for t in ("imu0", "/vind/status", "robot1/odom", "a.b-c:d"):
        assert check_topic(t) == t


def test_node_names() -> None:
    assert check_node_name("ekf-0.a_b") == "ekf-0.a_b"
    with pytest.raises(TransportError, match="node name"):
        check_node_name("a/b")


def test_publisher_frame_round_trip() -> None:
    f = publisher_frame(2**63 + 5, 77, b"ekf0")
    assert split_publisher_frame(f) == (2**63 + 5, 77, "ekf0")
    with pytest.raises(TransportError, match="at least 16 bytes"):
        split_publisher_frame(b"short")


def test_no_prefix_collision_between_imu0_and_imu0_raw(
    ctx: zmq.Context[zmq.Socket[bytes]],
) -> None:
    sender = RawSender(ctx)
    sub = Subscriber(ctx, "imu0", MessageKind.POSE2D, options=FAST)
    try:
        sub.connect(sender.endpoint)
        assert sender.wait_subscription() == b"\x01imu0\0"
        payload = encode(pose())
        sender.send_valid("imu0_raw", payload, 0)  # filtered out by ZeroMQ (prefix imu0\0)
        sender.send(b"imu0", b"vind.v1.Pose2D", payload, publisher_frame(0, 1, b"raw"))
        sender.send(b"imu0\0extra", b"vind.v1.Pose2D", payload, publisher_frame(0, 1, b"raw"))
        sender.send_valid("imu0", payload, 0)
        assert recv_sensor(sub).seq == 0
        # only the one with the exact frame passed; "imu0\0extra" passed the filter and was
        # rejected by the equality check
        assert sub.stats.messages == 1
        assert sub.stats.rejected_malformed == 1
        assert "topic frame" in sub.stats.last_error
    finally:
        sub.close()
        sender.close()
