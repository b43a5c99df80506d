"""vind.apps.explain: what each filter can observe, from its real models."""

from __future__ import annotations

from pathlib import Path

import pytest

from vind.apps.explain import explain_config, format_explanation
from vind.config import load_config
from vind.errors import ConfigError
from vind.fusion.plan import build_fusion

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"


def _config(tmp_path: Path, sensors: str, params: str, filt: str) -> Path:
    path = tmp_path / "robot.yaml"
    path.write_text(
        f"""\
topology:
  sensors:
{sensors}
  filters:
    f: {{}}
parameters:
  sensors:
{params}
  filters:
    f: {{process_noise: {{scalar_identity: 0.01}}, {filt}}}
""",
        encoding="utf-8",
    )
    return path


def test_yaw_with_only_position_sensors_is_named(tmp_path: Path) -> None:
    path = _config(
        tmp_path,
        "    gps: {message: Pose3D, consumers: {f: measurement}}",
        "    gps: {rate_hz: 5, driver: {kind: replay}, mask: [x, y, z], noise: {std: [1, 1, 2]}}",
        "motion_model: omni3d",
    )
    (f,) = explain_config(path).filters
    assert "yaw" in f.only_while_moving
    assert "roll" in f.unobservable
    assert {"x", "y", "z"}.isdisjoint(f.unobservable + f.only_while_moving)
    assert any("yaw" in w and "only while the robot moves" in w for w in f.warnings())


def test_heading_from_positions_and_odometry_only_while_moving(tmp_path: Path) -> None:
    path = _config(
        tmp_path,
        "    gps: {message: Pose3D, consumers: {f: measurement}}\n"
        "    odom: {message: Twist3D, consumers: {f: measurement}}\n"
        "    imu: {message: imu, consumers: {f: measurement}}",
        "    gps: {rate_hz: 5, driver: {kind: replay}, mask: [x, y, z], noise: {std: [1, 1, 2]}}\n"
        "    odom: {rate_hz: 50, driver: {kind: replay}, noise: {scalar_identity: 0.01}}\n"
        "    imu: {rate_hz: 100, driver: {kind: replay}, noise: {scalar_identity: 0.01},"
        " remove_gravity: true}",
        "motion_model: omni3d",
    )
    assert explain_config(path).warnings() == [
        "filter f: yaw observable only while the robot moves: at rest no sensor constrains it"
    ]


def test_biases_without_an_absolute_reference_are_named(tmp_path: Path) -> None:
    # an IMU-driven filter with a heading reference (a compass) but nothing measuring position
    # or velocity: the gyro bias is observable, the accelerometer biases are not
    path = _config(
        tmp_path,
        "    imu: {message: imu, consumers: {f: input}}\n"
        "    compass: {message: Pose2D, consumers: {f: measurement}}",
        "    imu: {rate_hz: 100, driver: {kind: replay}, mask: [yaw_rate, ax, ay],"
        " noise: {std: [0.01, 0.1, 0.1]}}\n"
        "    compass: {rate_hz: 10, driver: {kind: replay}, mask: [yaw], noise: {std: [0.05]}}",
        "motion_model: planar_imu",
    )
    exp = explain_config(path)
    (f,) = exp.filters
    assert {"b_accx", "b_accy", "x", "y", "vx", "vy"} <= set(f.unobservable)
    assert "b_r" not in f.unobservable and "yaw" not in f.unobservable
    assert "b_accx" in exp.warnings()[0]
    assert f.inputs == ("imu",)


def test_z_in_a_planar_set_up_is_named_unless_two_d_holds_it(tmp_path: Path) -> None:
    sensors = (
        "    pose: {message: Pose3D, consumers: {f: measurement}}\n"
        "    odom: {message: Twist3D, consumers: {f: measurement}}"
    )
    params = (
        "    pose: {rate_hz: 10, driver: {kind: replay}, mask: [x, y, yaw],"
        " noise: {std: [0.1, 0.1, 0.05]}}\n"
        "    odom: {rate_hz: 50, driver: {kind: replay}, mask: [vx, vy, yaw_rate],"
        " noise: {std: [0.05, 0.05, 0.02]}}"
    )
    free = explain_config(_config(tmp_path, sensors, params, "motion_model: omni3d"))
    (f,) = free.filters
    assert "z" in f.unobservable
    held = explain_config(_config(tmp_path, sensors, params, "motion_model: omni3d, two_d: true"))
    (g,) = held.filters
    assert g.moving is not None and {"z", "roll", "pitch"} <= set(g.moving.held)
    assert held.warnings() == []


def test_a_filter_that_cannot_be_built_is_a_warning_not_a_traceback(tmp_path: Path) -> None:
    # a Range sensor's beacons may come from the recording it replays, so the file passes its
    # checks; without one the filter cannot be built
    path = _config(
        tmp_path,
        "    radio: {message: Range, consumers: {f: measurement}}",
        "    radio: {rate_hz: 5, driver: {kind: sim}, noise: {std: [0.1]}}",
        "motion_model: unicycle2d",
    )
    exp = explain_config(path)
    assert exp.warnings()[0].startswith(
        "filter f: cannot be built: sensors.radio.producer_options.beacons: no beacon positions"
    )


def test_a_shared_sensor_gives_each_filter_what_its_model_can_predict() -> None:
    # the wheels' yaw rate is an input of ekf_imu's model: that filter leaves it out, the
    # unicycle filter beside it fuses it
    path = EXAMPLES / "config" / "robot_base.yaml"
    exp = explain_config(path)
    assert not [w for w in exp.warnings() if "cannot be built" in w]
    config = load_config(path)
    fused = {}
    for f in config.filter_names:
        (wheels,) = [
            m.model for m in build_fusion(config, f).core.measurements if m.sensor == "wheels"
        ]
        fused[f] = [c for i, c in enumerate(wheels.components) if wheels.mask >> i & 1]
    assert fused == {"ekf_imu": ["vx"], "ukf_odom": ["vx", "yaw_rate"]}


def test_text_shows_topology_observation_warnings_and_origins() -> None:
    path = EXAMPLES / "robot_localization" / "bag1_gps_ekf.yaml"
    exp = explain_config(path)
    # the GPS fixes the heading (and the IMU's heading offset with it) only while the robot moves
    assert exp.warnings() == [
        "filter husky: yaw, imu_orientation.yaw_offset observable only while the robot moves: "
        "at rest no sensor constrains them"
    ]
    text = format_explanation(exp)
    assert text.startswith(f"# {path} (extends ")
    assert "  imu_orientation: measures roll, pitch, yaw -> observes roll, pitch, yaw" in text
    assert "  gps: measures x, y, z -> observes x, y, z\n" in text
    assert "## Warnings\nwarning: filter husky: yaw, imu_orientation.yaw_offset observable" in text
    assert "parameters.sensors.gps.rate_hz = 2.5" in text
    assert "bag1_ekf.yaml:31 (extends)" in text
    assert "## Options" not in format_explanation(exp, options=False)


def test_an_invalid_file_lists_its_problems(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("topology: {sensors: {}}\nparameters: {sensors: {}}\nbogus: 1\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml:3:1: bogus: unknown option"):
        explain_config(path)
