"""config.robot_localization: robot_localization parameter files -> Vind configurations.

The fixtures (tests/fixtures/robot_localization/) are parameter files written from
robot_localization's documented parameters, in the shapes of its own example and test files:
ROS 1 (flat, as ekf_template.yaml), ROS 2 (<node>: ros__parameters:, /** included), two
filters with navsat_transform (as dual_ekf_navsat_example.yaml).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vind.config import load_config_text
from vind.config.robot_localization import (
    Conversion,
    Mount,
    convert_robot_localization,
    parse_mount,
)
from vind.errors import ConfigError

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures" / "robot_localization"


def _convert(name: str, **kwargs: Any) -> Conversion:
    path = FIXTURES / name
    return convert_robot_localization(path.read_text(encoding="utf-8"), name, **kwargs)


def test_every_input_kind_of_the_template() -> None:
    conv = _convert("template_ros1.yaml")
    config = load_config_text(conv.text)
    assert config.sensor_names == (
        "odom0_pose",
        "odom0_twist",
        "odom1_pose",
        "odom1_twist",
        "pose0",
        "twist0",
        "imu0",
        "imu0_orientation",
    )
    s = config.sensor
    assert (s("odom0_pose").message, s("odom0_pose").components) == ("Pose3D", ("x", "y"))
    assert s("odom0_pose").params.driver.options == {"topic": "/wheel/odom", "part": "pose"}
    assert s("odom0_twist").components == ("yaw_rate",)
    # thresholds are Mahalanobis distances in robot_localization, NIS (their square) in Vind
    assert s("odom0_pose").params.mahalanobis_threshold == 25.0
    assert s("odom1_twist").params.mahalanobis_threshold == pytest.approx(0.04)
    assert s("odom1_pose").params.relative and not s("odom1_twist").params.relative
    assert s("pose0").params.differential
    assert s("twist0").components == ("vx", "vy", "vz")
    assert s("imu0").components == ("roll_rate", "pitch_rate", "yaw_rate", "ax", "ay", "az")
    assert s("imu0").params.remove_gravity
    assert s("imu0").params.mahalanobis_threshold == pytest.approx(0.36)  # the smaller, 0.6²
    assert s("imu0_orientation").params.driver.options["part"] == "orientation"
    assert s("imu0_orientation").params.relative
    assert all(x.params.use_message_covariance for x in config.sensors())
    assert all(x.params.timeout_s == 0.2 for x in config.sensors())
    f = config.filter("template_ros1")
    assert f.params.output_rate_hz == 25.0
    assert (f.params.frames.world, f.params.frames.body) == ("odom", "base_footprint")
    assert f.initial_state()[[0, 1, 5]].tolist() == [1.0, 2.0, 0.5]
    assert np.allclose(np.diag(f.process_noise())[:3], [0.05, 0.05, 0.06])  # the default
    dropped = dict(conv.dropped)
    for key in (
        "use_control",
        "control_config",
        "odom0_queue_size",
        "odom1_nodelay",
        "dynamic_process_noise_covariance",
        "publish_tf",
        "debug_out_file",
    ):
        assert key in dropped, key
    assert dropped["odom1_config"] == "az: an Odometry message carries no acceleration"
    assert dropped["imu0_config"] == "x: an Imu message carries no position or linear velocity"
    assert "the smaller (0.6)" in dropped["imu0_twist_rejection_threshold"]
    # every parameter of the file is either carried or named as dropped
    text = (FIXTURES / "template_ros1.yaml").read_text()
    keys = {line.split(":")[0] for line in text.splitlines() if line and line[0].isalpha()}
    accounted = set(conv.carried) | set(dropped) | {"map_frame", "odom_frame"}
    assert keys - accounted == set()
    for key, _ in conv.dropped:
        assert f"#   {key}:" in conv.text


def test_ros2_nesting_filter_type_and_a_second_node() -> None:
    conv = _convert(
        "bag1_ekf_ros2.yaml",
        mounts=dict([parse_mount("imu0=0,-0.3,0.52,-90,0,90")]),
        rates={"odom0": 10.0, "imu0": 30.0},
    )
    config = load_config_text(conv.text)
    assert conv.filters == {
        "test_ekf_localization_node_bag1_ekf": "test_ekf_localization_node_bag1_ekf"
    }
    f = config.filter("test_ekf_localization_node_bag1_ekf")
    assert (f.params.type, f.params.predict_to_now, f.params.lag_window_s) == ("ekf", True, 0.5)
    imu = config.sensor("imu0")
    assert imu.params.extrinsic.rotation_euler_zyx_deg == (-90.0, 0.0, 90.0)
    assert imu.params.rate_hz == 30.0
    assert ("test_ekf_localization_node_bag1_pose", "not a robot_localization filter node") in (
        conv.dropped
    )
    assert not any("mounting" in a for a in conv.assumptions if a.startswith("imu0"))
    assert any(
        a.startswith("odom0: robot_localization takes its mounting") for a in conv.assumptions
    )


def test_ros1_ukf_from_its_parameters_and_relative_topic() -> None:
    config = load_config_text(_convert("bag1_ukf_ros1.yaml").text)
    (f,) = config.filters()
    assert f.params.type == "ukf"
    assert (f.params.ukf.alpha, f.params.ukf.beta, f.params.ukf.kappa) == (0.001, 2.0, 0.0)
    assert config.sensor("imu0").params.driver.options["topic"] == "/imu/data"


def test_two_filters_two_d_and_navsat_transform() -> None:
    conv = _convert("dual_navsat_ros2.yaml")
    config = load_config_text(conv.text)
    assert config.filter_names == ("ekf_filter_node_odom", "ekf_filter_node_map")
    odom = config.filter("ekf_filter_node_odom")
    assert odom.params.two_d
    Q = odom.process_noise()
    assert Q[0, 1] == Q[1, 0] == 0.1  # the full matrix, off-diagonal term kept
    assert config.filter("ekf_filter_node_map").params.frames.world == "map"
    assert config.sensor("ekf_filter_node_map_odom1").components == ("x", "y")
    # two_d_mode drops what robot_localization ignores in it
    assert config.sensor("ekf_filter_node_odom_imu0").components == ("yaw_rate", "ax")
    dropped = dict(conv.dropped)
    assert "gnss producer" in dropped["navsat_transform"]
    assert dropped["ekf_filter_node_odom.imu0_config"].startswith("roll, pitch: two_d_mode")


def test_wildcard_node_and_history_without_smoothing() -> None:
    conv = _convert("wildcard_ros2.yaml")
    config = load_config_text(conv.text)
    (f,) = config.filters()
    assert f.params.lag_window_s == 0.0
    assert config.sensor("twist0").params.mahalanobis_threshold == 9.0
    assert dict(conv.dropped)["/**.history_length"] == "used only with smooth_lagged_data: true"


def test_filter_type_override() -> None:
    config = load_config_text(_convert("template_ros1.yaml", filter_type="ukf").text)
    assert config.filters()[0].params.type == "ukf"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "frequency: 30\nodom0: /odom\nodom0_config: [true, false]\n",
            r"p\.yaml:3:1: odom0_config: expected 15 booleans \(x y z roll pitch yaw vx vy vz "
            r"vroll vpitch vyaw ax ay az\), got 2 values",
        ),
        (
            "frequency: fast\nodom0: /odom\nodom0_config: [" + ", ".join(["true"] * 15) + "]\n",
            r"p\.yaml:1:12: frequency: expected a number, got 'fast'",
        ),
        (
            "frequency: 30\nodom0: /odom\n",
            r"p\.yaml:2:8: odom0: odom0_config: expected the input's 15-element _config vector",
        ),
        (
            "frequency: 30\nprocess_noise_covariance: [1, 2, 3]\nimu0: /imu\nimu0_config: ["
            + ", ".join(["true"] * 15)
            + "]\n",
            r"p\.yaml:2:1: process_noise_covariance: expected a list of 15 or 225 numbers, got 3 ",
        ),
        (
            "frequency: 30\nfilter_type: pf\nodom0: /odom\nodom0_config: ["
            + ", ".join(["true"] * 15)
            + "]\n",
            r"p\.yaml:2:14: filter_type: expected ekf or ukf \(robot_localization's filters\), "
            r"got 'pf'",
        ),
        (
            "frequency: 30\nodom0: /odom\nodom0_config: [nope" + ", true" * 14 + "]\n",
            r"p\.yaml:3:1: odom0_config: expected 15 booleans \(.*\), got 'nope' for x \(entry 0\)",
        ),
        ("a: [\n", r"p\.yaml:2:1: invalid YAML"),
        ("just: text\n", r"expected the parameters of a robot_localization filter node"),
    ],
)
def test_problems_name_the_position(text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message) as err:
        convert_robot_localization(text, "p.yaml")
    assert len(err.value.problems) == len(set(err.value.problems))  # each said once


def test_unknown_mount_or_rate_is_an_error() -> None:
    with pytest.raises(ConfigError, match="--mount imu7: expected one of the inputs"):
        _convert("wildcard_ros2.yaml", mounts={"imu7": Mount(0, 0, 0, 0, 0, 0)})


@pytest.mark.parametrize("text", ["imu0", "imu0=1,2,3", "=1,2,3,4,5,6", "imu0=1,2,3,4,5,x"])
def test_parse_mount_errors(text: str) -> None:
    with pytest.raises(ValueError, match="expected NAME=x,y,z,yaw,pitch,roll"):
        parse_mount(text)
