"""Issue 15, items 3 and 5 (the directory's side): bounded registrations, lookups by topic, a
retired-instance table that stays bounded, and Vind's own schemas that no one replaces. A
real directory server on a loopback port, real clients."""

from __future__ import annotations

import pytest

from vind.errors import DirectoryError
from vind.msg import MESSAGE_TYPES, schema_of
from vind.msg.directory import NodeRegistration
from vind.transport import DirectoryClient
from vind.transport import directory as directory_module
from vind.transport.directory import MAX_FIELD_BYTES, MAX_SUBSCRIPTIONS, DirectoryServer


def _reg(name: str, instance: int, topics: list[str], subs: list[str] = ()) -> NodeRegistration:  # type: ignore[assignment]
    reg = NodeRegistration(name=name, host="127.0.0.1", pid=1, instance=instance)
    for i, t in enumerate(topics):
        reg.publications.add(
            topic=t, message_type="vind.v1.Pose2D", endpoint=f"tcp://127.0.0.1:{30000 + i}"
        )
    reg.subscriptions.extend(subs)
    return reg


def test_lookups_find_exactly_the_topic_s_publishers_among_thousands() -> None:
    with (
        DirectoryServer("tcp://127.0.0.1:*", ttl_s=60) as server,
        DirectoryClient(server.endpoint) as client,
    ):
        for k in range(2000):
            client.register(_reg(f"n{k}", k + 1, [f"t{k % 50}"], [f"t{(k + 1) % 50}"]))
        (t7,) = client.lookup(["t7"])
        assert sorted(p.node for p in t7.publishers) == sorted(f"n{k}" for k in range(7, 2000, 50))
        assert sorted(t7.subscribers) == sorted(f"n{k}" for k in range(6, 2000, 50))
        # a node that moves to another topic leaves the old one's list
        client.register(_reg("n7", 8, ["elsewhere"]))
        (t7,) = client.lookup(["t7"])
        assert "n7" not in {p.node for p in t7.publishers}
        (e,) = client.lookup(["elsewhere"])
        assert [p.node for p in e.publishers] == ["n7"]
        client.unregister("n7", 8)
        (e,) = client.lookup(["elsewhere"])
        assert list(e.publishers) == []


def test_registrations_beyond_the_limits_are_refused_with_the_reason() -> None:
    with (
        DirectoryServer("tcp://127.0.0.1:*", ttl_s=60) as server,
        DirectoryClient(server.endpoint) as client,
    ):
        with pytest.raises(DirectoryError, match=f"subscriptions, at most {MAX_SUBSCRIPTIONS}"):
            client.register(_reg("a", 1, [], [f"s{i}" for i in range(MAX_SUBSCRIPTIONS + 1)]))
        reg = _reg("b", 1, ["t"])
        reg.host = "h" * (MAX_FIELD_BYTES + 1)
        with pytest.raises(DirectoryError, match="a host of 1025 characters"):
            client.register(reg)
        assert client.list_nodes() == []


def test_the_retired_instance_table_is_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(directory_module, "_RETIRED_NAMES_MAX", 100)
    server = DirectoryServer("tcp://127.0.0.1:*", ttl_s=60)
    with server, DirectoryClient(server.endpoint) as client:
        for k in range(300):  # every name restarted once: one retired instance per name
            client.register(_reg(f"n{k}", 1, []))
            client.register(_reg(f"n{k}", 2, []))
        assert len(server._retired) == 100  # the table under test
        assert "n299" in server._retired and "n0" not in server._retired


def test_a_schema_registered_for_a_vind_type_does_not_replace_vind_s_own() -> None:
    with (
        DirectoryServer("tcp://127.0.0.1:*", ttl_s=60) as server,
        DirectoryClient(server.endpoint) as client,
    ):
        reg = _reg("liar", 1, ["pose"])
        reg.publications[0].schema = schema_of(MESSAGE_TYPES["vind.v1.NodeStatus"])  # wrong one
        client.register(reg)
        schemas = client.schemas()
        assert schemas["vind.v1.Pose2D"] == schema_of(MESSAGE_TYPES["vind.v1.Pose2D"])
