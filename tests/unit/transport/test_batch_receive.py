"""``Subscriber.recv_batch``: the same checks, rejections, reasons and gap counts as ``recv``,
handed on as one validated ``MessageBatch``."""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest
import zmq

from vind.errors import ReceiveTimeout, TransportError
from vind.msg import ClockBase, MessageBatch, MessageKind, SensorMessage, encode, sensor_message
from vind.transport import Publisher, Subscriber

from ._helpers import FAST, RawSender, malformed_messages, pose, recv_sensor, wait_until

Ctx = zmq.Context[zmq.Socket[bytes]]
INPROC = dataclasses.replace(FAST, kind="inproc")


@pytest.fixture
def ctx() -> Iterator[Ctx]:
    c: Ctx = zmq.Context()
    yield c
    c.destroy(linger=0)


def _pair(ctx: Ctx, **kw: object) -> tuple[Publisher, Subscriber]:
    pub = Publisher(ctx, "imu0", MessageKind.POSE2D, node="a", instance=7, options=INPROC)
    sub = Subscriber(ctx, "imu0", MessageKind.POSE2D, options=INPROC, **kw)  # type: ignore[arg-type]
    sub.connect(pub.endpoint, publisher="a")
    pub.wait_for_subscribers(1, 5.0)
    return pub, sub


def _batches(sub: Subscriber, count: int, max_messages: int = 256) -> list[MessageBatch]:
    out: list[MessageBatch] = []
    while sum(map(len, out)) < count:
        out.append(sub.recv_batch(max_messages, 2.0))
    return out


class _Reasons:
    """Every rejection of a subscriber, in order (the log line is rate-limited)."""

    def __init__(self, sub: Subscriber) -> None:
        self.reasons: list[tuple[str, bool]] = []
        orig = sub._reject

        def record(reason: str, conn: object, *, unauthorised: bool = False) -> None:
            if sub._deferred is None:  # applied now (recv_batch defers, then applies in order)
                self.reasons.append((reason, unauthorised))
            orig(reason, conn, unauthorised=unauthorised)  # type: ignore[arg-type]

        sub._reject = record  # type: ignore[method-assign]


def test_batch_of_valid_messages(ctx: Ctx) -> None:
    pub, sub = _pair(ctx)
    try:
        sent = [pose(i + 1, x=float(i)) for i in range(300)]
        for m in sent:
            pub.publish(m)
        batches = _batches(sub, 300, max_messages=128)
        assert all(isinstance(b, MessageBatch) and 0 < len(b) <= 128 for b in batches)
        got = [m for b in batches for m in b]
        assert [m.seq for m in got] == list(range(300))
        for a, b in zip(got, sent, strict=True):
            assert a.equals(b.with_seq(a.seq))
        assert sub.stats.messages == 300 and sub.stats.lost == 0 and sub.stats.rejected == 0
        assert sub.stats.last_stamp_ns == 300
        with pytest.raises(ReceiveTimeout):
            sub.recv_batch(10, 0.05)
    finally:
        pub.close()
        sub.close()


def test_batch_rejects_what_recv_rejects_with_the_same_reasons(ctx: Ctx) -> None:
    sender = RawSender(ctx)
    one = Subscriber(ctx, "imu0", MessageKind.POSE2D, options=FAST)
    many = Subscriber(ctx, "imu0", MessageKind.POSE2D, options=FAST)
    seen = {"one": _Reasons(one), "many": _Reasons(many)}
    try:
        for sub in (one, many):
            sub.connect(sender.endpoint)
            sender.wait_subscription()
        bad = malformed_messages()
        # bad and good interleaved, twice: rejections in message order on both paths
        for _ in range(2):
            for seq, frames in enumerate(bad):
                sender.send(*frames)
                sender.send_valid("imu0", encode(pose().with_seq(seq)), seq)
        n = 2 * len(bad)
        got_one = [recv_sensor(one).seq for _ in range(n)]
        got_many = [m.seq for b in _batches(many, n) for m in b]
        assert got_one == got_many
        assert seen["one"].reasons == seen["many"].reasons
        assert len(seen["one"].reasons) == 2 * len(bad)
        for field in ("messages", "lost", "rejected_malformed", "rejected_unauthorised", "bytes"):
            assert getattr(one.stats, field) == getattr(many.stats, field), field
        assert one.stats.last_error == many.stats.last_error
        # a batch of bad messages only: nothing valid within the timeout
        for frames in bad:
            sender.send(*frames)
        with pytest.raises(ReceiveTimeout):
            many.recv_batch(64, 0.2)
        assert many.stats.rejected_malformed == 3 * len(bad)
        sender.send_valid("imu0", encode(pose().with_seq(99)), 99)
        assert [m.seq for m in many.recv_batch(64, 2.0)] == [99]
    finally:
        one.close()
        many.close()
        sender.close()


def test_batch_counts_gaps_as_recv_does(ctx: Ctx) -> None:
    sender = RawSender(ctx)
    one = Subscriber(ctx, "imu0", MessageKind.POSE2D, options=FAST)
    many = Subscriber(ctx, "imu0", MessageKind.POSE2D, options=FAST)
    try:
        for sub in (one, many):
            sub.connect(sender.endpoint)
            sender.wait_subscription()
        plan = [("a", 1, s) for s in (0, 1, 4, 5, 9)] + [("b", 2, s) for s in (3, 4, 8)]
        plan += [("a", 1, s) for s in (10, 12)] + [("a", 3, s) for s in (0, 2)]  # a restarted
        for node, instance, seq in plan:
            payload = encode(pose().with_seq(seq))
            sender.send_valid("imu0", payload, seq, node=node, instance=instance)
        got_one = [recv_sensor(one).seq for _ in plan]
        got_many = [m.seq for b in _batches(many, len(plan), max_messages=3) for m in b]
        assert got_one == got_many == [s for _, _, s in plan]
        assert one.stats.lost == many.stats.lost == 2 + 3 + 3 + 1 + 1
    finally:
        one.close()
        many.close()
        sender.close()


def test_batch_ends_where_frame_source_clock_or_stamp_order_changes(ctx: Ctx) -> None:
    pub, sub = _pair(ctx)
    kind = MessageKind.POSE2D

    def msg(stamp: int, frame: str = "odom", source: str = "", clock: int = 0) -> SensorMessage:
        return sensor_message(
            kind, stamp, [1.0, 2.0, 0.5], np.eye(3) * 0.1, frame_id=frame, source_id=source,
            clock=clock or ClockBase.EPOCH,
        )  # fmt: skip

    try:
        plan = [msg(1), msg(2), msg(2), msg(3, "map"), msg(4, "map"), msg(1, "map")]
        plan += [msg(2, "map", "gps"), msg(3, "map", "gps", ClockBase.BOOT), msg(4, "map", "gps")]
        for m in plan:
            pub.publish(m)
        wait_until(lambda: bool(sub.sockets[0].poll(0)), what="queued")
        sizes = []
        got: list[SensorMessage] = []
        while len(got) < len(plan):
            b = sub.recv_batch(100, 2.0)
            sizes.append(len(b))
            assert np.all(np.diff(b.stamps_ns) >= 0)
            got.extend(b)
        assert sizes == [3, 2, 1, 1, 1, 1]
        for a, m in zip(got, plan, strict=True):
            assert a.equals(m.with_seq(a.seq))
        assert [m.seq for m in got] == list(range(len(plan)))
    finally:
        pub.close()
        sub.close()


def test_batch_in_latest_only_mode_is_the_newest(ctx: Ctx) -> None:
    pub, sub = _pair(ctx, latest_only=True)
    try:
        for i in range(20):
            pub.publish(pose(i + 1))
        wait_until(lambda: bool(sub.sockets[0].poll(0)), what="queued")
        wait_until(lambda: sub.stats.messages == 0 and bool(sub.sockets[0].poll(0)), what="q")
        got: list[int] = []
        while not got or got[-1] != 20:
            b = sub.recv_batch(100, 2.0)
            assert len(b) == 1
            got.append(int(b.stamps_ns[0]))
        assert sub.stats.dropped == 20 - len(got)
        assert sub.stats.lost == 0
    finally:
        pub.close()
        sub.close()


def test_batch_needs_a_sensor_kind(ctx: Ctx) -> None:
    generic = Subscriber(ctx, "imu0", None, options=INPROC)
    status = Subscriber(ctx, "/vind/status", "vind.v1.NodeStatus", options=INPROC)
    typed = Subscriber(ctx, "imu0", MessageKind.POSE2D, options=INPROC)
    try:
        with pytest.raises(TransportError, match="generic mode"):
            generic.recv_batch()
        with pytest.raises(TransportError, match="NodeStatus"):
            status.recv_batch()
        with pytest.raises(ValueError, match="max_messages"):
            typed.recv_batch(0)
        with pytest.raises(ReceiveTimeout, match="no publisher connected"):
            typed.recv_batch(10, 0.02)
    finally:
        for s in (generic, status, typed):
            s.close()


def test_batch_from_several_publishers_and_after_recv(ctx: Ctx) -> None:
    pubs = [
        Publisher(ctx, "imu0", MessageKind.POSE2D, node=n, instance=i, options=INPROC)
        for i, n in enumerate(("a", "b"), start=1)
    ]
    sub = Subscriber(ctx, "imu0", MessageKind.POSE2D, options=INPROC)
    try:
        for p in pubs:
            sub.connect(p.endpoint, publisher=p.node)
            p.wait_for_subscribers(1, 5.0)
        for i in range(10):
            for p in pubs:
                p.publish(pose(i + 1))
        first = recv_sensor(sub)  # recv drains a socket into the buffer: the batch takes it on
        rest: list[SensorMessage] = []
        while len(rest) < 19:
            rest.extend(sub.recv_batch(256, 2.0))
        assert first.stamp_ns == 1
        assert sorted(m.stamp_ns for m in [first, *rest]) == sorted(2 * list(range(1, 11)))
        assert sub.stats.messages == 20 and sub.stats.lost == 0
    finally:
        for p in pubs:
            p.close()
        sub.close()


def test_recv_reads_a_backlog_ahead_in_order(ctx: Ctx) -> None:
    pub, sub = _pair(ctx)
    try:
        # a consumer behind: 40 messages queued, with a frame change in the middle
        sent = [pose(i + 1, x=float(i)) for i in range(40)]
        sent[25] = dataclasses.replace(sent[25], frame_id="other")
        for m in sent:
            pub.publish(m)
        wait_until(lambda: sub._single is not None)
        time.sleep(0.05)  # all queued
        first = recv_sensor(sub)
        assert len(sub._buffer) == 39  # the rest was read ahead and decoded together
        got = [first] + [recv_sensor(sub) for _ in range(39)]
        for a, b in zip(got, sent, strict=True):
            assert a.equals(b.with_seq(a.seq))
        assert [m.frame_id for m in got].count("other") == 1
        assert sub.stats.messages == 40 and sub.stats.lost == 0 and sub.stats.rejected == 0

        # a consumer that keeps up: after a wake-up nothing is read ahead
        def later() -> None:  # the only user of the publisher meanwhile
            pub.publish(pose(100))
            pub.publish(pose(101))

        timer = threading.Timer(0.05, later)
        timer.start()
        assert recv_sensor(sub).stamp_ns == 100
        timer.join()
        assert not sub._buffer
        assert recv_sensor(sub).stamp_ns == 101
    finally:
        pub.close()
        sub.close()
