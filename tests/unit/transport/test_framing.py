"""Wire format: topic framing (no prefix collisions), publisher frame, names."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import zmq

from vind.errors import TransportError
from vind.msg import MessageKind, encode
from vind.transport import Subscriber, check_topic
from vind.transport.framing import (
    META,
    RawMessage,
    check_node_name,
    message_frame,
    split_message,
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


def test_message_frame_round_trip() -> None:
    f = message_frame("imu0", "vind.v1.Pose2D", b"\x01payload\0", 2**63 + 5, 77, "ekf0")
    assert f.startswith(b"imu0\0vind.v1.Pose2D\0")
    assert split_message(f) == RawMessage(
        "imu0", "vind.v1.Pose2D", b"\x01payload\0", 2**63 + 5, "ekf0", 77
    )


@pytest.mark.parametrize(
    ("frame", "why"),
    [
        (b"imu0", "no NUL-terminated topic"),
        (b"\0vind.v1.Pose2D\0", "no NUL-terminated topic"),
        (b"imu0\0vind.v1.Pose2D", "no NUL-terminated type"),
        (b"imu0\0\0" + META.pack(0, 1, 0), "no NUL-terminated type"),
        (b"imu0\0vind.v1.Pose2D\0short", "metadata of 5 bytes, expected ≥ 17"),
        (b"imu0\0vind.v1.Pose2D\0" + META.pack(0, 1, 9) + b"ekf", "node name of 9 bytes"),
        (b"imu0\0vind.v1.Pose2D\0" + META.pack(0, 1, 1) + b"\xff", "not UTF-8"),
    ],
)
def test_split_message_names_what_is_malformed(frame: bytes, why: str) -> None:
    with pytest.raises(TransportError, match=why):
        split_message(frame)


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
        tail = b"vind.v1.Pose2D\0" + META.pack(0, 1, 3) + b"raw" + payload
        sender.send(b"imu0" + tail)  # no NUL after the topic: filtered out too
        sender.send(b"imu0\0extra\0" + tail)  # passes the filter: "extra" is not the type
        sender.send_valid("imu0", payload, 0)
        assert recv_sensor(sub).seq == 0
        # only the exact one passed; "imu0\0extra" passed the filter and was rejected
        assert sub.stats.messages == 1
        assert sub.stats.rejected_malformed == 1
        assert "type 'extra', expected 'vind.v1.Pose2D'" in sub.stats.last_error
    finally:
        sub.close()
        sender.close()
