"""``vind convert``: Vind MCAP <-> ROS 1 bag <-> ROS 2 bags (sqlite3, mcap, a bare .mcap), on
synthetic bags written with rosbags; round trips compared to the bit, the written bags read
back with rosbags' standard type stores and with Debian's ``rosbag info``."""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_typestore

from tests.support.recordings import assert_same
from vind.cli.cmd_convert import TO_CHOICES
from vind.cli.main import main
from vind.errors import InteropError
from vind.interop import open_recording
from vind.interop.mcap_file import RecordingWriter
from vind.interop.ros_export import FORMATS, convert, format_of, odometry_from_estimate
from vind.msg import EstimateData, MessageKind, encode_estimate, schema_of, sensor_message
from vind.v1 import estimate_pb2

TS = get_typestore(Stores.ROS1_NOETIC)
T = TS.types
N = 40
RECEIVE = ("/imu/data", "/odom", "/fix")


def _header(stamp_ns: int, frame: str) -> Any:
    return T["std_msgs/msg/Header"](
        seq=0,
        stamp=T["builtin_interfaces/msg/Time"](
            sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000
        ),
        frame_id=frame,
    )


def _vec(v: Any) -> Any:
    return T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _cov(rng: np.random.Generator, n: int) -> Any:
    a = rng.normal(size=(n, n))
    return (a @ a.T).reshape(-1)


def _imu(rng: np.random.Generator, t: int, i: int) -> Any:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    ocov = _cov(rng, 3)
    gcov = _cov(rng, 3)
    if i % 7 == 3:  # no orientation (ROS's −1), as many IMUs send it
        ocov = np.array([-1.0] + [0.0] * 8)
        q = np.zeros(4)
    if i % 5 == 1:  # an all-zero covariance: "unknown", kept as zeros
        gcov = np.zeros(9)
    return T["sensor_msgs/msg/Imu"](
        header=_header(t, "imu_link"),
        orientation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
        orientation_covariance=ocov,
        angular_velocity=_vec(rng.normal(size=3)),
        angular_velocity_covariance=gcov,
        linear_acceleration=_vec(rng.normal(size=3) + np.array([0, 0, 9.81])),
        linear_acceleration_covariance=_cov(rng, 3),
    )


def _pose_cov(rng: np.random.Generator, q_ok: bool = True) -> Any:
    q = rng.normal(size=4)
    q = q / np.linalg.norm(q) if q_ok else np.zeros(4)
    return T["geometry_msgs/msg/PoseWithCovariance"](
        pose=T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=rng.normal(), y=rng.normal(), z=rng.normal()),
            orientation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
        ),
        covariance=_cov(rng, 6),
    )


def _twist_cov(rng: np.random.Generator, given: bool = True) -> Any:
    cov = _cov(rng, 6) if given else np.array([-1.0] + [0.0] * 35)
    return T["geometry_msgs/msg/TwistWithCovariance"](
        twist=T["geometry_msgs/msg/Twist"](
            linear=_vec(rng.normal(size=3)), angular=_vec(rng.normal(size=3))
        ),
        covariance=cov,
    )


def write_bag(path: Path, seed: int = 1) -> Path:
    """A ROS 1 bag of every type Vind converts, with the ROS conventions' corner cases."""
    rng = np.random.default_rng(seed)
    t0 = 1_700_000_000_123_456_789
    with Writer(path) as w:
        imu = w.add_connection("/imu/data", "sensor_msgs/msg/Imu", typestore=TS)
        odom = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=TS)
        fix = w.add_connection("/fix", "sensor_msgs/msg/NavSatFix", typestore=TS)
        pose = w.add_connection(
            "/vicon", "geometry_msgs/msg/PoseWithCovarianceStamped", typestore=TS
        )
        tw = w.add_connection("/vel", "geometry_msgs/msg/TwistWithCovarianceStamped", typestore=TS)
        ac = w.add_connection("/acc", "geometry_msgs/msg/AccelWithCovarianceStamped", typestore=TS)
        for i in range(N):
            t = t0 + i * 10_000_000 + int(rng.integers(0, 1000))
            recv = t + 26_000_000
            w.write(imu, recv, TS.serialize_ros1(_imu(rng, t, i), "sensor_msgs/msg/Imu"))
            m = T["nav_msgs/msg/Odometry"](
                header=_header(t, "odom"),
                child_frame_id="base_link",
                pose=_pose_cov(rng, q_ok=i % 4 != 0),
                twist=_twist_cov(rng, given=i % 6 != 2),
            )
            w.write(odom, recv, TS.serialize_ros1(m, "nav_msgs/msg/Odometry"))
            p = T["geometry_msgs/msg/PoseWithCovarianceStamped"](
                header=_header(t, "world"), pose=_pose_cov(rng)
            )
            w.write(pose, recv, TS.serialize_ros1(p, p.__msgtype__))
            v = T["geometry_msgs/msg/TwistWithCovarianceStamped"](
                header=_header(t, "base_link"), twist=_twist_cov(rng)
            )
            w.write(tw, recv, TS.serialize_ros1(v, v.__msgtype__))
            a = T["geometry_msgs/msg/AccelWithCovarianceStamped"](
                header=_header(t, "base_link"),
                accel=T["geometry_msgs/msg/AccelWithCovariance"](
                    accel=T["geometry_msgs/msg/Accel"](
                        linear=_vec(rng.normal(size=3)), angular=_vec(rng.normal(size=3))
                    ),
                    covariance=_cov(rng, 6),
                ),
            )
            w.write(ac, recv, TS.serialize_ros1(a, a.__msgtype__))
            if i % 4 == 0:
                f = T["sensor_msgs/msg/NavSatFix"](
                    header=_header(t, "gps"),
                    status=T["sensor_msgs/msg/NavSatStatus"](status=i % 3 - 1, service=1),
                    latitude=42.0 + rng.normal() * 1e-5,
                    longitude=-71.0 + rng.normal() * 1e-5,
                    altitude=10.0 + rng.normal(),
                    position_covariance=_cov(rng, 3),
                    position_covariance_type=3,
                )
                w.write(fix, recv, TS.serialize_ros1(f, f.__msgtype__))
    return path


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_bag(tmp_path_factory.mktemp("bags") / "in.bag")


def test_the_synthetic_bag_holds_the_corner_cases(bag: Path) -> None:
    rec = open_recording(bag)
    assert sorted(rec.streams) == [
        "/acc#accel",
        "/imu/data#accel",
        "/imu/data#gyro",
        "/imu/data#orientation",
        "/odom#pose",
        "/odom#twist",
        "/vel#twist",
        "/vicon#pose",
    ]
    assert set(rec.streams["/imu/data#orientation"].mask.tolist()) == {0, 0b111000}
    assert set(rec.streams["/odom#pose"].mask.tolist()) == {0b000111, 0b111111}
    assert set(rec.streams["/odom#twist"].mask.tolist()) == {0, 0b111111}
    gyro_cov = rec.streams["/imu/data#gyro"].covariance
    assert np.all(gyro_cov[1] == 0) and np.any(gyro_cov[0] != 0)


@pytest.mark.parametrize("fmt", ["vind", "ros1", "ros2", "ros2-mcap"])
def test_round_trip_through_each_format_is_exact(bag: Path, tmp_path: Path, fmt: str) -> None:
    out = tmp_path / {"vind": "a.mcap", "ros1": "a.bag"}.get(fmt, "a")
    report = convert(bag, out, to=fmt)
    assert report.format == fmt and not report.left_out
    assert_same(open_recording(bag), open_recording(out), receive=RECEIVE)


def test_chain_ros1_vind_ros2_vind_ros1(bag: Path, tmp_path: Path) -> None:
    chain = [bag, tmp_path / "a.mcap", tmp_path / "b", tmp_path / "c.mcap", tmp_path / "d.bag"]
    for src, dst in itertools.pairwise(chain):
        convert(src, dst)
    first = open_recording(bag)
    for p in chain[1:]:
        assert_same(first, open_recording(p), receive=RECEIVE)


def test_a_bare_ros2_mcap_file_is_read(bag: Path, tmp_path: Path) -> None:
    convert(bag, tmp_path / "folder", to="ros2-mcap")
    bare = tmp_path / "bare.mcap"
    shutil.copy(next((tmp_path / "folder").glob("*.mcap")), bare)
    rec = open_recording(bare)
    assert_same(open_recording(bag), rec)
    # ... and as a ROS 2 bag, not as a Vind recording: converting it to Vind works
    convert(bare, tmp_path / "v.mcap")
    assert_same(rec, open_recording(tmp_path / "v.mcap"))


def test_written_bags_open_with_the_standard_type_stores(bag: Path, tmp_path: Path) -> None:
    convert(bag, tmp_path / "o.bag")
    convert(bag, tmp_path / "o2")
    counts = {"/imu/data": N, "/odom": N, "/fix": N // 4, "/vicon": N, "/vel": N, "/acc": N}
    for path, store in (
        (tmp_path / "o.bag", Stores.ROS1_NOETIC),
        (tmp_path / "o2", Stores.ROS2_HUMBLE),
    ):
        seen: dict[str, int] = {}
        with AnyReader([path], default_typestore=get_typestore(store)) as reader:
            for conn, _, raw in reader.messages():
                msg: Any = reader.deserialize(raw, conn.msgtype)
                seen[conn.topic] = seen.get(conn.topic, 0) + 1
                assert msg.header.stamp.sec > 1_600_000_000
        assert seen == counts, path


def test_rosbag_info_reads_a_written_bag(bag: Path, tmp_path: Path) -> None:
    rosbag = shutil.which("rosbag")
    if rosbag is None:
        pytest.skip("Debian's rosbag (package python3-rosbag, make deps-system) is not installed")
    out = tmp_path / "info.bag"
    convert(bag, out)
    env = dict(os.environ, ROS_HOME=str(tmp_path / "ros"))
    done = subprocess.run(
        [rosbag, "info", str(out)], check=False, capture_output=True, text=True, timeout=60, env=env
    )
    assert done.returncode == 0, done.stderr
    text = done.stdout
    assert "version:      2.0" in text
    assert f"messages:     {5 * N + N // 4}" in text
    for line in ("/imu/data ", "sensor_msgs/Imu", "nav_msgs/Odometry", "sensor_msgs/NavSatFix"):
        assert line in text
    rows = [line.removeprefix("topics:").split() for line in text.splitlines() if " msgs " in line]
    assert {w[0]: int(w[1]) for w in rows} == {
        "/imu/data": N,
        "/odom": N,
        "/fix": N // 4,
        "/vicon": N,
        "/vel": N,
        "/acc": N,
    }


def _estimate(i: int) -> EstimateData:
    yaw = 0.1 * i
    pose = sensor_message(
        MessageKind.POSE3D,
        1_000_000_000 + i * 50_000_000,
        [float(i), 2.0, 0.5, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)],
        np.diag([0.01 * (i + 1)] * 6),
        frame_id="odom",
    )
    twist = sensor_message(
        MessageKind.TWIST3D,
        pose.stamp_ns,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.1],
        np.diag([0.02] * 6),
        frame_id="base_link",
    )
    return EstimateData.build(
        pose.stamp_ns,
        ("x",),
        [float(i)],
        ("x",),
        [[0.01]],
        frame_id="odom",
        child_frame_id="base_link",
        filter="ekf",
        pose=pose,
        twist=twist,
        seq=i,
    )


def test_estimates_with_sensor_streams(bag: Path, tmp_path: Path) -> None:
    from vind.msg import encode, proto_class

    rec = open_recording(bag)
    path = tmp_path / "live.mcap"
    with RecordingWriter(path) as w:
        b = rec.streams["/vel#twist"]
        sid = w.channel("vel", b.kind.full_name, schema_of(proto_class(b.kind)), "drv", 1)
        for i in range(len(b)):
            w.write(sid, encode(b.message(i)), seq=i, receive_ns=int(b.stamps_ns[i]))
        cid = w.channel("ekf", "vind.v1.Estimate", schema_of(estimate_pb2.Estimate), "f", 2)
        for i in range(10):
            est = _estimate(i)
            w.write(cid, encode_estimate(est), seq=i, receive_ns=est.stamp_ns + 1000)
    out = tmp_path / "est2"
    report = convert(path, out)
    assert report.topics["/ekf"] == ("nav_msgs/msg/Odometry", 10)
    assert report.topics["/tf"] == ("tf2_msgs/msg/TFMessage", 10)
    odoms: list[Any] = []
    tfs: list[Any] = []
    with AnyReader([out], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        for conn, _, raw in reader.messages():
            m = reader.deserialize(raw, conn.msgtype)
            (odoms if conn.topic == "/ekf" else tfs if conn.topic == "/tf" else []).append(m)
    assert len(odoms) == 10 and len(tfs) == 10
    for i, (o, tf) in enumerate(zip(odoms, tfs, strict=True)):
        want = odometry_from_estimate(_estimate(i))
        assert want is not None
        assert o.header.frame_id == "odom" and o.child_frame_id == "base_link"
        assert o.pose.pose.position.x == float(i)
        q = o.pose.pose.orientation
        assert (q.x, q.y, q.z, q.w) == want.orientation_xyzw
        assert np.array_equal(o.pose.covariance, np.diag([0.01 * (i + 1)] * 6).reshape(-1))
        assert o.twist.twist.angular.z == 0.1
        (t,) = tf.transforms
        assert (t.header.frame_id, t.child_frame_id) == ("odom", "base_link")
        assert t.transform.translation.x == float(i) and t.transform.rotation.w == q.w
    # the sensor stream came along: the twist batch equals the bag's
    back = open_recording(out)
    x, y = rec.streams["/vel#twist"], back.streams["vel#twist"]
    assert np.array_equal(x.values, y.values) and np.array_equal(x.covariance, y.covariance)


def test_format_from_the_name_and_to() -> None:
    assert format_of(Path("a.mcap")) == "vind"
    assert format_of(Path("a.bag")) == "ros1"
    assert format_of(Path("out")) == "ros2"
    assert format_of(Path("a.bag"), "ros2-mcap") == "ros2-mcap"
    assert set(TO_CHOICES) == set(FORMATS)
    with pytest.raises(InteropError, match="--to: expected one of vind, ros1, ros2, ros2-mcap"):
        format_of(Path("a"), "ros3")


def test_a_format_its_name_contradicts_is_written_with_a_warning(
    bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "x.mcap"
    assert main(["convert", str(bag), str(out), "--to", "ros1", "--quiet"]) == 0
    assert "x.mcap: writing a ROS 1 bag" in capsys.readouterr().err
    # a ROS 2 bag with mcap storage may well be called .mcap: no warning
    assert main(["convert", str(bag), str(tmp_path / "y.mcap"), "--to", "ros2-mcap", "-q"]) == 0
    assert capsys.readouterr().err == ""


def test_an_existing_output_is_refused(bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "x.bag"
    out.write_bytes(b"keep")
    with pytest.raises(InteropError, match="exists; remove it or name another output"):
        convert(bag, out)
    assert out.read_bytes() == b"keep"


def test_cli(bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cli"
    assert main(["convert", str(bag), str(out), "--to", "ros2-mcap"]) == 0
    text = capsys.readouterr().out
    assert text.startswith(f"wrote {out}: a ROS 2 bag folder, mcap storage, {5 * N + N // 4} ")
    rows = [line.split() for line in text.splitlines()[2:]]
    assert ["/imu/data", "sensor_msgs/msg/Imu", str(N)] in rows
    assert ["/fix", "sensor_msgs/msg/NavSatFix", str(N // 4)] in rows
    assert main(["convert", str(bag), str(out)]) == 1
    assert "exists" in capsys.readouterr().err
    assert main(["convert", str(tmp_path / "nothing.bag"), str(tmp_path / "o.mcap")]) == 1
    assert "no such file or folder" in capsys.readouterr().err


def test_ranges_go_into_a_vind_recording_and_come_back(tmp_path: Path) -> None:
    from vind.interop import Recording
    from vind.interop.recording import RangeBatch
    from vind.interop.ros_export import write_recording

    # four beacons, two surveyed in 3D, one in the plane, one unknown; one variance not given
    ranges = RangeBatch.build(
        np.arange(1, 9, dtype=np.int64) * 100_000_000,
        np.array([1.0, 2.0, 3.0, 4.0, 1.5, 2.5, 3.5, 4.5]),
        np.array([1e-4, 1e-4, np.nan, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4]),
        np.array([1, 2, 3, 4, 1, 2, 3, 4]),
        {1: (0.0, 0.0, 2.0), 2: (5.0, 0.0, 2.5), 3: (5.0, 4.0)},
        frame_id="radio",
    )
    rec = Recording("synthetic", ranges={"uwb": ranges})
    out = tmp_path / "ranges.mcap"
    report = write_recording(rec, out, "vind")
    assert report.topics["uwb"] == ("vind.v1.Range", 8) and not report.left_out
    back = open_recording(out).ranges["uwb"]
    for field in ("stamps_ns", "range_m", "variance_m2", "beacon_id"):
        np.testing.assert_array_equal(getattr(back, field), getattr(ranges, field))
    # a beacon surveyed in the plane comes back in the plane; an unsurveyed one stays unknown
    assert back.beacons == {1: (0.0, 0.0, 2.0), 2: (5.0, 0.0, 2.5), 3: (5.0, 4.0)}
    assert back.frame_id == "radio"
