"""``vind convert`` on robot_localization's real bag 1 (../shared/data, skipped when absent):
ROS 1 bag -> Vind MCAP -> ROS 2 bag (sqlite3) -> Vind keeps every message of the topics Vind
understands (IMU, wheel odometry, GPS fixes), every value to the bit, and the receive times."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.support.recordings import assert_same
from vind.interop import open_recording
from vind.interop.ros_export import convert

BAG1 = "test1_husky_gps_imu_odom.bag"
TOPICS = ("/imu/data", "/husky_velocity_controller/odom", "/fix")


@pytest.mark.slow
def test_bag1_ros1_to_vind_to_ros2_and_back_is_exact(shared_data: Path, tmp_path: Path) -> None:
    bag = shared_data / "robot_localization" / BAG1
    vind_mcap, ros2 = tmp_path / "bag1.mcap", tmp_path / "bag1_ros2"
    first = convert(bag, vind_mcap)
    second = convert(vind_mcap, ros2)
    assert second.topics == {
        "/imu/data": ("sensor_msgs/msg/Imu", 11865),
        "/husky_velocity_controller/odom": ("nav_msgs/msg/Odometry", 3952),
        "/fix": ("sensor_msgs/msg/NavSatFix", 989),
    }
    assert first.messages == 3 * 11865 + 2 * 3952 + 989
    original = open_recording(bag)
    assert_same(original, open_recording(vind_mcap), receive=TOPICS)
    assert_same(original, open_recording(ros2), receive=TOPICS)
