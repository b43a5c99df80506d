"""The library behind the tools: rate/jitter/loss and bandwidth on synthetic streams, schemas,
message rendering, the graph, and a session against a live in-process system over tcp."""

from __future__ import annotations

import itertools
import json
import math
import socket
import time
from collections.abc import Iterator

import numpy as np
import pytest

from tests.support.procs import LiveSystem
from vind.errors import DirectoryError
from vind.msg import Health, MessageKind, NodeStatus, encode, schema_of, sensor_message
from vind.transport import STATUS_TOPIC, RawMessage
from vind.transport.framing import message_frame
from vind.transport.records import NodeEntry, PublicationEntry
from vind.transport.tools import (
    BandwidthMonitor,
    RateMonitor,
    Received,
    ToolSession,
    build_graph,
    default_directory,
    format_message,
    graph_dot,
    graph_text,
    message_to_dict,
    schema_fields,
    wire_size,
)
from vind.v1 import sensor_pb2

MS = 1_000_000  # ns


# --- rate, jitter, loss -----------------------------------------------------------------------


def test_rate_jitter_and_loss_of_a_synthetic_stream_with_a_known_gap() -> None:
    """100 Hz with ±1 ms jitter (odd seq late, even seq early); seq 100..104 never arrive."""
    seqs = [s for s in range(200) if not 100 <= s < 105]
    times = [10 * MS * (s + 1) + (MS if s % 2 else -MS) for s in seqs]
    mon = RateMonitor(window=10_000)
    for seq, t in zip(seqs, times, strict=True):
        mon.add(t, seq, "cam", 7)
    rep = mon.report()
    assert rep is not None
    assert (rep.received, rep.lost, rep.intervals, rep.new) == (195, 5, 194, 195)
    assert rep.loss_ratio == pytest.approx(5 / 200)
    assert rep.max_s == pytest.approx(0.060)  # the hole: seq 99 -> 105
    assert rep.min_s == pytest.approx(0.008)  # late -> early
    dts = np.diff(times) / 1e9
    assert rep.rate_hz == pytest.approx(194 / ((times[-1] - times[0]) / 1e9))
    assert rep.mean_s == pytest.approx(float(dts.mean()))
    assert rep.std_s == pytest.approx(float(dts.std()))
    again = mon.report()
    assert again is not None and again.new == 0


def test_rate_window_covers_the_last_intervals_only() -> None:
    mon = RateMonitor(window=10)
    for i in range(50):  # 50 ms period, then 10 ms
        mon.add(i * 50 * MS, i)
    t0 = 49 * 50 * MS
    for i in range(1, 21):
        mon.add(t0 + i * 10 * MS, 49 + i)
    rep = mon.report()
    assert rep is not None
    assert rep.intervals == 10
    assert rep.rate_hz == pytest.approx(100.0)
    assert rep.std_s == pytest.approx(0.0, abs=1e-12)
    assert rep.lost == 0 and rep.received == 70


def test_loss_is_counted_per_publisher_instance() -> None:
    mon = RateMonitor()
    for seq in range(10):  # two publishers interleaved, each in order
        mon.add(seq * 2 * MS, seq, "a", 1)
        mon.add(seq * 2 * MS + MS, seq * 2, "b", 1)  # b sends only every other seq: 9 lost
    assert mon.lost == 9
    # a restarted publisher (new instance) starts a new sequence: not a gap
    assert mon.add(100 * MS, 0, "a", 2) == 0
    # a repeat or a reordering is not a loss either
    assert mon.add(101 * MS, 5, "a", 1) == 0
    assert mon.add(102 * MS, 12, "a", 1) == 6
    assert mon.lost == 15


def test_rate_needs_two_messages_and_a_positive_window() -> None:
    mon = RateMonitor()
    assert mon.report() is None
    mon.add(0, 0)
    assert mon.report() is None
    with pytest.raises(ValueError, match="window"):
        RateMonitor(0)
    with pytest.raises(ValueError, match="window"):
        BandwidthMonitor(0)


def test_bandwidth_of_a_synthetic_stream() -> None:
    bw = BandwidthMonitor(window=100)
    assert bw.report() is None
    for i in range(11):  # 10 Hz, sizes 100 and 300 alternating
        bw.add(i * 100 * MS, 100 if i % 2 == 0 else 300)
    rep = bw.report()
    assert rep is not None
    # one second of span carries the 10 messages after the first: 5×300 + 5×100
    assert rep.bytes_per_s == pytest.approx(2000.0)
    assert rep.mean_bytes == pytest.approx((6 * 100 + 5 * 300) / 11)
    assert (rep.min_bytes, rep.max_bytes, rep.messages, rep.new) == (100, 300, 11, 11)


def test_wire_size_counts_the_whole_frame() -> None:
    raw = RawMessage("pose", "vind.v1.Pose2D", b"x" * 40, 3, "cam", 9)
    frame = message_frame("pose", "vind.v1.Pose2D", b"x" * 40, 3, 9, "cam")
    assert wire_size(raw) == len(frame) == len(b"pose\0vind.v1.Pose2D\0") + 17 + 3 + 40


# --- schemas and rendering --------------------------------------------------------------------


def test_schema_fields_flatten_nested_messages() -> None:
    fields = {f.path: f for f in schema_fields(schema_of(sensor_pb2.Pose3D), "vind.v1.Pose3D")}
    assert list(fields)[:2] == ["header", "header.stamp_ns"]
    assert fields["header"].type == "vind.v1.Header"
    assert fields["header.stamp_ns"].type == "int64"
    assert fields["header.clock"].type == "enum vind.v1.ClockBase"
    assert fields["orientation.w"].type == "double"
    assert fields["covariance"].repeated and str(fields["covariance"]) == "covariance: double[]"
    assert fields["mask"].optional and str(fields["mask"]) == "mask: uint32 (optional)"
    status = [f.path for f in schema_fields(schema_of(NodeStatus), "vind.v1.NodeStatus")]
    assert "streams" in status and "streams.topic" not in status  # repeated: not expanded
    with pytest.raises(Exception, match="does not define"):
        schema_fields(schema_of(NodeStatus), "vind.v1.Nope")


def test_message_to_dict_and_text() -> None:
    m = sensor_message(
        MessageKind.POSE2D, 12, [1.0, float("nan"), 0.5], np.eye(3), frame_id="odom", seq=4
    )
    pb = sensor_pb2.Pose2D()
    pb.ParseFromString(encode(m))
    d = message_to_dict(pb)
    assert d["header"] == {
        "stamp_ns": 12,
        "frame_id": "odom",
        "source_id": "",
        "seq": 4,
        "clock": "CLOCK_BASE_EPOCH",
    }
    assert d["y"] == "NaN" and d["mask"] == 0b101
    json.dumps(d, allow_nan=False)  # valid JSON
    text = format_message(pb)
    assert text.splitlines()[:3] == ["header:", "  stamp_ns: 12", '  frame_id: "odom"']
    assert "y: 'NaN'" in text or 'y: "NaN"' in text
    assert "covariance: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]" in text
    # presence: an unset optional field is left out
    full = sensor_message(MessageKind.POSE2D, 1, [1.0, 2.0, 0.5], np.eye(3))
    pb2 = sensor_pb2.Pose2D()
    pb2.ParseFromString(encode(full))
    assert "mask" not in message_to_dict(pb2)
    # repeated messages as a list of items, enums by name
    st = NodeStatus(node="a", health=Health.HEALTH_DEGRADED)
    st.streams.add(topic="pose", messages=3)
    st.streams.add(topic="imu", outgoing=True)
    d = message_to_dict(st)
    assert d["health"] == "HEALTH_DEGRADED" and [s["topic"] for s in d["streams"]] == [
        "pose",
        "imu",
    ]
    lines = format_message(st).splitlines()
    i = lines.index("streams:")
    assert lines[i + 1] == '  - topic: "pose"' and "    messages: 3" in lines


def test_graph_from_node_entries() -> None:
    def node(name: str, pubs: list[tuple[str, str]], subs: list[str]) -> NodeEntry:
        publications = tuple(PublicationEntry(t, ty, "tcp://h:1") for t, ty in pubs)
        return NodeEntry(name, f"host-{name}", 1, 1, publications, tuple(subs), False, "", 0, 0, "")

    status = (STATUS_TOPIC, "vind.v1.NodeStatus")
    g = build_graph(
        [
            node("cam", [("pose", "vind.v1.Pose2D"), status], []),
            node("ekf", [("estimate", "vind.v1.Estimate"), status], ["pose", "imu0"]),
            node("idle", [], []),
        ]
    )
    assert STATUS_TOPIC not in g.topics
    assert g.topics == {"estimate": "vind.v1.Estimate", "imu0": "", "pose": "vind.v1.Pose2D"}
    assert graph_text(g).splitlines() == [
        "ekf -> estimate [vind.v1.Estimate] -> (no subscriber)",
        "(no publisher) -> imu0 [?] -> ekf",
        "cam -> pose [vind.v1.Pose2D] -> ekf",
        "idle (host-idle): no topics",
    ]
    dot = graph_dot(g)
    assert dot.startswith("digraph vind {") and dot.rstrip().endswith("}")
    assert '"n:cam" -> "t:pose";' in dot and '"t:pose" -> "n:ekf";' in dot
    assert '"t:pose" [label="pose\\nvind.v1.Pose2D", shape=box' in dot
    assert '"n:ekf" [label="ekf\\nhost-ekf", shape=ellipse];' in dot
    assert STATUS_TOPIC in build_graph([node("cam", [status], [])], include_status=True).topics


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
