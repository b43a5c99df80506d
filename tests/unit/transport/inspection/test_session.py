"""A tool session against a live in-process system over tcp: topics, taps, health."""

from __future__ import annotations

import itertools
import math
import socket
import time
from collections.abc import Iterator

import pytest

from tests.support.procs import LiveSystem
from vind.errors import DirectoryError
from vind.transport import STATUS_TOPIC
from vind.transport.inspection import (
    RateMonitor,
    Received,
    ToolSession,
    default_directory,
    message_to_dict,
)
from vind.v1 import sensor_pb2

# --- a session against a live system ----------------------------------------------------------


@pytest.fixture(scope="module")
def live() -> Iterator[LiveSystem]:
    with LiveSystem(rate_hz=200.0, gap_every=10) as system:
        yield system


@pytest.fixture
def session(live: LiveSystem) -> Iterator[ToolSession]:
    with ToolSession(live.endpoint, timeout_s=2.0) as s:
        yield s


def test_session_lists_topics_and_describes_one(session: ToolSession) -> None:
    assert not session.secure
    topics = {t.topic: t for t in session.topics()}
    assert {"pose", "gappy", "imu0", STATUS_TOPIC} <= topics.keys()
    assert topics["pose"].message_type == "vind.v1.Pose2D"
    assert [p.node for p in topics["pose"].publishers] == ["cam"]
    assert topics["pose"].subscribers == ("ekf",)
    assert topics["imu0"].publishers == () and topics["imu0"].message_type == ""
    info = session.topic_info("pose")
    (pub,) = info.publishers
    assert pub.endpoint.startswith("tcp://127.0.0.1:") and pub.host and pub.pid > 0
    assert "x" in [f.path for f in info.fields] and info.subscribers == ("ekf",)
    assert info.as_dict()["publishers"][0]["endpoint"] == pub.endpoint
    with pytest.raises(DirectoryError, match="topic 'nope': unknown to the directory"):
        session.topic_info("nope")


def test_tap_receives_and_decodes_through_the_schema(session: ToolSession) -> None:
    got: list[Received] = []
    with session.tap("pose") as tap:
        assert tap.refresh() == 1 and tap.publishers == ["cam"]
        deadline = time.monotonic() + 5
        while len(got) < 20 and time.monotonic() < deadline:
            got.extend(tap.poll(0.2))
        assert tap.subscriber.stats.bytes == sum(r.size_bytes for r in got)
    assert len(got) >= 20
    r = got[-1]
    msg = session.decode(r.message)
    assert type(msg) is not sensor_pb2.Pose2D  # built from the schema, not the generated class
    d = message_to_dict(msg)
    assert d["x"] == 1.0 and d["header"]["frame_id"] == "odom"
    assert d["header"]["seq"] == r.message.seq
    assert abs(d["header"]["stamp_ns"] - time.time_ns()) < 5e9
    assert all(b.received_ns >= a.received_ns for a, b in itertools.pairwise(got))


def test_tap_measures_rate_and_the_known_loss(session: ToolSession, live: LiveSystem) -> None:
    mon = RateMonitor(window=1000)
    with session.tap("gappy") as tap:
        deadline = time.monotonic() + 10
        while mon.received < 300 and time.monotonic() < deadline:
            for r in tap.poll(0.2):
                mon.add_raw(r.received_ns, r.message)
        rep = mon.report()
        assert rep is not None
        # one seq skipped per 10 messages sent
        assert rep.lost == pytest.approx(rep.received / 10, abs=2)
        assert tap.subscriber.stats.lost == rep.lost
    assert 100 < rep.rate_hz < 300  # 200 Hz on a loaded machine
    assert rep.max_s < 0.5


def test_nodes_report_health_from_their_status(session: ToolSession) -> None:
    nodes = {n.name: n for n in session.nodes(status_wait_s=3.0)}
    assert set(nodes) == {"cam", "ekf"}
    cam, ekf = nodes["cam"], nodes["ekf"]
    assert cam.health in ("OK", "DEGRADED") and ekf.health in ("OK", "DEGRADED")
    assert cam.publishes == ("pose", "gappy") and ekf.subscribes == ("imu0", "pose")
    assert STATUS_TOPIC not in cam.publishes
    assert cam.pid > 0 and cam.host and not math.isnan(cam.uptime_s)
    assert any(s[0] == "pose" and s[1] == "out" for s in cam.streams)
    assert cam.as_dict()["health"] == cam.health
    with_status = {n.name: n for n in session.nodes(status_wait_s=0, include_status_topic=True)}
    assert STATUS_TOPIC in with_status["cam"].publishes
    assert with_status["cam"].health == "?"  # not listened for


def test_unreachable_directory_says_no_answer_within_the_timeout() -> None:
    with socket.socket() as s:  # a port where nothing listens
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    endpoint = f"tcp://127.0.0.1:{port}"
    t0 = time.monotonic()
    with ToolSession(endpoint, timeout_s=0.4) as session:
        with pytest.raises(DirectoryError) as err:
            session.ping()
        assert str(err.value) == f"directory {endpoint}: no answer within 0.4 s"
        with pytest.raises(DirectoryError, match="no answer within 0.4 s"):
            session.topics()
    assert time.monotonic() - t0 < 3.0


def test_default_directory_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("VIND_DIRECTORY", raising=False)
    assert default_directory() == "tcp://127.0.0.1:5550"
    monkeypatch.setenv("VIND_DIRECTORY", "tcp://10.0.0.9:6000")
    assert default_directory() == "tcp://10.0.0.9:6000"
    with pytest.raises(ValueError, match="timeout_s"):
        ToolSession("tcp://127.0.0.1:1", timeout_s=0)


def test_tap_keeps_its_connections_when_the_directory_stops() -> None:
    with (
        LiveSystem(rate_hz=200.0) as live,
        ToolSession(live.endpoint, timeout_s=0.4) as s,
        s.tap("pose", refresh_s=0.2) as tap,
    ):
        got: list[Received] = []
        deadline = time.monotonic() + 5
        while not got and time.monotonic() < deadline:
            got.extend(tap.poll(0.1))
        assert got and tap.directory_error == ""
        live.system.directory.stop()  # data does not go through it
        got.clear()
        t0 = time.monotonic()
        while time.monotonic() - t0 < 1.5:
            got.extend(tap.poll(0.1))
        assert "no answer within 0.4 s" in tap.directory_error
        assert len(got) > 100 and tap.publishers == ["cam"]
