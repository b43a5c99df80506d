"""Reading the real recordings in ../shared/data (skipped when absent)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vind.interop import open_recording


def test_robot_localization_bag1(shared_data: Path) -> None:
    rec = open_recording(shared_data / "robot_localization" / "test1_husky_gps_imu_odom.bag")
    assert len(rec.stream("/imu/data#gyro")) == 11865
    assert len(rec.stream("/husky_velocity_controller/odom#twist")) == 3952
    assert len(rec.gnss["/fix"]) == 989
    assert 390 < rec.duration_s < 400
    # the README: IMU header stamps are about 26 ms older than their receive time
    lag_ms = (rec.receive_stamps_ns["/imu/data"] - rec.stream("/imu/data#gyro").stamps_ns) * 1e-6
    assert 15 < np.median(lag_ms) < 40
    # mean specific force is about g in magnitude
    acc = rec.stream("/imu/data#accel").values[:, :3]
    assert abs(np.linalg.norm(acc.mean(axis=0)) - 9.8) < 0.2


def test_ardrone_bag3_odometry_orientation_masked(shared_data: Path) -> None:
    rec = open_recording(shared_data / "robot_localization" / "test3_groovy_ardrone_imu_odom.bag")
    pose = rec.stream("/ardrone/odometry/raw#pose")
    assert (pose.mask & 0b111000 == 0).all()  # its quaternion is all zeros


def test_euroc(shared_data: Path) -> None:
    rec = open_recording(shared_data / "euroc_v2_03")
    assert len(rec.stream("imu0#gyro")) > 23000
    assert len(rec.stream("vicon0#pose")) > 11000
    assert abs(rec.summary()[0][3] - 200) < 1
