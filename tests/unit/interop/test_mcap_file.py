"""Vind recordings as MCAP files (vind.interop.mcap_file): written and read back bit for bit,
opened by the mcap library's own readers and mcap-protobuf-support's decoder (what Foxglove
and the mcap tools read), read without their summary when cut at any byte, summarised per
publisher, and read as a Recording by the reader registry."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
import pytest

from vind.errors import InteropError
from vind.interop import open_recording, reader_specs
from vind.interop.mcap_file import (
    RecordingFile,
    RecordingWriter,
    header_fields,
    is_vind_mcap,
    read_mcap,
    recording_info,
    stream_name,
)
from vind.msg import (
    EstimateData,
    MessageKind,
    SensorMessage,
    encode,
    encode_estimate,
    message_class,
    schema_of,
    sensor_message,
)

pytest.importorskip("mcap", reason="the 'record' extra (mcap) is not installed")

T0 = 1_700_000_000_000_000_000


def _schema(name: str) -> bytes:
    return schema_of(message_class(name))


def _gyro(i: int) -> SensorMessage:
    return sensor_message(
        MessageKind.TWIST3D,
        T0 + i * 5_000_000,
        [0.0, 0.0, 0.0, 0.1 * i, -0.2, 1e-3 * i],
        np.eye(6) * 1e-4,
        frame_id="imu",
        source_id="imu",
    )


def _pose(i: int) -> SensorMessage:
    q = np.array([np.cos(0.01 * i), 0.0, 0.0, np.sin(0.01 * i)])
    return sensor_message(
        MessageKind.POSE3D,
        T0 + i * 10_000_000 + 3,
        [1.0 + i, 2.0, 3.0, *q],
        np.eye(6) * 1e-6,
        frame_id="world",
        source_id="mocap",
    )


def _write_system(path: Path, *, flush_every: int = 0, n: int = 200) -> list[tuple[str, bytes]]:
    """An IMU gyro topic (seq from 2³² - 50: past MCAP's 32-bit field), a pose topic from two
    publishers, one of which skips seqs 30 and 31; returns (topic, payload) as written."""
    written: list[tuple[str, bytes]] = []
    with RecordingWriter(path, chunk_size=4096) as w:
        g = w.channel("imu/gyro", "vind.v1.Twist3D", _schema("vind.v1.Twist3D"), "imu", 7)
        pa = w.channel("mocap", "vind.v1.Pose3D", _schema("vind.v1.Pose3D"), "mocap", 11)
        pb = w.channel("mocap", "vind.v1.Pose3D", _schema("vind.v1.Pose3D"), "mocap2", 12)
        big = (1 << 32) - 50
        for i in range(n):
            payload = encode(_gyro(i), big + i)
            w.write(g, payload, seq=big + i, receive_ns=T0 + i * 5_000_000 + 100)
            written.append(("imu/gyro", payload))
            if i % 2 == 0:
                k = i // 2
                payload = encode(_pose(k), k)
                w.write(pa, payload, seq=k, receive_ns=T0 + i * 5_000_000 + 200)
                written.append(("mocap", payload))
                if k not in (30, 31):
                    payload = encode(_pose(k).shifted(1), k)
                    w.write(pb, payload, seq=k, receive_ns=T0 + i * 5_000_000 + 300)
                    written.append(("mocap", payload))
            if flush_every and i % flush_every == flush_every - 1:
                w.flush()
    return written


def test_written_messages_read_back_bit_for_bit(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    written = _write_system(path)
    f = RecordingFile(path)
    got = list(f.messages())
    assert [(m.topic, m.payload) for m in got] == written
    assert f.complete and not f.truncated
    gyro = [m for m in got if m.topic == "imu/gyro"]
    # the full 64-bit seq comes back from the header (the MCAP field wraps at 2³²)
    assert [m.seq for m in gyro] == [(1 << 32) - 50 + i for i in range(200)]
    assert {(m.publisher, m.instance) for m in got if m.topic == "mocap"} == {
        ("mocap", 11),
        ("mocap2", 12),
    }
    assert gyro[3].stamp_ns == _gyro(3).stamp_ns  # publish_time: the send stamp
    assert gyro[3].receive_ns == T0 + 3 * 5_000_000 + 100  # log_time: the receive time
    assert set(f.schemas) == {"vind.v1.Twist3D", "vind.v1.Pose3D"}
    only = list(RecordingFile(path).messages(["mocap"]))
    assert {m.topic for m in only} == {"mocap"} and len(only) == 198


def test_the_mcap_library_and_protobuf_decoder_read_it_as_it_is(tmp_path: Path) -> None:
    mcap_reader = pytest.importorskip("mcap.reader")
    decoder = pytest.importorskip(
        "mcap_protobuf.decoder", reason="mcap-protobuf-support (the dev extra) is not installed"
    )
    path = tmp_path / "a.mcap"
    _write_system(path)
    with path.open("rb") as fh:
        reader = mcap_reader.make_reader(fh, decoder_factories=[decoder.DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == 200 + 100 + 98
        assert {s.name: s.encoding for s in summary.schemas.values()} == {
            "vind.v1.Twist3D": "protobuf",
            "vind.v1.Pose3D": "protobuf",
        }
        decoded = list(reader.iter_decoded_messages(topics=["imu/gyro"]))
    # decoded from the file's own FileDescriptorSet, with no Vind code: the values are there
    assert len(decoded) == 200
    _, channel, message, proto = decoded[5]
    assert type(proto).__name__ == "Twist3D"
    assert proto.header.stamp_ns == _gyro(5).stamp_ns
    assert proto.angular.x == pytest.approx(0.5)
    assert channel.metadata == {"publisher": "imu", "instance": "7", "type": "vind.v1.Twist3D"}
    assert message.sequence == ((1 << 32) - 45) % (1 << 32)


def test_a_file_cut_anywhere_keeps_every_complete_chunk(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """What a recorder killed mid-write leaves: the file ends at an arbitrary byte. Every
    message of a chunk written completely before the cut is read; reading stops cleanly."""
    full = tmp_path / "full.mcap"
    _write_system(full, flush_every=10)
    data = full.read_bytes()
    messages = list(RecordingFile(full).messages())
    counts = []
    cut = tmp_path / "cut.mcap"
    for end in range(40, len(data), max(1, len(data) // 97)):
        cut.write_bytes(data[:end])
        f = RecordingFile(cut)
        got = list(f.messages())
        # a prefix of the messages, each one intact
        assert got == messages[: len(got)]
        assert not f.complete
        assert f.truncated
        info = recording_info(cut)
        assert info.messages == len(got) and not info.complete
        counts.append(len(got))
    assert counts == sorted(counts) and counts[-1] > 0.9 * len(messages)
    # the recording reader and the probe take it too
    cut.write_bytes(data[: len(data) // 2])
    assert is_vind_mcap(cut)
    with caplog.at_level(logging.WARNING, logger="vind.interop.mcap_file"):
        rec = open_recording(cut)
    assert 0 < len(rec.stream("imu#gyro")) < 200
    # and says that it read a part: replay, convert, export and doctor go on with it
    assert rec.incomplete
    assert f"{cut}: incomplete recording (" in caplog.text
    assert not open_recording(full).incomplete


def test_info_counts_gaps_and_losses_per_publisher(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    _write_system(path)
    info = recording_info(path)
    assert info.complete and info.messages == 398
    by = {(c.topic, c.publisher): c for c in info.channels}
    assert by["mocap", "mocap2"].seq_gaps == 1 and by["mocap", "mocap2"].lost == 2
    assert by["mocap", "mocap"].lost == 0 and by["imu/gyro", "imu"].lost == 0
    assert by["imu/gyro", "imu"].rate_hz == pytest.approx(200.0, rel=1e-6)
    assert by["mocap", "mocap2"].max_interval_s == pytest.approx(0.03, rel=1e-6)
    topics = {t[0]: t for t in info.topics()}
    assert topics["mocap"][2] == 198 and topics["mocap"][4] == 2
    assert info.duration_s == pytest.approx(199 * 0.005 + 200e-9, rel=1e-6)
    d = info.as_dict()
    assert d["channels"][0]["topic"] == "imu/gyro" and d["recorder"] == {}


def test_recorder_metadata_is_kept(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    w = RecordingWriter(path)
    c = w.channel("imu/gyro", "vind.v1.Twist3D", _schema("vind.v1.Twist3D"), "imu", 1)
    w.write(c, encode(_gyro(0), 0), seq=0, receive_ns=T0)
    w.close({"dropped": {"imu/gyro": 3}, "duration_s": 1.5})
    assert recording_info(path).recorder == {"dropped": {"imu/gyro": 3}, "duration_s": 1.5}


def test_read_as_a_recording_named_like_the_replay_driver(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    _write_system(path)
    rec = open_recording(path)
    assert sorted(rec.streams) == ["imu#gyro", "mocap#pose"]
    gyro = rec.stream("imu#gyro")
    expected = [_gyro(i) for i in range(200)]
    assert gyro.kind is MessageKind.TWIST3D and len(gyro) == 200
    np.testing.assert_array_equal(gyro.values, np.stack([m.values for m in expected]))
    np.testing.assert_array_equal(gyro.stamps_ns, [m.stamp_ns for m in expected])
    assert gyro.frame_id == "imu" and gyro.source_id == "imu"
    # both publishers of mocap, merged in stamp order
    pose = rec.stream("mocap#pose")
    assert len(pose) == 198 and np.all(np.diff(pose.stamps_ns) >= 0)
    np.testing.assert_array_equal(rec.receive_stamps_ns["imu#gyro"][:2], [T0 + 100, T0 + 5_000_100])
    assert read_mcap(path, ["mocap"]).streams.keys() == {"mocap#pose"}
    with pytest.raises(InteropError, match="no messages on topic"):
        read_mcap(path, ["nope"])


def test_estimates_are_recorded_but_not_sensor_streams(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    est = EstimateData(
        stamp_ns=T0,
        frame_id="world",
        child_frame_id="base",
        filter="ekf",
        motion_model="cv2d",
        state_names=("x", "y"),
        state=np.array([1.0, 2.0]),
        covariance_names=("x", "y"),
        covariance=np.eye(2),
        seq=4,
    )
    with RecordingWriter(path) as w:
        c = w.channel("ekf", "vind.v1.Estimate", _schema("vind.v1.Estimate"), "ekf", 1)
        w.write(c, encode_estimate(est), seq=4, receive_ns=T0 + 5)
    (m,) = RecordingFile(path).messages()
    assert m.stamp_ns == T0 and m.seq == 4 and m.type_name == "vind.v1.Estimate"
    with pytest.raises(InteropError, match="no Vind sensor messages"):
        open_recording(path)


def test_header_fields_of_payloads() -> None:
    assert header_fields(encode(_gyro(2), 123)) == (_gyro(2).stamp_ns, 123)
    assert header_fields(b"") is None
    assert header_fields(b"\x0a\x80") is None  # a length that runs past the end
    assert header_fields(b"\x10\x05") is None  # field 2 only: no header
    # a header that is not the first field is found the long way
    assert header_fields(b"\x10\x05" + encode(_gyro(2), 9)) == (_gyro(2).stamp_ns, 9)


def test_stream_names() -> None:
    assert stream_name("xsens/gyro", MessageKind.TWIST3D) == "xsens#gyro"
    assert stream_name("xsens/accel", MessageKind.ACCEL3D) == "xsens#accel"
    assert stream_name("odom", MessageKind.TWIST2D) == "odom#twist"
    assert stream_name("gps", MessageKind.POSE3D) == "gps#pose"
    assert stream_name("uwb", MessageKind.RANGE) == "uwb#range"


def test_probe_and_errors(tmp_path: Path) -> None:
    assert "vind-mcap" in [s.name for s in reader_specs()]
    text = tmp_path / "x.mcap"
    text.write_text("hello")
    assert not is_vind_mcap(text)
    with pytest.raises(InteropError, match="not an MCAP file"):
        RecordingFile(text)
    with pytest.raises(InteropError, match="no such file"):
        RecordingFile(tmp_path / "missing.mcap")
    # a ROS 2 bag stored as MCAP is the rosbag readers' business
    path = tmp_path / "a.mcap"
    _write_system(path, n=4)
    data = bytearray(path.read_bytes())
    ros2 = tmp_path / "ros2.mcap"
    shutil.copy(path, ros2)
    at = 8 + 9 + 4  # magic, header opcode + length, profile length
    assert data[at - 4 : at] == b"\0\0\0\0"  # the empty profile Vind writes
    ros2.write_bytes(bytes(data[: at - 4]) + b"\x04\0\0\0ros2" + bytes(data[at:]))
    assert is_vind_mcap(path) and not is_vind_mcap(ros2)
    with pytest.raises(InteropError, match="compression"):
        RecordingWriter(tmp_path / "b.mcap", compression="gzip")
    with pytest.raises(InteropError, match="cannot write"):
        RecordingWriter(tmp_path / "no" / "such" / "b.mcap")


def test_a_folder_or_a_ros_bag_is_named_for_what_it_is(tmp_path: Path) -> None:
    folder = tmp_path / "adir"
    folder.mkdir()
    with pytest.raises(InteropError, match="adir: is a directory; expected a Vind .mcap"):
        RecordingFile(folder)
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n", encoding="utf-8")
    with pytest.raises(
        InteropError, match=r"bag: a ROS 2 bag folder, not a Vind recording; `vind convert"
    ):
        RecordingFile(bag)
    path = tmp_path / "a.mcap"
    _write_system(path, n=4)
    data = path.read_bytes()
    at = 8 + 9 + 4  # magic, header opcode + length, profile length
    ros2 = tmp_path / "ros2.mcap"
    ros2.write_bytes(data[: at - 4] + b"\x04\0\0\0ros2" + data[at:])
    with pytest.raises(InteropError, match=r"a ROS bag \(.mcap\), not a Vind recording; `vind"):
        RecordingFile(ros2)
