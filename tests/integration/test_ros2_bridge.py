"""``vind bridge ros2`` against a DDS participant written here from ROS 2's wire conventions
(topics ``rt/<name>``, types ``<pkg>::msg::dds_::<Type>_``, final structs, CDR), not through
Vind's code; the payload bytes are checked against rosbags' ROS 2 CDR serializer both ways.
No rclpy node is run (there is none for this Debian); skipped without Cyclone DDS."""

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

cyclonedds = pytest.importorskip(
    "cyclonedds", reason="Eclipse Cyclone DDS (pip install 'vind[ros2]') is not installed"
)

import cyclonedds.idl.annotations as annotate  # noqa: E402
import cyclonedds.idl.types as t  # noqa: E402
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from vind.msg import Estimate, EstimateData, MessageKind, sensor_message  # noqa: E402
from vind.node import InprocSystem  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TS = get_typestore(Stores.ROS2_HUMBLE)
R = TS.types


# --- ROS 2's types as its IDL generator declares them (the test's own, not Vind's) -------------


@dataclass
@annotate.final
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32
    nanosec: t.uint32


@dataclass
@annotate.final
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
@annotate.final
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: t.float64
    y: t.float64
    z: t.float64


@dataclass
@annotate.final
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: t.float64
    y: t.float64
    z: t.float64


@dataclass
@annotate.final
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: t.float64
    y: t.float64
    z: t.float64
    w: t.float64


@dataclass
@annotate.final
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclass
@annotate.final
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose
    covariance: t.array[t.float64, 36]


@dataclass
@annotate.final
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3


@dataclass
@annotate.final
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist
    covariance: t.array[t.float64, 36]


@dataclass
@annotate.final
class Imu(IdlStruct, typename="sensor_msgs::msg::dds_::Imu_"):
    header: Header
    orientation: Quaternion
    orientation_covariance: t.array[t.float64, 9]
    angular_velocity: Vector3
    angular_velocity_covariance: t.array[t.float64, 9]
    linear_acceleration: Vector3
    linear_acceleration_covariance: t.array[t.float64, 9]


@dataclass
@annotate.final
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance


@dataclass
@annotate.final
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3
    rotation: Quaternion


@dataclass
@annotate.final
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
@annotate.final
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: t.sequence[TransformStamped]


# --- the same messages built with rosbags, for the bytes ----------------------------------------


def _r_header(stamp_ns: int, frame: str) -> Any:
    return R["std_msgs/msg/Header"](
        stamp=R["builtin_interfaces/msg/Time"](
            sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000
        ),
        frame_id=frame,
    )


def _r_vec(v: Any) -> Any:
    return R["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _r_quat(q: Any) -> Any:
    return R["geometry_msgs/msg/Quaternion"](
        x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])
    )


BRIDGE = """\
version: 1
ros2: {domain_id: %(domain)d}
to_vind:
  - ros_topic: /imu/data
    type: sensor_msgs/msg/Imu
    streams: {gyro: imu/gyro, accel: imu/accel, orientation: imu/orientation}
  - ros_topic: /odom
    type: nav_msgs/msg/Odometry
    qos: default
    streams: {pose: wheel/pose, twist: wheel/twist}
to_ros:
  - estimate: ekf
    ros_topic: /vind/odometry
    tf: true
"""

N_IMU = 30
N_ODOM = 10
T0 = 1_766_000_000_000_000_000


def _imu(rng: np.random.Generator, i: int) -> tuple[Imu, Any]:
    stamp = T0 + i * 10_000_000 + int(rng.integers(0, 1000))
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    ocov, gcov, acov = (np.diag(rng.uniform(1e-4, 1e-2, 3)).reshape(-1) for _ in range(3))
    if i % 4 == 3:
        ocov = np.array([-1.0] + [0.0] * 8)  # no orientation, ROS's convention
    w, a = rng.normal(size=3), rng.normal(size=3)
    sec, nsec = stamp // 1_000_000_000, stamp % 1_000_000_000
    dds = Imu(
        Header(Time(sec, nsec), "imu_link"),
        Quaternion(*q.tolist()),
        ocov.tolist(),
        Vector3(*w.tolist()),
        gcov.tolist(),
        Vector3(*a.tolist()),
        acov.tolist(),
    )
    ros = R["sensor_msgs/msg/Imu"](
        header=_r_header(stamp, "imu_link"),
        orientation=_r_quat(q),
        orientation_covariance=ocov,
        angular_velocity=_r_vec(w),
        angular_velocity_covariance=gcov,
        linear_acceleration=_r_vec(a),
        linear_acceleration_covariance=acov,
    )
    return dds, ros


def _odom(rng: np.random.Generator, i: int) -> tuple[Odometry, Any]:
    stamp = T0 + i * 50_000_000 + 17
    p, v = rng.normal(size=3), rng.normal(size=6)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    pc, tc = (np.diag(rng.uniform(1e-4, 1e-2, 6)).reshape(-1) for _ in range(2))
    sec, nsec = stamp // 1_000_000_000, stamp % 1_000_000_000
    dds = Odometry(
        Header(Time(sec, nsec), "odom"),
        "base_link",
        PoseWithCovariance(Pose(Point(*p.tolist()), Quaternion(*q.tolist())), pc.tolist()),
        TwistWithCovariance(Twist(Vector3(*v[:3].tolist()), Vector3(*v[3:].tolist())), tc.tolist()),
    )
    ros = R["nav_msgs/msg/Odometry"](
        header=_r_header(stamp, "odom"),
        child_frame_id="base_link",
        pose=R["geometry_msgs/msg/PoseWithCovariance"](
            pose=R["geometry_msgs/msg/Pose"](
                position=R["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
                orientation=_r_quat(q),
            ),
            covariance=pc,
        ),
        twist=R["geometry_msgs/msg/TwistWithCovariance"](
            twist=R["geometry_msgs/msg/Twist"](linear=_r_vec(v[:3]), angular=_r_vec(v[3:])),
            covariance=tc,
        ),
    )
    return dds, ros


def _estimate(i: int) -> EstimateData:
    stamp = T0 + 2_000_000_000 + i * 50_000_000
    yaw = 0.05 * i
    pose = sensor_message(
        MessageKind.POSE3D,
        stamp,
        [0.1 * i, -0.2, 0.3, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)],
        np.diag([0.01 + 0.001 * i] * 6),
        frame_id="odom",
    )
    twist = sensor_message(
        MessageKind.TWIST3D, stamp, [1.0, 0.0, 0.0, 0.0, 0.0, 0.05], np.diag([0.02] * 6)
    )
    return EstimateData.build(
        stamp, ("x",), [0.1 * i], ("x",), [[0.01]], frame_id="odom",
        child_frame_id="base_link", filter="ekf", pose=pose, twist=twist, seq=i,
    )  # fmt: skip


def _odometry_of(est: EstimateData) -> Any:
    """nav_msgs/Odometry of an estimate, by ROS's conventions (x, y, z, w quaternion order)."""
    assert est.pose is not None and est.twist is not None
    v = est.pose.values
    return R["nav_msgs/msg/Odometry"](
        header=_r_header(est.stamp_ns, "odom"),
        child_frame_id="base_link",
        pose=R["geometry_msgs/msg/PoseWithCovariance"](
            pose=R["geometry_msgs/msg/Pose"](
                position=R["geometry_msgs/msg/Point"](x=v[0], y=v[1], z=v[2]),
                orientation=_r_quat([v[4], v[5], v[6], v[3]]),
            ),
            covariance=est.pose.covariance.reshape(-1),
        ),
        twist=R["geometry_msgs/msg/TwistWithCovariance"](
            twist=R["geometry_msgs/msg/Twist"](
                linear=_r_vec(est.twist.values[:3]), angular=_r_vec(est.twist.values[3:])
            ),
            covariance=est.twist.covariance.reshape(-1),
        ),
    )


def _until(predicate: Any, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} not within {timeout_s} s")
        time.sleep(0.02)


@pytest.mark.integration
@pytest.mark.slow
def test_ros2_dds_both_ways_byte_exact(tmp_path: Path) -> None:
    domain = 1 + os.getpid() % 200  # not ROS 2's default domain 0, one per test process
    cfg = tmp_path / "bridge.yaml"
    cfg.write_text(BRIDGE % {"domain": domain}, encoding="utf-8")
    rng = np.random.default_rng(7)
    imus = [_imu(rng, i) for i in range(N_IMU)]
    odoms = [_odom(rng, i) for i in range(N_ODOM)]
    # the test's participant speaks ROS 2: its samples are the bytes rosbags' serializer makes
    for dds, ros in [*imus, *odoms]:
        assert dds.serialize() == bytes(TS.serialize_cdr(ros, ros.__msgtype__))
    default = Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(10),
    )
    dp = DomainParticipant(domain)
    imu_w = DataWriter(dp, Topic(dp, "rt/imu/data", Imu), qos=default)
    odom_w = DataWriter(dp, Topic(dp, "rt/odom", Odometry), qos=default)
    odom_r = DataReader(dp, Topic(dp, "rt/vind/odometry", Odometry), qos=default)
    tf_r = DataReader(dp, Topic(dp, "rt/tf", TFMessage), qos=default)
    got: dict[str, list[Any]] = {
        k: [] for k in ("imu/gyro", "imu/accel", "imu/orientation", "wheel/pose", "wheel/twist")
    }
    with InprocSystem(kind="tcp", status_period_s=0) as system:
        node = system.node("ros2-test")
        est_pub = node.publisher("ekf", Estimate)
        for topic, sink in got.items():
            kind = {"gyro": MessageKind.TWIST3D, "accel": MessageKind.ACCEL3D}.get(
                topic.split("/")[1],
                MessageKind.POSE3D
                if topic.endswith(("pose", "orientation"))
                else MessageKind.TWIST3D,
            )
            node.subscribe(topic, sink.append, kind)
        system.start()
        bridge = subprocess.Popen(
            [sys.executable, "-m", "vind", "bridge", "ros2", str(cfg), "--directory",
             system.directory.endpoint, "--duration-s", "120"],
            env=dict(os.environ, PYTHONPATH=str(ROOT / "src")),
            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            # the bridge's readers and writers, matched over DDS, and its Vind topics
            _until(
                lambda: (
                    len(imu_w.get_matched_subscriptions()) > 0
                    and len(odom_w.get_matched_subscriptions()) > 0
                    and len(odom_r.get_matched_publications()) > 0
                    and len(tf_r.get_matched_publications()) > 0
                    and est_pub.subscriber_count() > 0
                ),
                60,
                "the bridge's DDS endpoints and Vind subscription",
            )
            time.sleep(1.0)  # the bridge's Vind publishers find the test's subscriptions
            for dds, _ in imus:
                imu_w.write(dds)
                time.sleep(0.005)
            for dds, _ in odoms:
                odom_w.write(dds)
            estimates = [_estimate(i) for i in range(5)]
            for est in estimates:
                est_pub.publish(est)
                time.sleep(0.01)
            n_ori = sum(1 for i in range(N_IMU) if i % 4 != 3)
            _until(
                lambda: len(got["imu/gyro"]) == N_IMU and len(got["wheel/twist"]) == N_ODOM
                and len(got["imu/orientation"]) == n_ori,
                30,
                "the messages on Vind's topics",
            )  # fmt: skip
            samples: list[Any] = []
            tfs: list[Any] = []
            deadline = time.monotonic() + 30
            while (len(samples) < 5 or len(tfs) < 5) and time.monotonic() < deadline:
                samples += odom_r.take(N=10)
                tfs += tf_r.take(N=10)
                time.sleep(0.02)
        finally:
            bridge.send_signal(signal.SIGTERM)
            out, err = bridge.communicate(timeout=30)
    assert bridge.returncode == 0, err
    # DDS -> Vind: every message, each value to the bit, ROS's conventions applied
    for k, (dds, ros) in enumerate(imus):
        g = got["imu/gyro"][k]
        stamp = dds.header.stamp.sec * 1_000_000_000 + dds.header.stamp.nanosec
        assert g.stamp_ns == stamp and g.frame_id == "imu_link"
        w = ros.angular_velocity
        assert g.values[3:].tolist() == [w.x, w.y, w.z]
        assert g.covariance[3:, 3:].reshape(-1).tolist() == ros.angular_velocity_covariance.tolist()
        a = got["imu/accel"][k]
        la = ros.linear_acceleration
        assert a.values[:3].tolist() == [la.x, la.y, la.z]
    oris = got["imu/orientation"]
    for o, (_, ros) in zip(oris, [m for i, m in enumerate(imus) if i % 4 != 3], strict=True):
        q = ros.orientation
        assert o.values[3:].tolist() == pytest.approx([q.w, q.x, q.y, q.z], abs=1e-15)
    for k, (_, ros) in enumerate(odoms):
        p, tw = got["wheel/pose"][k], got["wheel/twist"][k]
        pos = ros.pose.pose.position
        assert p.values[:3].tolist() == [pos.x, pos.y, pos.z]
        assert p.frame_id == "odom" and tw.frame_id == "base_link"
        v = ros.twist.twist
        assert tw.values.tolist() == [v.linear.x, v.linear.y, v.linear.z, v.angular.x,
                                      v.angular.y, v.angular.z]  # fmt: skip
        assert tw.covariance.reshape(-1).tolist() == ros.twist.covariance.tolist()
    # Vind -> DDS: the odometry and tf samples are the bytes rosbags makes of the estimates
    assert len(samples) == 5 and len(tfs) == 5, (len(samples), len(tfs), out)
    for sample, est in zip(samples, estimates, strict=True):
        assert sample.serialize() == bytes(
            TS.serialize_cdr(_odometry_of(est), "nav_msgs/msg/Odometry")
        )
    for tf, est in zip(tfs, estimates, strict=True):
        (tr,) = tf.transforms
        assert (tr.header.frame_id, tr.child_frame_id) == ("odom", "base_link")
        assert tr.header.stamp.sec * 1_000_000_000 + tr.header.stamp.nanosec == est.stamp_ns
        assert est.pose is not None
        assert tr.transform.translation.x == est.pose.values[0]
