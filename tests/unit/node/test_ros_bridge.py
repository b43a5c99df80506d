"""The ROS bridges' configuration: what it accepts, and every problem with file:line:col; the
conversion of a live message (the bag reader's table, ROS's conventions)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vind.errors import ConfigError, InteropError
from vind.interop.rosbag import recording_from_rows
from vind.node.ros_bridge import Ros2Options, ToRos, ToVind, load_bridge_config

GOOD = """\
version: 1
ros1:
  master_uri: http://localhost:11411
to_vind:
  - ros_topic: /imu/data
    type: sensor_msgs/Imu
    streams: {gyro: imu/gyro, accel: imu/accel}
  - ros_topic: /odom
    type: nav_msgs/msg/Odometry
    qos: default
    streams: {twist: wheel}
to_ros:
  - estimate: ekf
    ros_topic: /vind/odometry
    tf: true
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "bridge.yaml"
    p.write_text(text, encoding="utf-8")
    return p


def test_a_good_configuration(tmp_path: Path) -> None:
    cfg = load_bridge_config(_write(tmp_path, GOOD))
    assert cfg.ros1.master_uri == "http://localhost:11411"
    assert cfg.ros1.python == "/usr/bin/python3"
    assert cfg.ros2 == Ros2Options(0)
    assert cfg.to_vind == (
        ToVind("/imu/data", "sensor_msgs/msg/Imu", {"gyro": "imu/gyro", "accel": "imu/accel"}),
        ToVind("/odom", "nav_msgs/msg/Odometry", {"twist": "wheel"}, 100, "default"),
    )
    assert cfg.to_ros == (ToRos("ekf", "/vind/odometry", True, "default"),)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "type: sensor_msgs/Imu",
            "type: sensor_msgs/NavSatFix",
            r"bridge.yaml:6:11: to_vind\[0\].type: expected a type the bridge converts "
            r"\(geometry_msgs/msg/AccelWithCovarianceStamped, .*\), got 'sensor_msgs/NavSatFix'",
        ),
        (
            "{gyro: imu/gyro, accel: imu/accel}",
            "{gyro: imu/gyro, twist: imu/accel}",
            r"bridge.yaml:7:31: to_vind\[0\].streams.twist: unknown key 'twist'; expected one "
            r"of gyro, accel, orientation",
        ),
        (
            "streams: {twist: wheel}",
            "streams: {twist: imu/gyro}",
            r"bridge.yaml:11:22: to_vind\[1\].streams.twist: expected each Vind topic once, got "
            r"'imu/gyro' again",
        ),
        (
            "    tf: true",
            "    tf: 2",
            r"bridge.yaml:15:9: to_ros\[0\].tf: expected true or false, got 2",
        ),
        (
            "    qos: default",
            "    qos: fast",
            r"bridge.yaml:10:10: to_vind\[1\].qos: expected sensor_data or default, got 'fast'",
        ),
        (
            "  - estimate: ekf",
            "  - estimate: 'e k f'",
            r"bridge.yaml:13:15: to_ros\[0\].estimate: expected a Vind topic name",
        ),
        (
            "version: 1",
            "version: 1\nros2: {domain_id: 300}",
            r"bridge.yaml:2:19: ros2.domain_id: expected an integer 0-232, got 300",
        ),
        (
            "  master_uri: http://localhost:11411",
            "  master: http://localhost:11411",
            r"bridge.yaml:3:3: ros1.master: unknown key 'master'; expected one of master_uri, "
            r"python, node_name, ready_timeout_s",
        ),
    ],
)
def test_problems_name_their_place(tmp_path: Path, old: str, new: str, message: str) -> None:
    assert old in GOOD
    with pytest.raises(ConfigError, match=message):
        load_bridge_config(_write(tmp_path, GOOD.replace(old, new, 1)))


def test_all_problems_at_once_and_bad_yaml(tmp_path: Path) -> None:
    text = GOOD.replace("tf: true", "tf: 2").replace("type: sensor_msgs/Imu", "type: x/Y")
    with pytest.raises(ConfigError, match="2 problems in the bridge configuration") as err:
        load_bridge_config(_write(tmp_path, text))
    assert len(err.value.problems) == 2
    with pytest.raises(ConfigError, match=r"bridge.yaml:\d+:\d+: invalid YAML"):
        load_bridge_config(_write(tmp_path, "version: 1\nto_ros: [\n"))
    with pytest.raises(ConfigError, match="expected at least one entry in to_vind or to_ros"):
        load_bridge_config(_write(tmp_path, "version: 1\n"))
    with pytest.raises(ConfigError, match="cannot read"):
        load_bridge_config(tmp_path / "missing.yaml")


def test_a_live_imu_message_converts_as_a_bag_message() -> None:
    q = [0.0, 0.0, np.sin(0.2), np.cos(0.2)]  # x, y, z, w
    body = [
        *q,
        *np.diag([0.01, 0.02, 0.03]).reshape(-1),
        0.1, 0.2, 0.3,
        *np.diag([1e-4, 2e-4, 3e-4]).reshape(-1),
        0.5, -0.5, 9.81,
        -1.0, *([0.0] * 8),  # accel "not given"
    ]  # fmt: skip
    rec = recording_from_rows("/imu", "sensor_msgs/Imu", [123], [body], "imu_link")
    gyro, ori = rec.streams["/imu#gyro"], rec.streams["/imu#orientation"]
    assert gyro.values[0].tolist() == [0.0, 0.0, 0.0, 0.1, 0.2, 0.3]
    assert gyro.mask[0] == 0b111000 and gyro.covariance[0, 5, 5] == 3e-4
    assert ori.values[0, 3:].tolist() == [q[3], q[0], q[1], q[2]]  # w, x, y, z
    assert "/imu#accel" not in rec.streams  # ROS's −1: not given, so no accel stream
    assert gyro.frame_id == "imu_link" and gyro.stamps_ns[0] == 123
    with pytest.raises(InteropError, match="expected bodies of 37 values, got 3"):
        recording_from_rows("/imu", "sensor_msgs/Imu", [1], [[1.0, 2.0, 3.0]], "f")
    with pytest.raises(InteropError, match="type std_msgs/String is not converted"):
        recording_from_rows("/s", "std_msgs/String", [1], [[1.0]], "f")
