"""Publishers and subscribers: sequence gaps, malformed input, latest-only, timeouts, HWM."""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest
import zmq

from vind.errors import MessageError, ReceiveTimeout, TransportError
from vind.msg import (
    Estimate,
    EstimateData,
    MessageKind,
    NodeStatus,
    encode,
    message_class,
    schema_of,
    sensor_message,
)
from vind.transport import (
    Publisher,
    PublisherEntry,
    RawMessage,
    SchemaDecoder,
    Subscriber,
    TransportOptions,
)

from ._helpers import FAST, RawSender, malformed_messages, pose, recv_sensor, wait_until

Ctx = zmq.Context[zmq.Socket[bytes]]


@pytest.fixture
def ctx() -> Iterator[Ctx]:
    c: Ctx = zmq.Context()
    yield c
    c.destroy(linger=0)


def _pair(
    ctx: Ctx,
    kind: str = "tcp",
    *,
    hwm: int | None = None,
    latest_only: bool = False,
    kind_or_type: object = MessageKind.POSE2D,
) -> tuple[Publisher, Subscriber]:
    import dataclasses

    opts = dataclasses.replace(FAST, kind=kind)  # type: ignore[arg-type]
    pub = Publisher(ctx, "imu0", MessageKind.POSE2D, node="a", instance=7, options=opts, hwm=hwm)
    sub = Subscriber(
        ctx,
        "imu0",
        kind_or_type,  # type: ignore[arg-type]
        options=opts,
        hwm=hwm,
        latest_only=latest_only,
    )
    sub.connect(pub.endpoint, publisher="a", instance=7)
    pub.wait_for_subscribers(1, 5.0)
    return pub, sub


@pytest.mark.parametrize("kind", ["tcp", "ipc", "inproc"])
def test_round_trip_and_seq_stamped_by_publisher(ctx: Ctx, kind: str) -> None:
    pub, sub = _pair(ctx, kind)
    try:
        m = pose(5).with_seq(999)  # the publisher overrides whatever seq the caller set
        assert [pub.publish(m) for _ in range(3)] == [0, 1, 2]
        got = [recv_sensor(sub) for _ in range(3)]
        assert [g.seq for g in got] == [0, 1, 2]
        assert got[0].stamp_ns == 5
        np.testing.assert_array_equal(got[0].values, m.values)
        assert sub.stats.messages == 3 and sub.stats.lost == 0
        assert pub.stats.messages == 3 and pub.stats.bytes > 0
        assert sub.stats.last_stamp_ns == 5
    finally:
        pub.close()
        sub.close()


def test_gaps_counted_per_publisher_and_restart_is_not_a_gap(ctx: Ctx) -> None:
    sender = RawSender(ctx)
    sub = Subscriber(ctx, "imu0", MessageKind.POSE2D, options=FAST)
    try:
        sub.connect(sender.endpoint)
        sender.wait_subscription()
        for seq in (0, 1, 4, 5, 9):  # gaps of 2 and 3
            sender.send_valid("imu0", encode(pose().with_seq(seq)), seq, node="a", instance=1)
        for seq in (10, 12):  # another publisher: its own sequence (gap of 1)
            sender.send_valid("imu0", encode(pose().with_seq(seq)), seq, node="b", instance=2)
        for seq in (0, 1):  # node a restarted: new instance, seq from 0 again: no gap
            sender.send_valid("imu0", encode(pose().with_seq(seq)), seq, node="a", instance=3)
        got = [recv_sensor(sub).seq for _ in range(9)]
        assert got == [0, 1, 4, 5, 9, 10, 12, 0, 1]
        assert sub.stats.lost == 2 + 3 + 1
    finally:
        sub.close()
        sender.close()


def test_malformed_messages_are_rejected_counted_and_the_subscriber_goes_on(
    ctx: Ctx, caplog: pytest.LogCaptureFixture
) -> None:
    sender = RawSender(ctx)
    sub = Subscriber(ctx, "imu0", MessageKind.POSE2D, options=FAST)
    good = encode(pose())
    try:
        sub.connect(sender.endpoint)
        sender.wait_subscription()
        bad = malformed_messages()
        with caplog.at_level("WARNING", logger="vind.transport.subscriber"):
            for frames in bad:
                sender.send(*frames)
            sender.send_valid("imu0", good, 0)
            assert recv_sensor(sub).seq == 0
        assert sub.stats.rejected_malformed == len(bad)
        assert sub.stats.messages == 1
        assert "rejected a message" in caplog.text
        with pytest.raises(ReceiveTimeout):
            sub.recv(0.05)
    finally:
        sub.close()
        sender.close()


def test_receive_timeout_raises(ctx: Ctx) -> None:
    sub = Subscriber(ctx, "nothing", MessageKind.POSE2D, options=FAST)
    try:
        t0 = time.monotonic()
        with pytest.raises(ReceiveTimeout, match="'nothing'.*no publisher connected"):
            sub.recv(0.2)
        assert time.monotonic() - t0 >= 0.19
        with pytest.raises(TimeoutError):  # also the builtin
            sub.recv(0.01)
    finally:
        sub.close()


def test_latest_only_hands_on_the_newest(ctx: Ctx) -> None:
    pub, sub = _pair(ctx, "inproc", latest_only=True)
    try:
        for i in range(50):
            pub.publish(pose(i + 1))
        wait_until(lambda: bool(sub.sockets[0].poll(0)), what="data queued")
        wait_until(lambda: _drained(sub) == 50, what="all read")
        assert sub.stats.dropped == 49
        assert sub.stats.lost == 0
    finally:
        pub.close()
        sub.close()


def _drained(sub: Subscriber) -> int:
    got: list[object] = []
    sub.drain(sub.sockets[0], got.append, limit=10_000)
    if got:
        _drained.last = got  # type: ignore[attr-defined]
        assert len(got) == 1
        value = got[0]
        assert hasattr(value, "stamp_ns") and value.stamp_ns == 50
    return sub.stats.messages


def test_latest_only_recv(ctx: Ctx) -> None:
    pub, sub = _pair(ctx, "inproc", latest_only=True)
    try:
        for i in range(10):
            pub.publish(pose(i + 1))
        wait_until(lambda: sub.stats.messages == 0 and bool(sub.sockets[0].poll(0)))
        time.sleep(0)  # inproc: all ten are queued as soon as sent
        assert recv_sensor(sub).stamp_ns == 10
    finally:
        pub.close()
        sub.close()


def test_hwm_bounds_the_queue_and_the_gap_is_counted(ctx: Ctx) -> None:
    pub, sub = _pair(ctx, "inproc", hwm=10)
    try:
        for i in range(5000):
            pub.publish(pose(i + 1))
        got: list[object] = []
        while True:
            n = sub.drain(sub.sockets[0], got.append, limit=100_000)
            if n == 0:
                break
        # inproc: the pipe holds at most SNDHWM + RCVHWM messages
        assert 10 <= len(got) <= 20
        assert sub.stats.lost == 0  # not yet visible: nothing after the gap
        # the publisher sees the freed pipe when it next processes its commands: publish until
        # one more message comes through
        last = None
        for _ in range(100):
            pub.publish(pose(9999))
            try:
                last = recv_sensor(sub, 0.02)
                break
            except ReceiveTimeout:
                continue
        assert last is not None and last.seq >= 5000
        assert sub.stats.lost == last.seq - len(got)
    finally:
        pub.close()
        sub.close()


def test_generic_subscriber_and_schema_decoding(ctx: Ctx) -> None:
    pub, sub = _pair(ctx, "inproc", kind_or_type=None)
    try:
        pub.publish(pose(42))
        raw = sub.recv_raw(2.0)
        assert isinstance(raw, RawMessage)
        assert (raw.topic, raw.type_name, raw.seq, raw.publisher, raw.instance) == (
            "imu0",
            "vind.v1.Pose2D",
            0,
            "a",
            7,
        )
        decoder = SchemaDecoder(schemas={"vind.v1.Pose2D": schema_of(message_class(raw.type_name))})
        msg = decoder.decode(raw)
        assert msg.DESCRIPTOR.full_name == "vind.v1.Pose2D"
        assert msg.header.stamp_ns == 42  # type: ignore[attr-defined]
        with pytest.raises(MessageError, match="no schema"):
            SchemaDecoder().decode(("vind.v1.Other", b""))
    finally:
        pub.close()
        sub.close()


def test_typed_publish_checks(ctx: Ctx) -> None:
    pub = Publisher(ctx, "imu0", MessageKind.POSE2D, node="a", instance=1, options=FAST)
    try:
        tw = sensor_message(MessageKind.TWIST2D, 1, [0, 0, 0], np.eye(3))
        with pytest.raises(MessageError, match="publishes vind.v1.Pose2D, got a Twist2D"):
            pub.publish(tw)
        with pytest.raises(MessageError, match="got a vind.v1.NodeStatus"):
            pub.publish_raw(NodeStatus())
        with pytest.raises(TransportError, match="unknown message type"):
            Publisher(ctx, "x", "vind.v1.Nope", node="a", instance=1, options=FAST)
    finally:
        pub.close()
    with pytest.raises(TransportError, match="closed"):
        pub.publish(pose())


def test_raw_protobuf_and_estimates(ctx: Ctx) -> None:
    import dataclasses

    opts = dataclasses.replace(FAST, kind="inproc")
    st_pub = Publisher(ctx, "/vind/status", NodeStatus, node="a", instance=1, options=opts)
    est_pub = Publisher(ctx, "est", Estimate, node="a", instance=1, options=opts)
    st_sub = Subscriber(ctx, "/vind/status", NodeStatus, options=opts)
    est_sub = Subscriber(ctx, "est", Estimate, options=opts)
    try:
        st_sub.connect(st_pub.endpoint)
        est_sub.connect(est_pub.endpoint)
        st_pub.wait_for_subscribers(1, 2)
        est_pub.wait_for_subscribers(1, 2)
        st_pub.publish_raw(NodeStatus(node="a", pid=3))
        est = EstimateData.build(7, ("x", "y"), [1.0, 2.0], ("x", "y"), np.eye(2))
        est_pub.publish(est)
        est_pub.publish(est)
        got = st_sub.recv(2)
        assert isinstance(got, NodeStatus) and got.node == "a" and got.header.seq == 0
        e = est_sub.recv(2)
        e = est_sub.recv(2)
        assert isinstance(e, EstimateData) and e.seq == 1 and e.stamp_ns == 7
    finally:
        for x in (st_pub, est_pub, st_sub, est_sub):
            x.close()


def test_update_publishers_prunes_only_when_authoritative(ctx: Ctx) -> None:
    sub = Subscriber(ctx, "imu0", MessageKind.POSE2D, options=FAST)
    try:

        def entry(node: str, instance: int, port: int) -> PublisherEntry:
            return PublisherEntry(
                node, instance, "h", 1, f"tcp://127.0.0.1:{port}", "vind.v1.Pose2D"
            )

        assert sub.update_publishers([entry("a", 1, 1), entry("b", 1, 2)]) == (2, 0)
        # a restarted directory that does not know b yet: b stays connected
        assert sub.update_publishers([entry("a", 1, 1)], prune=False) == (0, 0)
        # a restarted at another endpoint: its old connection is replaced even so
        assert sub.update_publishers([entry("a", 2, 3)], prune=False) == (1, 1)
        assert sorted(sub.endpoints) == ["tcp://127.0.0.1:2", "tcp://127.0.0.1:3"]
        assert sub.drop_instance("b", 1) == 1
        assert sub.update_publishers([], prune=True) == (0, 1)
        assert sub.endpoints == []
    finally:
        sub.close()


def test_options_validate() -> None:
    with pytest.raises(ValueError, match="TransportOptions.kind"):
        TransportOptions(kind="udp")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="hwm"):
        TransportOptions(hwm=0)
    with pytest.raises(ValueError, match="reconnect_ivl_max_s"):
        TransportOptions(reconnect_ivl_s=1.0, reconnect_ivl_max_s=0.5)
    o = TransportOptions(hwm_per_topic={"imu0": 5})
    assert o.hwm_of("imu0") == 5 and o.hwm_of("other") == 1000
    from vind.transport import DirectoryOptions, SecurityOptions

    with pytest.raises(ValueError, match="refresh_s: expected less than ttl_s"):
        DirectoryOptions(ttl_s=1.0, refresh_s=1.0)
    s = SecurityOptions(topic_publishers={"imu0": ("a",)}, subscribers=("x",))
    assert s.may_publish("imu0", "a") and not s.may_publish("imu0", "b")
    assert s.may_publish("other", "b")
    assert s.subscribers_of("imu0") == frozenset({"x"})
