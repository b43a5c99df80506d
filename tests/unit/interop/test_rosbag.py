"""ROS bag reading: synthetic ROS 1 bags with known content, written with rosbags."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_typestore

from vind.errors import InteropError
from vind.interop import open_recording
from vind.interop.rosbag import ROS_CONVERSIONS, SUPPORTED_TYPES, read_bag
from vind.msg import MessageKind

TS = get_typestore(Stores.ROS1_NOETIC)
T = TS.types


def _header(stamp_ns: int, frame: str) -> Any:
    return T["std_msgs/msg/Header"](
        seq=0,
        stamp=T["builtin_interfaces/msg/Time"](
            sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000
        ),
        frame_id=frame,
    )


def _vec(x: float, y: float, z: float) -> Any:
    return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def _quat(x: float, y: float, z: float, w: float) -> Any:
    return T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)


def _imu(stamp_ns: int, i: int, orientation_given: bool = True) -> Any:
    ocov = np.diag([0.01, 0.02, 0.03]).reshape(-1)
    if not orientation_given:
        ocov = np.array([-1.0] + [0.0] * 8)
    return T["sensor_msgs/msg/Imu"](
        header=_header(stamp_ns, "imu_link"),
        orientation=_quat(0.0, 0.0, np.sin(0.1 * i / 2), np.cos(0.1 * i / 2)),
        orientation_covariance=ocov,
        angular_velocity=_vec(0.1, 0.2, 0.3 + i),
        angular_velocity_covariance=np.diag([1e-4, 2e-4, 3e-4]).reshape(-1),
        linear_acceleration=_vec(0.5, -0.5, 9.81),
        linear_acceleration_covariance=np.diag([1e-2, 2e-2, 3e-2]).reshape(-1),
    )


def _odom(stamp_ns: int, i: int) -> Any:
    cov = np.diag(np.arange(1.0, 7.0)).reshape(-1)
    return T["nav_msgs/msg/Odometry"](
        header=_header(stamp_ns, "odom"),
        child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=float(i), y=2.0, z=0.0),
                orientation=_quat(0.0, 0.0, 0.0, 1.0),
            ),
            covariance=cov,
        ),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=_vec(1.0, 0.0, 0.0), angular=_vec(0, 0, 0.5)),
            covariance=cov * 0.1,
        ),
    )


def _fix(stamp_ns: int) -> Any:
    return T["sensor_msgs/msg/NavSatFix"](
        header=_header(stamp_ns, "gps"),
        status=T["sensor_msgs/msg/NavSatStatus"](status=1, service=1),
        latitude=42.0,
        longitude=-71.0,
        altitude=10.0,
        position_covariance=np.diag([4.0, 4.0, 9.0]).reshape(-1),
        position_covariance_type=2,
    )


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    path = tmp_path / "test.bag"
    with Writer(path) as w:
        c_imu = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=TS)
        c_odom = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=TS)
        c_fix = w.add_connection("/fix", "sensor_msgs/msg/NavSatFix", typestore=TS)
        for i in range(20):
            t = 1_000_000_000 + i * 10_000_000
            w.write(c_imu, t + 5, TS.serialize_ros1(_imu(t, i), "sensor_msgs/msg/Imu"))
            if i % 2 == 0:
                w.write(c_odom, t, TS.serialize_ros1(_odom(t, i), "nav_msgs/msg/Odometry"))
            if i % 10 == 0:
                w.write(c_fix, t, TS.serialize_ros1(_fix(t), "sensor_msgs/msg/NavSatFix"))
    return path


def test_imu_becomes_gyro_accel_orientation_streams(bag: Path) -> None:
    rec = open_recording(bag)
    gyro = rec.stream("/imu#gyro")
    accel = rec.stream("/imu#accel")
    orient = rec.stream("/imu#orientation")
    assert gyro.kind is MessageKind.TWIST3D and len(gyro) == 20
    assert gyro.stamps_ns[3] == 1_030_000_000  # header stamp, not the receive time
    assert rec.receive_stamps_ns["/imu"][3] == 1_030_000_005
    assert gyro.values[3].tolist() == [0, 0, 0, 0.1, 0.2, 3.3]
    assert int(gyro.mask[0]) == 0b111000
    assert np.allclose(np.diag(gyro.covariance[0])[3:], [1e-4, 2e-4, 3e-4])
    assert accel.values[0].tolist() == [0.5, -0.5, 9.81, 0, 0, 0]
    assert int(accel.mask[0]) == 0b000111
    # quaternion converted to (w, x, y, z)
    assert np.allclose(orient.values[2, 3:], [np.cos(0.1), 0, 0, np.sin(0.1)])
    assert int(orient.mask[0]) == 0b111000
    assert gyro.frame_id == "imu_link"


def test_odometry_becomes_pose_and_twist(bag: Path) -> None:
    rec = read_bag(bag)
    pose = rec.stream("/odom#pose")
    twist = rec.stream("/odom#twist")
    assert len(pose) == 10
    assert pose.values[1].tolist() == [2.0, 2.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    assert np.allclose(np.diag(pose.covariance[0]), np.arange(1.0, 7.0))
    assert pose.frame_id == "odom" and twist.frame_id == "base_link"
    assert twist.values[0].tolist() == [1.0, 0, 0, 0, 0, 0.5]


def test_navsatfix_becomes_gnss(bag: Path) -> None:
    rec = read_bag(bag)
    fix = rec.gnss["/fix"]
    assert len(fix) == 2
    assert fix.lat_lon_alt[0].tolist() == [42.0, -71.0, 10.0]
    assert np.allclose(np.diag(fix.covariance_enu[0]), [4, 4, 9])
    assert fix.status.tolist() == [1, 1]


def test_orientation_not_provided_gives_no_stream(tmp_path: Path) -> None:
    path = tmp_path / "noorient.bag"
    with Writer(path) as w:
        c = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=TS)
        for i in range(3):
            w.write(
                c, i, TS.serialize_ros1(_imu(i, i, orientation_given=False), "sensor_msgs/msg/Imu")
            )
    rec = read_bag(path)
    assert "/imu#orientation" not in rec.streams
    assert "/imu#gyro" in rec.streams


def test_topic_selection_and_unknown_topic(bag: Path) -> None:
    rec = read_bag(bag, topics=["/odom"])
    assert sorted(rec.streams) == ["/odom#pose", "/odom#twist"]
    with pytest.raises(InteropError, match=r"no topic /nope; it has /fix, /imu, /odom"):
        read_bag(bag, topics=["/nope"])


def test_not_a_bag(tmp_path: Path) -> None:
    junk = tmp_path / "x.bag"
    junk.write_bytes(b"hello")
    with pytest.raises(InteropError, match="not a recording Vind can read"):
        open_recording(junk)
    with pytest.raises(InteropError, match="no such file"):
        open_recording(tmp_path / "missing.bag")


def test_truncated_bag_is_an_interop_error(bag: Path, tmp_path: Path) -> None:
    data = bag.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InteropError, match="cut.bag"):
        read_bag(cut)


def _rosbags_messages(path: Path) -> dict[str, tuple[list[int], list[bytes]]]:
    """Every message as rosbags' own reader yields it, per topic."""
    from rosbags.rosbag1 import Reader

    out: dict[str, tuple[list[int], list[bytes]]] = {}
    with Reader(path) as r:
        for conn, t_ns, raw in r.messages():
            entry = out.setdefault(conn.topic, ([], []))
            entry[0].append(t_ns)
            entry[1].append(bytes(raw))
    return out


@pytest.mark.parametrize("compression", ["none", "bz2", "lz4"])
def test_chunk_reader_equals_rosbags(tmp_path: Path, compression: str) -> None:
    from vind.interop.rosbag import _ros1_messages

    path = tmp_path / f"{compression}.bag"
    w = Writer(path)
    if compression != "none":
        w.set_compression(getattr(Writer.CompressionFormat, compression.upper()))
    w.chunk_threshold = 4096  # many chunks
    with w:
        c_imu = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=TS)
        c_odom = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=TS)
        for i in range(300):
            t = 1_000_000_000 + i * 10_000_000
            w.write(c_imu, t + 5, TS.serialize_ros1(_imu(t, i), "sensor_msgs/msg/Imu"))
            if i % 3 == 0:
                w.write(c_odom, t, TS.serialize_ros1(_odom(t, i), "nav_msgs/msg/Odometry"))
    types, raws, recv = _ros1_messages(path, None)
    assert types == {"/imu": "sensor_msgs/msg/Imu", "/odom": "nav_msgs/msg/Odometry"}
    reference = _rosbags_messages(path)
    assert set(raws) == set(reference)
    for topic, (stamps, payloads) in reference.items():
        assert recv[topic] == stamps
        assert raws[topic] == payloads


def test_chunk_reader_equals_rosbags_on_recorded_bags(shared_data: Path) -> None:
    from vind.interop.rosbag import _ros1_messages

    bags = sorted((shared_data / "robot_localization").glob("*.bag"))
    assert bags
    for path in bags:
        _, raws, recv = _ros1_messages(path, None)
        for topic, (stamps, payloads) in _rosbags_messages(path).items():
            if topic in raws:  # the supported topics
                assert recv[topic] == stamps, (path.name, topic)
                assert raws[topic] == payloads, (path.name, topic)


def test_corrupt_chunk_is_an_interop_error(tmp_path: Path) -> None:
    path = tmp_path / "z.bag"
    w = Writer(path)
    w.set_compression(Writer.CompressionFormat.BZ2)
    with w:
        c_imu = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=TS)
        for i in range(50):
            t = 1_000_000_000 + i * 10_000_000
            w.write(c_imu, t, TS.serialize_ros1(_imu(t, i), "sensor_msgs/msg/Imu"))
    data = bytearray(path.read_bytes())
    mid = data.index(b"BZh") + 200  # inside the compressed chunk
    data[mid : mid + 16] = bytes(16)
    bad = tmp_path / "bad.bag"
    bad.write_bytes(bytes(data))
    with pytest.raises(InteropError, match=r"bad\.bag: cannot read bag"):
        read_bag(bad)


# --- the conversion table ---------------------------------------------------------------------


def _every_type(ts: Any, stamp_ns: int, i: int) -> dict[str, Any]:
    """One message of every type of ROS_CONVERSIONS, in typestore ``ts`` (ROS 1 or ROS 2)."""
    t = ts.types
    header_fields: dict[str, Any] = {
        "stamp": t["builtin_interfaces/msg/Time"](
            sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000
        ),
        "frame_id": "f",
    }
    if "seq" in t["std_msgs/msg/Header"].__dataclass_fields__:
        header_fields["seq"] = i
    header = t["std_msgs/msg/Header"](**header_fields)
    vec = t["geometry_msgs/msg/Vector3"]
    half_yaw = 0.05 * i
    pose = t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=1.0 + i, y=-2.0, z=0.5),
        orientation=t["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=np.sin(half_yaw), w=np.cos(half_yaw)
        ),
    )
    cov6 = (np.diag(np.arange(1.0, 7.0)) + 0.01 * i).reshape(-1)
    cov6[0] = -1.0 if i == 3 else cov6[0]  # one message says "not provided"
    twist = t["geometry_msgs/msg/Twist"](
        linear=vec(x=1.0, y=0.1 * i, z=0.0), angular=vec(x=0, y=0, z=0.5)
    )
    accel = t["geometry_msgs/msg/Accel"](
        linear=vec(x=0.2, y=0.0, z=9.8), angular=vec(x=0, y=0, z=0.1 * i)
    )
    pose_cov = t["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov6)
    twist_cov = t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov6)
    accel_cov = t["geometry_msgs/msg/AccelWithCovariance"](accel=accel, covariance=cov6)
    g = "geometry_msgs/msg/"
    return {
        "nav_msgs/msg/Odometry": t["nav_msgs/msg/Odometry"](
            header=header, child_frame_id="base", pose=pose_cov, twist=twist_cov
        ),
        g + "PoseWithCovarianceStamped": t[g + "PoseWithCovarianceStamped"](
            header=header, pose=pose_cov
        ),
        g + "TwistWithCovarianceStamped": t[g + "TwistWithCovarianceStamped"](
            header=header, twist=twist_cov
        ),
        g + "AccelWithCovarianceStamped": t[g + "AccelWithCovarianceStamped"](
            header=header, accel=accel_cov
        ),
        g + "PoseStamped": t[g + "PoseStamped"](header=header, pose=pose),
        "sensor_msgs/msg/NavSatFix": t["sensor_msgs/msg/NavSatFix"](
            header=header,
            status=t["sensor_msgs/msg/NavSatStatus"](status=i % 3 - 1, service=1),
            latitude=42.0 + 1e-6 * i,
            longitude=-71.0,
            altitude=10.0,
            position_covariance=np.diag([4.0, 4.0, 9.0]).reshape(-1),
            position_covariance_type=2,
        ),
        "sensor_msgs/msg/Imu": t["sensor_msgs/msg/Imu"](
            header=header,
            orientation=pose.orientation,
            orientation_covariance=np.diag([0.01, 0.02, 0.03]).reshape(-1),
            angular_velocity=vec(x=0.1, y=0.2, z=0.3 + i),
            angular_velocity_covariance=np.diag([1e-4, 2e-4, 3e-4]).reshape(-1),
            linear_acceleration=vec(x=0.5, y=-0.5, z=9.81),
            linear_acceleration_covariance=np.diag([1e-2, 2e-2, 3e-2]).reshape(-1),
        ),
    }


def _topic(msgtype: str) -> str:
    return "/" + msgtype.rsplit("/", 1)[1].lower()


def _write_every_type(tmp_path: Path) -> tuple[Path, Path]:
    from rosbags.rosbag2 import Writer as Writer2

    ts2 = get_typestore(Stores.ROS2_HUMBLE)
    ros1, ros2 = tmp_path / "all.bag", tmp_path / "all_ros2"
    stamps = [1_000_000_000 + i * 20_000_000 for i in range(6)]
    with Writer(ros1) as w:
        conns = {m: w.add_connection(_topic(m), m, typestore=TS) for m in ROS_CONVERSIONS}
        for i, s in enumerate(stamps):
            for m, msg in _every_type(TS, s, i).items():
                w.write(conns[m], s + 7, TS.serialize_ros1(msg, m))
    with Writer2(ros2, version=8) as w2:
        conns2 = {m: w2.add_connection(_topic(m), m, typestore=ts2) for m in ROS_CONVERSIONS}
        for i, s in enumerate(stamps):
            for m, msg in _every_type(ts2, s, i).items():
                w2.write(conns2[m], s + 7, ts2.serialize_cdr(msg, m))
    return ros1, ros2


def test_every_table_entry_reads_the_same_from_ros1_and_ros2(tmp_path: Path) -> None:
    ros1, ros2 = _write_every_type(tmp_path)
    a, b = open_recording(ros1), open_recording(ros2)
    # what comes out is what the table says
    expected = {
        f"{_topic(m)}#{suffix}"
        for m, conv in ROS_CONVERSIONS.items()
        for suffix, _ in conv.streams
        if suffix
    }
    assert set(a.streams) == expected
    assert set(a.gnss) == {
        _topic(m) for m, c in ROS_CONVERSIONS.items() if any(not s for s, _ in c.streams)
    }
    assert set(b.streams) == set(a.streams) and set(b.gnss) == set(a.gnss)
    for name, x in a.streams.items():
        y = b.streams[name]
        assert x.kind is y.kind and x.frame_id == y.frame_id, name
        for field in ("stamps_ns", "values", "covariance", "mask"):
            np.testing.assert_array_equal(getattr(x, field), getattr(y, field), err_msg=name)
    for name, g in a.gnss.items():
        h = b.gnss[name]
        for field in ("stamps_ns", "lat_lon_alt", "covariance_enu", "status"):
            np.testing.assert_array_equal(getattr(g, field), getattr(h, field), err_msg=name)
    assert a.streams["/odometry#twist"].frame_id == "base"
    # "not provided" (covariance[0] == -1) masks the message out
    assert int(a.streams["/posestamped#pose"].mask[3]) == 0b111111
    assert int(a.streams["/posewithcovariancestamped#pose"].mask[3]) == 0
    assert a.gnss["/navsatfix"].status.tolist() == [-1, 0, 1, -1, 0, 1]


def test_table_body_layout_matches_the_messages() -> None:
    from vind.interop.rosbag import _flatten

    for msgtype, msg in _every_type(TS, 1_000_000_000, 1).items():
        conv = ROS_CONVERSIONS[msgtype]
        assert len(_flatten(conv, msg)[4]) == conv.body_size, msgtype
    assert tuple(ROS_CONVERSIONS) == SUPPORTED_TYPES
