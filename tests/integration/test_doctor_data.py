"""vind doctor on robot_localization's own bags: the 1e6 placeholders of test2's odometry are
named; test1 with its configuration is clean, and with a mistake planted in the configuration
(the IMU's mounting left out, its rate wrong) both are named."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RL = ROOT / "examples" / "robot_localization"

pytestmark = pytest.mark.integration


def _doctor(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "vind", "doctor", *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def test_the_placeholder_covariances_of_test2_are_named(shared_data: Path) -> None:
    r = _doctor(
        "--recording", str(shared_data / "robot_localization" / "test2_jackal_imu_odom.bag")
    )
    assert r.returncode == 1, r.stderr
    assert "[covariance] /jackal_velocity_controller/odom#twist:" in r.stdout
    assert "of 1e6 or more on components in use" in r.stdout


def test_test1_is_clean_and_a_planted_mounting_and_rate_are_named(
    shared_data: Path, tmp_path: Path
) -> None:
    bag = str(shared_data / "robot_localization" / "test1_husky_gps_imu_odom.bag")
    good = _doctor(str(RL / "bag1_ekf.yaml"), "--recording", bag)
    assert good.returncode == 0, good.stdout + good.stderr
    assert good.stdout.strip() == "vind doctor: no problems found"
    text = (RL / "bag1_ekf.yaml").read_text(encoding="utf-8")
    planted = text.replace(
        "rotation_euler_zyx_deg: [-90.0, 0.0, 90.0]", "rotation_euler_zyx_deg: [0, 0, 0]"
    )
    planted = planted.replace("    imu:\n      rate_hz: 30", "    imu:\n      rate_hz: 100")
    assert planted.count("[0, 0, 0]") == 1 and "rate_hz: 100" in planted
    cfg = tmp_path / "bag1_wrong.yaml"
    cfg.write_text(planted, encoding="utf-8")
    bad = _doctor(str(cfg), "--recording", bag)
    assert bad.returncode == 1, bad.stderr
    assert (
        "[gravity] /imu/data#accel: gravity on the wrong axis for the configured mounting"
        in bad.stdout
    )
    assert "[rate] /imu/data#gyro: 30.0 Hz, but sensors.imu.rate_hz is 100" in bad.stdout


def test_a_range_configuration_whose_beacons_the_recording_holds(shared_data: Path) -> None:
    """Plaza 2's configuration takes the beacon positions from the recording: the doctor maps
    its sensors from the configuration without building the filter (which needs them)."""
    r = _doctor(
        str(ROOT / "examples" / "range_beacons" / "plaza2_ekf.yaml"),
        "--recording",
        str(shared_data / "range_beacons" / "plaza_cmu" / "Plaza2_.mat"),
    )
    assert "no beacon positions" not in r.stderr, r.stderr
    # the odometry's zero variances are no problem here: its sensor is fused with the noise
    # its configuration gives, never with the messages' covariances
    assert (r.returncode, r.stdout) == (0, "vind doctor: no problems found\n"), r.stderr
    bare = _doctor("--recording", str(shared_data / "range_beacons" / "plaza_cmu" / "Plaza2_.mat"))
    assert "[covariance] Plaza2#twist:" in bare.stdout  # without a configuration, they are


def test_an_imu_frame_body_tilted_by_its_initial_state_has_gravity_where_expected(
    shared_data: Path,
) -> None:
    """EuRoC's example fuses in the IMU's frame, which its initial_state tilts (gravity reads
    along the IMU's +x): the gravity check takes the filter's initial attitude, not the body's
    +z, as up; and Vicon's zero variances are no problem under its configured noise."""
    r = _doctor(
        str(ROOT / "examples" / "euroc" / "imu_vicon_ekf.yaml"),
        "--recording",
        str(shared_data / "euroc_v2_03"),
    )
    assert "[gravity]" not in r.stdout, r.stdout
    assert "[covariance]" not in r.stdout, r.stdout
