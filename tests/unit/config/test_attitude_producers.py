"""Configurations with attitude producers (producer: mahony / attitude)."""

from __future__ import annotations

from pathlib import Path

import pytest

from vind.config import check_config, load_config_text
from vind.errors import ConfigError
from vind.node.drivers import attitude_imu_topic, attitude_producer

ROOT = Path(__file__).resolve().parents[3]

BASE = """\
version: 1
topology:
  sensors:
    imu: {message: imu, consumers: {ekf: input}}
    att: {message: Pose3D, producer: mahony, consumers: {ekf: measurement}}
  filters:
    ekf: {}
parameters:
  sensors:
    imu:
      rate_hz: 100
      driver: {kind: sim, options: {scenario: pioneer_paper}}
      imu: {gyro_noise_density: 1.0e-3, accel_noise_density: 1.0e-2}
    att:
      rate_hz: 50
      driver: {kind: sim, options: {sensor: imu}}
      use_message_covariance: true
      producer_options: {kp: 0.5, ki: 0.01}
  filters:
    ekf:
      motion_model: imu3d
      process_noise: {diagonal: [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]}
"""


def test_mahony_producer_defaults() -> None:
    cfg = load_config_text(BASE, "robot.yaml")
    att = cfg.sensor("att")
    assert att.producer == "mahony"
    assert att.components == ("roll", "pitch")  # 6D: no heading by default
    settings = attitude_producer(att)
    assert (settings.kp, settings.ki, settings.rate_hz) == (0.5, 0.01, 50.0)
    assert settings.gyro_noise_density == 1e-3  # no imu block on att: the default
    assert attitude_imu_topic(att) == "imu"


def test_options_of_another_producer_are_refused() -> None:
    text = BASE.replace(
        "producer_options: {kp: 0.5, ki: 0.01}", "producer_options: {tau_acc_s: 2.0}"
    )
    with pytest.raises(ConfigError) as info:
        load_config_text(text, "robot.yaml")
    assert any(
        "producer_options.tau_acc_s" in p
        and "expected no tau_acc_s: it applies to producer attitude, got producer mahony" in p
        for p in info.value.problems
    ), info.value.problems


def test_position_mask_is_refused() -> None:
    text = BASE.replace(
        "      use_message_covariance: true\n",
        "      use_message_covariance: true\n      mask: [x, roll]\n",
    )
    with pytest.raises(ConfigError) as info:
        load_config_text(text, "robot.yaml")
    assert any(
        "an orientation component of Pose3D (producer mahony)" in p for p in info.value.problems
    )


def test_attitude_producer_on_a_non_pose_is_refused() -> None:
    text = BASE.replace(
        "att: {message: Pose3D, producer: mahony", "att: {message: Twist3D, producer: attitude"
    )
    text = text.replace("producer_options: {kp: 0.5, ki: 0.01}", "noise: {std: [1, 1, 1, 1, 1, 1]}")
    text = text.replace("      use_message_covariance: true\n", "")
    with pytest.raises(
        ConfigError, match="expected a Pose2D or Pose3D message for producer 'attitude'"
    ):
        load_config_text(text, "robot.yaml")


def test_a_device_driver_is_refused() -> None:
    text = BASE.replace("driver: {kind: sim, options: {sensor: imu}}", "driver: {kind: external}")
    with pytest.raises(ConfigError) as info:
        load_config_text(text, "robot.yaml")
    assert any(
        "parameters.sensors.att.driver.kind" in p
        and "expected driver kind sim or replay for producer mahony" in p
        for p in info.value.problems
    ), info.value.problems


@pytest.mark.parametrize("path", ["examples/pioneer/figure2.yaml", "examples/broad/figure2.yaml"])
def test_figure2_examples_are_valid(path: str) -> None:
    assert check_config(ROOT / path) == []


def test_driver_module_names_the_same_producers() -> None:
    from vind.node import drivers
    from vind.observers.attitude_producer import ATTITUDE_PRODUCERS

    assert drivers._ATTITUDE_PRODUCERS == ATTITUDE_PRODUCERS
