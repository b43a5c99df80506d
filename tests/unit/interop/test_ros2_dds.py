"""Vind's ROS 2 DDS structs are ROS 2's wire format: for every type, rosbags' ROS 2 CDR bytes
deserialise into them and serialise back to the same bytes, and flatten as the bag reader's
generic path flattens rosbags' own messages."""

from typing import Any

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="Eclipse Cyclone DDS (pip install 'vind[ros2]') missing")

from rosbags.typesys import Stores, get_typestore

from vind.interop.ros2_dds import (
    DDS_TYPES,
    dds_topic,
    odometry_sample,
    rows_from_samples,
    tf_sample,
)
from vind.interop.ros_export import OdometryFields
from vind.interop.rosbag import ROS_CONVERSIONS, _flatten

TS = get_typestore(Stores.ROS2_HUMBLE)


def _random(rng: np.random.Generator, typename: str) -> object:
    """A rosbags message of ``typename`` with random values in every field."""
    cls = TS.types[typename]
    fields: Any = TS.fielddefs[typename][1]
    kwargs: dict[str, Any] = {}
    for name, (kind, arg) in fields:
        if kind == 1:  # base type
            base = arg[0]
            kwargs[name] = (
                "frame_" + str(rng.integers(100)) if base == "string"
                else int(rng.integers(0, 2**31)) if base in ("int32", "uint32")
                else int(rng.integers(-1, 3)) if base == "int8"
                else int(rng.integers(0, 8)) if base in ("uint8", "uint16")
                else float(rng.normal())
            )  # fmt: skip
        elif kind == 2:  # a message
            kwargs[name] = _random(rng, arg)
        elif kind == 3:  # fixed array of float64
            kwargs[name] = rng.normal(size=arg[1])
        else:  # a sequence (TFMessage.transforms)
            kwargs[name] = [_random(rng, arg[0][1]) for _ in range(2)]
    return cls(**kwargs)


@pytest.mark.parametrize("typename", sorted(DDS_TYPES))
def test_bytes_both_ways(typename: str) -> None:
    rng = np.random.default_rng(3)
    for _ in range(5):
        msg = _random(rng, typename)
        raw = bytes(TS.serialize_cdr(msg, typename))
        sample = DDS_TYPES[typename].deserialize(raw)
        assert sample.serialize() == raw
        if typename in ROS_CONVERSIONS:
            (row,) = rows_from_samples(typename, [sample])
            assert row == _flatten(ROS_CONVERSIONS[typename], msg)


def test_odometry_and_tf_samples() -> None:
    o = OdometryFields(
        1_500_000_000_250, "odom", "base_link", (1.0, 2.0, 3.0), (0.0, 0.0, 0.6, 0.8),
        tuple(np.arange(36.0)), (0.1, 0.2, 0.3, 0.4, 0.5, 0.6), tuple(-np.arange(36.0)),
    )  # fmt: skip
    odom: Any = TS.deserialize_cdr(odometry_sample(o).serialize(), "nav_msgs/msg/Odometry")
    assert (odom.header.stamp.sec, odom.header.stamp.nanosec) == (1500, 250)
    assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
    q = odom.pose.pose.orientation
    assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.6, 0.8)
    assert odom.pose.covariance.tolist() == list(np.arange(36.0))
    assert odom.twist.twist.angular.z == 0.6
    tf: Any = TS.deserialize_cdr(tf_sample(o).serialize(), "tf2_msgs/msg/TFMessage")
    (t,) = tf.transforms
    assert t.child_frame_id == "base_link" and t.transform.translation.z == 3.0
    assert dds_topic("/imu/data") == "rt/imu/data" and dds_topic("tf") == "rt/tf"
