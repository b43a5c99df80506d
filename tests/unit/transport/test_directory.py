"""The directory: register, lookup, TTL expiry, epochs, events, refusal, client timeouts."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest

from vind.errors import DirectoryError, ReceiveTimeout
from vind.msg import MESSAGE_TYPES, schema_of
from vind.msg.directory import (
    DIRECTORY_EVENT_KIND_NODE_CHANGED,
    DIRECTORY_EVENT_KIND_NODE_DOWN,
    DIRECTORY_EVENT_KIND_NODE_UP,
    DirectoryEvent,
    NodeRegistration,
)
from vind.transport import (
    DirectoryClient,
    DirectoryEvents,
    DirectoryOptions,
    DirectoryServer,
)

from ._helpers import FAST, wait_until


@pytest.fixture
def server() -> Iterator[DirectoryServer]:
    s = DirectoryServer("tcp://127.0.0.1:*", ttl_s=0.6, transport=FAST).start()
    yield s
    s.stop()


def _client(endpoint: str, timeout_s: float = 0.5, retries: int = 2) -> DirectoryClient:
    return DirectoryClient(
        DirectoryOptions(
            endpoint=endpoint,
            ttl_s=1.0,
            refresh_s=0.2,
            request_timeout_s=timeout_s,
            retries=retries,
        ),
        transport=FAST,
    )


@pytest.fixture
def client(server: DirectoryServer) -> Iterator[DirectoryClient]:
    c = _client(server.endpoint)
    yield c
    c.close()


def _reg(name: str, instance: int = 1, topic: str = "imu0", port: int = 1) -> NodeRegistration:
    reg = NodeRegistration(name=name, host="h", pid=10, instance=instance)
    if topic:
        reg.publications.add(
            topic=topic,
            message_type="vind.v1.Pose2D",
            endpoint=f"tcp://127.0.0.1:{port}",
            schema=b"schema-bytes",
        )
    reg.subscriptions.append("cmd")
    return reg


def test_register_lookup_list(client: DirectoryClient, server: DirectoryServer) -> None:
    info = client.ping()
    assert info.epoch == server.epoch and info.ttl_s == pytest.approx(0.6)
    assert info.events_endpoint == server.events_endpoint
    assert client.register(_reg("a")).known
    client.register(_reg("b", topic="", port=2))
    (imu,) = client.lookup("imu0")
    assert imu.message_type == "vind.v1.Pose2D" and imu.schema is None
    (p,) = imu.publishers
    assert (p.node, p.instance, p.endpoint, p.pid) == ("a", 1, "tcp://127.0.0.1:1", 10)
    topics = {t.topic: t for t in client.list_topics()}
    assert set(topics) == {"imu0", "cmd"}
    # a Vind type decodes with Vind's own schema, whatever a node registers (issue 15)
    own = schema_of(MESSAGE_TYPES["vind.v1.Pose2D"])
    assert topics["imu0"].schema == own
    assert topics["cmd"].subscribers == ("a", "b") and topics["cmd"].publishers == ()
    assert client.schemas() == {"vind.v1.Pose2D": own}
    (unknown,) = client.lookup(["nobody"])
    assert unknown.publishers == () and unknown.message_type == ""
    nodes = {n.name: n for n in client.list_nodes()}
    assert set(nodes) == {"a", "b"}
    assert nodes["a"].publications[0].topic == "imu0"
    assert 0 < nodes["a"].expires_in_s <= 0.6


def test_ttl_expiry_and_refresh(client: DirectoryClient) -> None:
    client.register(_reg("a"))
    client.register(_reg("b"))
    t0 = time.monotonic()
    while time.monotonic() - t0 < 1.0:  # keep a alive, let b expire
        assert client.refresh("a", 1).known
        time.sleep(0.1)
    assert [n.name for n in client.list_nodes()] == ["a"]
    assert not client.refresh("b", 1).known
    wait_until(lambda: client.list_nodes() == [], 3.0, "a expires without refreshes")


def test_restarted_node_replaces_the_old_instance(client: DirectoryClient) -> None:
    client.register(_reg("a", instance=1, port=1))
    client.register(_reg("a", instance=2, port=2))
    (imu,) = client.lookup("imu0")
    assert [(p.instance, p.endpoint) for p in imu.publishers] == [(2, "tcp://127.0.0.1:2")]
    old = client.refresh("a", 1)
    assert old.superseded and not old.known
    assert client.register(_reg("a", instance=1)).superseded  # the old one cannot come back
    assert client.refresh("a", 2).known


def test_bad_registration_refused(client: DirectoryClient) -> None:
    with pytest.raises(DirectoryError, match="topic 'a b'"):
        client.register(_reg("a", topic="a b"))
    with pytest.raises(DirectoryError, match="node name"):
        client.register(_reg("a/b"))


def _next_event(events: DirectoryEvents, timeout_s: float = 2.0) -> DirectoryEvent:
    return events.recv(timeout_s)


def test_events(client: DirectoryClient) -> None:
    events = client.events()
    try:
        # the events SUB joins asynchronously: change a probe registration until one arrives
        deadline = time.monotonic() + 5.0
        n = 0
        while True:
            n += 1
            client.register(_reg("probe", topic=f"t{n}"))
            try:
                events.recv(0.05)
                break
            except ReceiveTimeout:
                assert time.monotonic() < deadline, "no event at all"
        while True:  # drain what the probe caused
            try:
                events.recv(0.05)
            except ReceiveTimeout:
                break
        client.register(_reg("a"))
        ev = _next_event(events)
        assert (ev.kind, ev.node, list(ev.topics)) == (DIRECTORY_EVENT_KIND_NODE_UP, "a", ["imu0"])
        client.register(_reg("a", topic="imu1"))
        ev = _next_event(events)
        assert ev.kind == DIRECTORY_EVENT_KIND_NODE_CHANGED
        assert sorted(ev.topics) == ["imu0", "imu1"]
        client.unregister("a", 1)
        ev = _next_event(events)
        assert (ev.kind, ev.reason) == (DIRECTORY_EVENT_KIND_NODE_DOWN, "unregistered")
        ev = _next_event(events)  # the probe was not refreshed
        assert (ev.kind, ev.node, ev.reason) == (DIRECTORY_EVENT_KIND_NODE_DOWN, "probe", "expired")
    finally:
        events.close()


def test_new_epoch_after_restart_and_nothing_kept(server: DirectoryServer) -> None:
    endpoint = server.endpoint
    c = _client(endpoint)
    try:
        c.register(_reg("a"))
        first = c.ping().epoch
        server.stop()
        with pytest.raises(DirectoryError, match="no reply to ping"):
            c.ping()
        again = DirectoryServer(endpoint, ttl_s=0.6, transport=FAST).start()
        try:
            info = c.ping()  # the same client: DEALER reconnects by itself
            assert info.epoch != first and info.epoch == again.epoch
            assert c.list_nodes() == []
        finally:
            again.stop()
    finally:
        c.close()


def test_client_without_directory_times_out() -> None:
    c = _client("tcp://127.0.0.1:1", timeout_s=0.1, retries=2)
    try:
        t0 = time.monotonic()
        with pytest.raises(DirectoryError, match=r"no reply to list_nodes within 0.1 s \(3"):
            c.list_nodes()
        assert 0.29 <= time.monotonic() - t0 < 2.0
    finally:
        c.close()


def test_server_bind_failure_is_a_transport_error(server: DirectoryServer) -> None:
    from vind.errors import TransportError

    with pytest.raises(TransportError, match="cannot bind"):
        DirectoryServer(server.endpoint, transport=FAST).start()
