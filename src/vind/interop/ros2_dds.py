"""ROS 2's messages on the DDS wire, with Eclipse Cyclone DDS (the ``ros2`` extra), no ROS 2.

ROS 2 (rmw_cyclonedds_cpp and rmw_fastrtps_cpp of Humble, Iron and Jazzy alike) maps a topic
``/name`` to the DDS topic ``rt/name``, a message type ``pkg/msg/Type`` to the DDS type
``pkg::msg::dds_::Type_`` (a final struct), and serialises samples as CDR, little-endian, after
the 4-byte encapsulation header; its QoS profiles are "sensor data" (best effort, volatile,
keep last 5) and "default" (reliable, volatile, keep last 10). The structs below are declared
that way, so a sample's bytes are exactly what rosbags' ROS 2 type store serialises
(``serialize_cdr``), which the tests check both ways. Only the types Vind converts are here.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import cyclonedds.idl.annotations as annotate
import cyclonedds.idl.types as t
from cyclonedds.idl import IdlStruct

from vind.errors import InteropError
from vind.interop.ros_export import OdometryFields
from vind.interop.rosbag import ROS_CONVERSIONS, ros_type_name

__all__ = [
    "DDS_TYPES",
    "QosProfile",
    "Ros2Participant",
    "dds_topic",
    "odometry_sample",
    "rows_from_samples",
    "tf_sample",
]

QosProfile = Literal["sensor_data", "default"]


# --- the types, as ROS 2's IDL generator declares them -------------------------------------------
# no `from __future__ import annotations` in this module: Cyclone DDS reads the field types
# from the annotations at run time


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
class Accel(IdlStruct, typename="geometry_msgs::msg::dds_::Accel_"):
    linear: Vector3
    angular: Vector3


@dataclass
@annotate.final
class AccelWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::AccelWithCovariance_"):
    accel: Accel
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
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header
    pose: Pose


@dataclass
@annotate.final
class PoseWithCovarianceStamped(
    IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovarianceStamped_"
):
    header: Header
    pose: PoseWithCovariance


@dataclass
@annotate.final
class TwistWithCovarianceStamped(
    IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovarianceStamped_"
):
    header: Header
    twist: TwistWithCovariance


@dataclass
@annotate.final
class AccelWithCovarianceStamped(
    IdlStruct, typename="geometry_msgs::msg::dds_::AccelWithCovarianceStamped_"
):
    header: Header
    accel: AccelWithCovariance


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


#: ROS type (``pkg/msg/Type``) -> its DDS struct, for the types the bridge reads or writes.
DDS_TYPES: dict[str, type[IdlStruct]] = {
    "sensor_msgs/msg/Imu": Imu,
    "nav_msgs/msg/Odometry": Odometry,
    "geometry_msgs/msg/PoseStamped": PoseStamped,
    "geometry_msgs/msg/PoseWithCovarianceStamped": PoseWithCovarianceStamped,
    "geometry_msgs/msg/TwistWithCovarianceStamped": TwistWithCovarianceStamped,
    "geometry_msgs/msg/AccelWithCovarianceStamped": AccelWithCovarianceStamped,
    "tf2_msgs/msg/TFMessage": TFMessage,
}


def dds_topic(ros_topic: str) -> str:
    """ROS 2's DDS topic of a ROS topic: ``/imu/data`` -> ``rt/imu/data``."""
    return "rt/" + ros_topic.lstrip("/")


def rows_from_samples(
    ros_type: str, samples: Sequence[Any]
) -> list[tuple[int, str, str, int, list[float]]]:
    """(stamp_ns, frame, child frame, status, body) of each sample, the body flattened in the
    layout of the bag reader's table (:data:`vind.interop.rosbag.ROS_CONVERSIONS`)."""
    from vind.interop.rosbag import _flatten

    conv = ROS_CONVERSIONS[ros_type_name(ros_type)]
    return [_flatten(conv, s) for s in samples]


def _time(stamp_ns: int) -> Time:
    return Time(int(stamp_ns // 1_000_000_000), int(stamp_ns % 1_000_000_000))


def odometry_sample(o: OdometryFields) -> Odometry:
    """A ``nav_msgs/Odometry`` sample of odometry fields."""
    p, q, v = o.position, o.orientation_xyzw, o.twist
    return Odometry(
        Header(_time(o.stamp_ns), o.frame_id),
        o.child_frame_id,
        PoseWithCovariance(
            Pose(Point(p[0], p[1], p[2]), Quaternion(q[0], q[1], q[2], q[3])),
            list(o.pose_covariance),
        ),
        TwistWithCovariance(
            Twist(Vector3(v[0], v[1], v[2]), Vector3(v[3], v[4], v[5])), list(o.twist_covariance)
        ),
    )


def tf_sample(o: OdometryFields) -> TFMessage:
    """The transform frame -> child frame of odometry fields, as ``tf2_msgs/TFMessage``."""
    p, q = o.position, o.orientation_xyzw
    return TFMessage(
        [
            TransformStamped(
                Header(_time(o.stamp_ns), o.frame_id),
                o.child_frame_id,
                Transform(Vector3(p[0], p[1], p[2]), Quaternion(q[0], q[1], q[2], q[3])),
            )
        ]
    )


class Ros2Participant:
    """A DDS participant speaking ROS 2's conventions on one domain.

    Args:
        domain_id: the DDS domain (ROS 2's ``ROS_DOMAIN_ID``, 0–232).

    Raises:
        InteropError: Cyclone DDS is not installed, or the participant cannot be made.
    """

    def __init__(self, domain_id: int = 0) -> None:
        from cyclonedds.core import DDSException
        from cyclonedds.domain import DomainParticipant

        try:
            self.participant = DomainParticipant(domain_id)
        except DDSException as err:
            raise InteropError(f"ros2.domain_id {domain_id}: no DDS participant: {err}") from err
        self._topics: dict[str, Any] = {}

    @staticmethod
    def qos(profile: QosProfile, depth: int | None = None) -> Any:
        """ROS 2's QoS profile: sensor data (best effort, keep last 5) or default (reliable,
        keep last 10); both volatile."""
        from cyclonedds.core import Policy, Qos
        from cyclonedds.util import duration

        if profile == "sensor_data":
            return Qos(
                Policy.Reliability.BestEffort,
                Policy.Durability.Volatile,
                Policy.History.KeepLast(depth or 5),
            )
        return Qos(
            Policy.Reliability.Reliable(duration(milliseconds=100)),
            Policy.Durability.Volatile,
            Policy.History.KeepLast(depth or 10),
        )

    def _topic(self, ros_topic: str, ros_type: str) -> Any:
        from cyclonedds.topic import Topic

        name = dds_topic(ros_topic)
        topic = self._topics.get(name)
        if topic is None:
            cls = DDS_TYPES.get(ros_type_name(ros_type))
            if cls is None:
                raise InteropError(
                    f"topic {ros_topic}: type {ros_type} has no DDS struct here; expected one of "
                    + ", ".join(DDS_TYPES)
                )
            topic = self._topics[name] = Topic(self.participant, name, cls)
        return topic

    def reader(
        self, ros_topic: str, ros_type: str, profile: QosProfile, depth: int | None = None
    ) -> Any:
        from cyclonedds.sub import DataReader

        return DataReader(
            self.participant, self._topic(ros_topic, ros_type), qos=self.qos(profile, depth)
        )

    def writer(
        self, ros_topic: str, ros_type: str, profile: QosProfile, depth: int | None = None
    ) -> Any:
        from cyclonedds.pub import DataWriter

        return DataWriter(
            self.participant, self._topic(ros_topic, ros_type), qos=self.qos(profile, depth)
        )

    def waiter(self, readers: Sequence[Any]) -> Callable[[float], None]:
        """A function that waits up to ``timeout_s`` for data on any of ``readers``."""
        from cyclonedds.core import ReadCondition, SampleState, WaitSet
        from cyclonedds.util import duration

        waitset = WaitSet(self.participant)
        for r in readers:
            waitset.attach(ReadCondition(r, SampleState.Any))

        def wait(timeout_s: float) -> None:
            waitset.wait(duration(seconds=timeout_s))

        return wait
