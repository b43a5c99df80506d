"""The Node API: single-process mode, callbacks and queues, timers, status, directory restarts,
malformed input, background mode, signals."""

from __future__ import annotations

import collections
import dataclasses
import os
import queue
import signal
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest
import zmq

from vind.errors import ReceiveTimeout, SecurityError, TransportError
from vind.msg import MessageKind, NodeStatus, SensorMessage, encode, sensor_message
from vind.node import InprocSystem, Node, NodeOptions, ReplayClock
from vind.node.status import HEALTH_DEGRADED, HEALTH_OK, health_name
from vind.transport import (
    DirectoryClient,
    DirectoryOptions,
    DirectoryServer,
    RawMessage,
    SecurityOptions,
    TransportOptions,
    generate_keys,
)
from vind.transport.framing import message_frame

FAST = TransportOptions(
    reconnect_ivl_s=0.05,
    reconnect_ivl_max_s=0.1,
    heartbeat_ivl_s=0.2,
    heartbeat_timeout_s=0.6,
    heartbeat_ttl_s=0.6,
)


def pose(stamp_ns: int = 1) -> SensorMessage:
    return sensor_message(MessageKind.POSE2D, stamp_ns, [1.0, 2.0, 0.5], np.eye(3))


@pytest.fixture
def system() -> Iterator[InprocSystem]:
    s = InprocSystem(ttl_s=1.0, refresh_s=0.2, status_period_s=0.1)
    yield s
    s.close()


def test_single_process_publish_subscribe(system: InprocSystem) -> None:
    a, b = system.node("a"), system.node("b")
    pub = a.publisher("imu0", MessageKind.POSE2D)
    got: list[SensorMessage] = []
    threads: set[int] = set()

    def on_pose(m: SensorMessage) -> None:
        threads.add(threading.get_ident())
        got.append(m)

    sub = b.subscribe("imu0", on_pose, MessageKind.POSE2D)
    system.spin_until(lambda: pub.subscriber_count() == 1)
    assert sub.publishers == ["a"]
    for i in range(20):
        pub.publish(pose(i + 1))
    system.spin_until(lambda: len(got) == 20)
    assert [m.seq for m in got] == list(range(20))
    assert threads == {threading.get_ident()}  # callbacks on the spinning thread
    assert sub.stats.messages == 20 and sub.stats.lost == 0
    assert a.registered and b.registered
    with pytest.raises(TransportError, match="publishes 'imu0' already"):
        a.publisher("imu0", MessageKind.POSE2D)


def test_queue_and_deque_sinks_and_generic_mode(system: InprocSystem) -> None:
    a, b = system.node("a"), system.node("b")
    pub = a.publisher("imu0", MessageKind.POSE2D)
    q: queue.Queue[object] = queue.Queue(maxsize=3)
    d: collections.deque[object] = collections.deque()
    s_q = b.subscribe("imu0", q, MessageKind.POSE2D)
    b.subscribe("imu0", d)  # generic: RawMessage
    system.spin_until(lambda: pub.subscriber_count() == 2)
    for i in range(5):
        pub.publish(pose(i + 1))
    system.spin_until(lambda: len(d) == 5)
    assert q.qsize() == 3 and s_q.stats.dropped == 2
    raw = d[0]
    assert isinstance(raw, RawMessage) and raw.publisher == "a" and raw.instance == a.instance


def test_latest_only_subscription(system: InprocSystem) -> None:
    a, b = system.node("a"), system.node("b")
    pub = a.publisher("imu0", MessageKind.POSE2D)
    got: list[SensorMessage] = []
    b.subscribe("imu0", got.append, MessageKind.POSE2D, latest_only=True)
    system.spin_until(lambda: pub.subscriber_count() == 1)
    for i in range(100):
        pub.publish(pose(i + 1))
    a.spin_once(0)
    b.spin_once(0.5)
    assert len(got) == 1 and got[0].stamp_ns == 100


def test_timers_on_the_wall_clock(system: InprocSystem) -> None:
    n = system.node("t")
    ticks: list[int] = []
    once: list[int] = []
    t = n.timer(0.01, lambda: ticks.append(1))
    n.timer(0.03, lambda: once.append(1), oneshot=True)
    n.spin_until(lambda: len(ticks) >= 10, 3.0)
    t.cancel()
    fired = t.fired
    n.spin_until(lambda: len(once) == 1, 1.0)
    for _ in range(5):
        n.spin_once(0.02)
    assert t.fired == fired and len(once) == 1
    with pytest.raises(ValueError, match="period_s"):
        n.timer(0, lambda: None)


def test_timers_follow_a_replay_clock(system: InprocSystem) -> None:
    clock = ReplayClock(0)
    n = system.node("replay", clock=clock)
    ticks: list[int] = []
    n.timer(0.1, lambda: ticks.append(clock.now_ns()))
    for _ in range(3):
        n.spin_once(0.01)
    assert ticks == []  # replay time does not move by itself
    for k in range(1, 11):
        clock.set_ns(k * 50_000_000)  # 0.05 s steps
        n.spin_once(0.01)
    assert ticks == [100_000_000 * k for k in range(1, 6)]
    clock.set_ns(10 * 1_000_000_000)  # a jump: one tick, not a burst
    n.spin_once(0.01)
    assert len(ticks) == 6


def test_status_published_and_health(system: InprocSystem) -> None:
    a, tool = system.node("a"), system.node("tool")
    pub = a.publisher("imu0", MessageKind.POSE2D)
    statuses: list[NodeStatus] = []
    tool.subscribe("/vind/status", statuses.append, NodeStatus)

    def of_a() -> list[NodeStatus]:
        return [s for s in statuses if s.node == "a"]

    pub.publish(pose())
    system.spin_until(lambda: len(of_a()) >= 2 and len(of_a()[-1].streams) >= 2)
    last = of_a()[-1]
    assert last.health == HEALTH_OK and not last.secure and last.pid == os.getpid()
    streams = {(s.topic, s.outgoing): s for s in last.streams}
    assert streams[("imu0", True)].messages == 1
    assert streams[("imu0", True)].message_type == "vind.v1.Pose2D"
    assert health_name(last.health) == "OK"

    def boom() -> None:
        raise RuntimeError("callback failed")

    a.timer(0.01, boom, oneshot=True)
    system.spin_until(lambda: bool(of_a()) and of_a()[-1].health == HEALTH_DEGRADED)
    assert "RuntimeError: callback failed" in of_a()[-1].last_error


def test_malformed_input_does_not_stop_the_node() -> None:
    ctx: zmq.Context[zmq.Socket[bytes]] = zmq.Context()
    xpub = ctx.socket(zmq.XPUB)
    xpub.setsockopt(zmq.LINGER, 0)
    xpub.bind("tcp://127.0.0.1:*")
    endpoint = xpub.getsockopt(zmq.LAST_ENDPOINT).decode()  # type: ignore[union-attr]
    opts = NodeOptions(transport=FAST, directory=DirectoryOptions(endpoint=None), status_period_s=0)
    node = Node("n", opts, context=ctx)
    try:
        got: list[SensorMessage] = []
        sub = node.subscribe("imu0", got.append, MessageKind.POSE2D, endpoints=[endpoint])
        assert xpub.poll(5000)
        xpub.recv()
        xpub.send(message_frame("imu0", "vind.v1.Pose2D", b"\x01\x02", 0, 1, "x"))
        xpub.send_multipart([b"imu0\0vind.v1.Pose2D\0", b"garbage"])  # two frames
        xpub.send(message_frame("imu0", "vind.v1.Pose2D", encode(pose()), 0, 1, "x"))
        node.spin_until(lambda: len(got) == 1, 5.0)
        assert sub.stats.rejected_malformed == 2
    finally:
        node.close()
        xpub.close(0)
        ctx.destroy(linger=0)


def test_background_mode_and_calls_from_other_threads(system: InprocSystem) -> None:
    a, b = system.node("a"), system.node("b")
    pub = a.publisher("imu0", MessageKind.POSE2D)
    b.start()
    a.start()
    got: queue.Queue[SensorMessage] = queue.Queue()
    on_thread: list[str] = []

    def on_pose(m: SensorMessage) -> None:
        got.put(m)
        on_thread.append(threading.current_thread().name)

    b.subscribe("imu0", on_pose, MessageKind.POSE2D)
    deadline = time.monotonic() + 5
    while pub.subscriber_count() == 0:
        assert time.monotonic() < deadline
        time.sleep(0.005)
    pub.publish(pose(7))
    assert got.get(timeout=5).stamp_ns == 7
    assert on_thread == ["vind-b"]
    done = threading.Event()
    b.call_soon(done.set)
    assert done.wait(5)
    with pytest.raises(TransportError, match="runs already"):
        b.start()
    b.close()
    assert b.closed
    with pytest.raises(TransportError, match="closed"):
        b.spin_once(0)


def test_directory_restart_loses_nothing() -> None:
    """The directory dies and comes back: data flows meanwhile, nodes register again."""
    refresh = 0.2
    first = DirectoryServer("tcp://127.0.0.1:*", ttl_s=1.0, transport=FAST).start()
    endpoint = first.endpoint
    opts = NodeOptions(
        transport=FAST,
        directory=DirectoryOptions(
            endpoint=endpoint, ttl_s=1.0, refresh_s=refresh, request_timeout_s=0.1
        ),
        status_period_s=0,
    )
    ctx: zmq.Context[zmq.Socket[bytes]] = zmq.Context()
    a, b = Node("a", opts, context=ctx), Node("b", opts, context=ctx)
    client = DirectoryClient(
        dataclasses.replace(opts.directory, request_timeout_s=0.5), transport=FAST
    )
    second = None
    try:
        pub = a.publisher("imu0", MessageKind.POSE2D)
        got: list[SensorMessage] = []
        b.subscribe("imu0", got.append, MessageKind.POSE2D)

        def spin(pred: object, timeout_s: float = 5.0) -> None:
            deadline = time.monotonic() + timeout_s
            while not pred():  # type: ignore[operator]
                assert time.monotonic() < deadline, "timed out"
                a.spin_once(0.005)
                b.spin_once(0.005)

        spin(lambda: pub.subscriber_count() == 1)
        first.stop()
        for i in range(50):  # the directory is down: data still flows
            pub.publish(pose(i + 1))
            spin(lambda: True)
        spin(lambda: len(got) == 50)
        for _ in range(10):  # refreshes fail meanwhile, nothing breaks
            spin(lambda: True)
            time.sleep(0.02)
        second = DirectoryServer(endpoint, ttl_s=1.0, transport=FAST).start()
        t0 = time.monotonic()
        spin(
            lambda: (
                a.registered
                and b.registered
                and a.directory is not None
                and a.directory.epoch == second.epoch
                and b.directory is not None
                and b.directory.epoch == second.epoch
            )
        )
        spin(lambda: {n.name for n in client.list_nodes()} == {"a", "b"})
        assert time.monotonic() - t0 < 2 * refresh + 0.3
        for i in range(10):
            pub.publish(pose(100 + i))
        spin(lambda: len(got) == 60)
        assert b.subscriptions[0].stats.lost == 0
    finally:
        client.close()
        a.close()
        b.close()
        if second is not None:
            second.stop()
        ctx.destroy(linger=0)


def test_no_directory_and_manual_endpoints() -> None:
    opts = NodeOptions(transport=FAST, directory=DirectoryOptions(endpoint=None), status_period_s=0)
    with Node("a", opts) as a, Node("b", opts) as b:
        pub = a.publisher("imu0", MessageKind.POSE2D)
        got: list[SensorMessage] = []
        b.subscribe("imu0", got.append, MessageKind.POSE2D, endpoints=[(pub.endpoint, "a")])
        deadline = time.monotonic() + 5
        while pub.subscriber_count() == 0:
            assert time.monotonic() < deadline
            b.spin_once(0.01)
        pub.publish(pose())
        b.spin_until(lambda: len(got) == 1)
        assert not a.registered
        with pytest.raises(ReceiveTimeout, match="condition not met"):
            b.spin_until(lambda: False, 0.05)


def test_secure_node_refuses_topics_it_may_not_publish(tmp_path: object) -> None:
    from pathlib import Path

    keys = Path(str(tmp_path))
    generate_keys(keys, "cam")
    sec = SecurityOptions(enabled=True, keys_dir=keys, topic_publishers={"pose": ("ekf",)})
    opts = NodeOptions(
        transport=FAST, directory=DirectoryOptions(endpoint=None), security=sec, status_period_s=0
    )
    with Node("cam", opts) as cam:
        assert cam.secure
        with pytest.raises(SecurityError, match="does not let 'cam' publish it"):
            cam.publisher("pose", MessageKind.POSE2D)
        assert cam.publisher("other", MessageKind.POSE2D).secure
    with pytest.raises(SecurityError, match="secret key of 'nokey' not found"):
        Node("nokey", opts)


def test_run_until_signal() -> None:
    opts = NodeOptions(transport=FAST, directory=DirectoryOptions(endpoint=None), status_period_s=0)
    node = Node("sig", opts)
    node.timer(0.02, lambda: os.kill(os.getpid(), signal.SIGTERM), oneshot=True)
    before = signal.getsignal(signal.SIGTERM)
    assert node.run_until_signal() == signal.SIGTERM
    assert node.closed
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_condition_degrades_the_node_while_it_lasts() -> None:
    # no directory: nothing else (an unconnected agent) degrades it meanwhile
    options = NodeOptions(directory=DirectoryOptions(endpoint=None), status_period_s=0)
    node = Node("cond", options)
    assert node.health() == HEALTH_OK
    node.set_condition("gps", "gps: no data")
    assert node.health() == HEALTH_DEGRADED and node.last_error == "gps: no data"
    node.set_error("something else")
    node.set_condition("gps", "gps: no data")  # unchanged: the newer error stays the last
    assert node.last_error == "something else"
    time.sleep(2.1)  # past the while set_error degrades a node for (status period ≤ 1 s)
    assert node.health() == HEALTH_DEGRADED  # the condition holds it
    node.set_condition("gps", None)
    assert node.health() == HEALTH_OK
    node.close()
