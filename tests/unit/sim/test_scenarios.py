"""The embedded scenarios: streams, rates and the documented true parameters."""

from __future__ import annotations

import numpy as np
import pytest

from vind.msg import MessageKind
from vind.sim import (
    BeaconRanges,
    calibration_imu_odom_beacon,
    calibration_imu_two_pose,
    calibration_two_imus,
    pioneer_paper_scenario,
    simulate,
)


def _rate(stamps: list[int]) -> float:
    return 1e9 / float(np.median(np.diff(stamps)))


def test_pioneer_paper_streams() -> None:
    rec = simulate(pioneer_paper_scenario(40.0), seed=0)
    assert list(rec.streams) == ["xsens", "arduimu", "hexamite", "optitrack", "optitrack_noisy"]
    kinds = {k: {m.kind for m in v} for k, v in rec.streams.items()}
    assert kinds["xsens"] == kinds["arduimu"] == {MessageKind.TWIST3D, MessageKind.ACCEL3D}
    assert kinds["hexamite"] == kinds["optitrack_noisy"] == {MessageKind.POSE2D}
    assert kinds["optitrack"] == {MessageKind.POSE3D}
    assert _rate([m.stamp_ns for m in rec.streams["xsens"][::2]]) == pytest.approx(100.0)
    assert _rate([m.stamp_ns for m in rec.streams["optitrack"]]) == pytest.approx(120.0)
    assert _rate([m.stamp_ns for m in rec.streams["hexamite"]]) == pytest.approx(10.0)
    # the mid-run Hexamite outage
    hx = np.array([m.stamp_ns for m in rec.streams["hexamite"]]) * 1e-9
    assert not ((hx >= 20.0) & (hx < 25.0)).any()
    assert rec.sensors["hexamite"].delay_s == 0.030
    ranges = rec.samples_of("hexamite", BeaconRanges)
    assert ranges.ranges_m.shape[1] == 4
    with_odom = pioneer_paper_scenario(40.0, with_odometry=True)
    assert with_odom.sensor("odom").kinds == (MessageKind.TWIST2D,)


def test_calibration_imu_two_pose_truth() -> None:
    rec = simulate(calibration_imu_two_pose(), seed=0)
    assert rec.trajectory.duration_s == 30.0
    t = rec.sensors
    assert t["imu"].rate_hz == 200.0 and t["imu"].mounting.is_identity
    assert t["pose_a"].delay_s == 0.025 and t["pose_b"].delay_s == -0.020
    assert t["pose_a"].time_offset_s == -0.025
    for name in ("pose_a", "pose_b"):
        assert 0.1 < np.linalg.norm(t[name].mounting.t) < 0.3  # tens of cm
        assert t[name].rate_hz == 100.0
    assert len(rec.streams["imu"]) == 2 * 6000 and len(rec.streams["pose_b"]) == 3000


def test_calibration_imu_odom_beacon_and_two_imus() -> None:
    rec = simulate(calibration_imu_odom_beacon(20.0), seed=0)
    assert set(rec.streams) == {"imu", "odom", "hexamite"}
    assert rec.sensors["odom"].parameters["vx_scale_error"] == pytest.approx(0.02)
    assert rec.sensors["hexamite"].mounting.translation_m == (-0.15, 0.05, 0.45)
    rec2 = simulate(calibration_two_imus(10.0), seed=0)
    assert rec2.sensors["imu1"].delay_s == 0.012
    np.testing.assert_allclose(rec2.sensors["imu1"].mounting.R[:, 0], [0, 1, 0], atol=1e-12)
    assert len(rec2.streams["imu0"]) == 2 * 2000 and len(rec2.streams["imu1"]) == 2 * 1000
