"""Loading valid files: values, defaults, immutability, extends merging, YAML details."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
from pydantic import ValidationError

from vind.config import (
    FrozenDict,
    SensorParams,
    VindConfig,
    check_config,
    load_config,
    load_config_text,
)
from vind.errors import ConfigError, VindError

from ._helpers import BASE, edit, problems_of_text


def test_values_and_defaults() -> None:
    config = load_config_text(BASE)
    assert config.version == 1
    assert config.extends == ()
    assert config.system.name == "vind"
    assert config.directory.endpoint == "tcp://127.0.0.1:5550"
    assert config.transport.kind == "tcp"
    assert config.security.enabled is False
    imu = config.topology.sensors["imu0"]
    assert imu.message == "imu"
    assert imu.topic is None
    assert imu.host == "localhost"
    assert dict(imu.consumers) == {"ekf": "input"}
    params = config.parameters.sensors["imu0"]
    assert params.rate_hz == 100.0
    assert isinstance(params.rate_hz, float)
    assert params.driver.kind == "sim_imu"
    assert params.mask == ("yaw_rate", "ax", "ay")
    assert params.noise is not None
    assert params.noise.std == (0.01, 0.1, 0.1)
    assert params.extrinsic.is_identity
    assert params.mahalanobis_threshold is None
    ekf = config.parameters.filters["ekf"]
    assert ekf.type == "ekf"
    assert ekf.motion_model == "planar_imu"
    assert ekf.frames.world == "odom"
    assert ekf.gravity_m_s2 == 9.80665
    assert ekf.initial_covariance.scalar_identity == 1.0


def test_everything_is_frozen() -> None:
    config = load_config_text(BASE)
    with pytest.raises(ValidationError):
        config.version = 2  # type: ignore[misc, assignment]
    with pytest.raises(ValidationError):
        config.parameters.sensors["imu0"].rate_hz = 1.0  # type: ignore[misc]
    sensors = config.topology.sensors
    assert isinstance(sensors, FrozenDict)
    with pytest.raises(TypeError):
        sensors["x"] = sensors["imu0"]  # type: ignore[index]
    assert isinstance(config.parameters.sensors["imu0"].mask, tuple)
    assert isinstance(config.parameters.sensors["odom"].noise.std, tuple)  # type: ignore[union-attr]
    hash(config)  # frozen all the way down: hashable


def test_driver_options_are_frozen_recursively() -> None:
    text = edit(
        BASE,
        (
            "      driver: {kind: sim_imu}\n",
            "      driver: {kind: sim_imu, options: {seed: 3, axes: [x, y], nested: {a: 1}}}\n",
        ),
    )
    options = load_config_text(text).parameters.sensors["imu0"].driver.options
    assert options == {"seed": 3, "axes": ("x", "y"), "nested": {"a": 1}}
    assert isinstance(options["axes"], tuple)
    assert isinstance(options["nested"], FrozenDict)


def test_load_config_and_check_config_on_a_file(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text(BASE, encoding="utf-8")
    assert load_config(path) == load_config(str(path))
    assert check_config(path) == []
    path.write_text(BASE.replace("rate_hz: 100", "rate_hz: -1"), encoding="utf-8")
    assert check_config(path) == [
        f"{path}:15:16: parameters.sensors.imu0.rate_hz: expected a positive number, got -1"
    ]


def test_missing_file_is_a_problem_not_a_crash(tmp_path: Path) -> None:
    missing = tmp_path / "nope.yaml"
    assert check_config(missing) == [
        f"{missing}:1:1: expected an existing configuration file, got '{missing}'"
    ]
    with pytest.raises(ConfigError):
        load_config(missing)


def test_config_error_is_a_value_error_with_every_problem() -> None:
    text = BASE.replace("rate_hz: 100", "rate_hz: -1").replace("rate_hz: 50", "rate_hz: x")
    with pytest.raises(ValueError, match=r"2 problems in the configuration") as info:
        load_config_text(text, "robot.yaml")
    assert isinstance(info.value, VindError)
    assert isinstance(info.value, ConfigError)
    assert len(info.value.problems) == 2
    one = BASE.replace("rate_hz: 100", "rate_hz: -1")
    with pytest.raises(ConfigError, match=r"^robot\.yaml:15:16: .*got -1$"):
        load_config_text(one, "robot.yaml")


def test_direct_construction_runs_the_cross_checks() -> None:
    data = load_config_text(BASE).model_dump()
    data["topology"]["sensors"]["odom"]["consumers"] = {"nope": "measurement"}
    with pytest.raises(
        ValidationError, match=r"topology\.sensors\.odom\.consumers\.nope: expected"
    ):
        VindConfig.model_validate(data)


def test_resolved_dump_loads_back_equal() -> None:
    config = load_config_text(BASE)
    again = VindConfig.model_validate(config.model_dump(mode="json"))
    assert again == config


# ---- YAML details


def test_yaml_1_2_scalars() -> None:
    text = edit(
        BASE,
        ("      rate_hz: 100\n", "      rate_hz: 1e2\n"),
        ("version: 1\n", "version: 1\ntransport: {send_hwm: 0x10, recv_hwm: 1_000}\n"),
        ("      driver: {kind: sim_imu}\n", "      driver: {kind: sim_imu, options: {a: yes}}\n"),
    )
    config = load_config_text(text)
    assert config.parameters.sensors["imu0"].rate_hz == 100.0
    assert config.transport.send_hwm == 16
    assert config.transport.recv_hwm == 1000
    assert config.parameters.sensors["imu0"].driver.options["a"] == "yes"  # YAML 1.2: a string


def test_anchors_aliases_and_merge_keys() -> None:
    text = edit(
        BASE,
        (
            "      noise: {std: [0.05, 0.05, 0.02]}\n",
            "      noise: &odom_noise {std: [0.05, 0.05, 0.02]}\n",
        ),
        (
            "      driver: {kind: sim_odometry}\n",
            "      driver: &drv {kind: sim_odometry, options: {seed: 1}}\n",
        ),
    )
    text += (
        "x-defaults: &defaults\n  timeout_s: 2.0\n  time_offset_s: 0.1\n"  # not a key of the schema
    )
    problems = problems_of_text(text)
    assert problems == [
        "robot.yaml:27:1: x-defaults: unknown option, expected one of version, "
        "extends, system, directory, transport, security, hosts, topology, "
        "parameters"
    ]
    merged = edit(
        BASE,
        (
            "    odom:\n      rate_hz: 50\n",
            "    odom:\n      <<: {timeout_s: 2.0, rate_hz: 1}\n      rate_hz: 50\n",
        ),
    )
    odom = load_config_text(merged).parameters.sensors["odom"]
    assert odom.timeout_s == 2.0
    assert odom.rate_hz == 50.0  # explicit keys win over merged ones


def test_alias_reuses_a_value() -> None:
    text = edit(
        BASE,
        ("      noise: {std: [0.01, 0.1, 0.1]}\n", "      noise: &n {std: [0.01, 0.1, 0.1]}\n"),
        ("      noise: {std: [0.05, 0.05, 0.02]}\n", "      noise: *n\n"),
    )
    config = load_config_text(text)
    assert config.parameters.sensors["imu0"].noise == config.parameters.sensors["odom"].noise


# ---- quaternions


def test_nearly_unit_quaternion_is_normalised_with_a_warning(
    caplog: pytest.LogCaptureFixture,
) -> None:
    text = edit(
        BASE,
        (
            "      noise: {std: [0.05, 0.05, 0.02]}\n",
            "      noise: {std: [0.05, 0.05, 0.02]}\n"
            "      extrinsic: {rotation_wxyz: [0.7072, 0.0, 0.0, 0.7072]}\n",
        ),
    )
    with caplog.at_level(logging.WARNING, logger="vind.config"):
        config = load_config_text(text, "robot.yaml")
    q = config.parameters.sensors["odom"].extrinsic.q_wxyz
    assert sum(c * c for c in q) == pytest.approx(1.0, abs=1e-12)
    assert caplog.messages == [
        "robot.yaml:23:19: parameters.sensors.odom.extrinsic.rotation_wxyz: quaternion of norm "
        "1.00013183 normalised to unit norm"
    ]


def test_unit_quaternion_within_1e_6_is_silent(caplog: pytest.LogCaptureFixture) -> None:
    text = edit(
        BASE,
        (
            "      noise: {std: [0.05, 0.05, 0.02]}\n",
            "      noise: {std: [0.05, 0.05, 0.02]}\n"
            "      extrinsic: {rotation_wxyz: [0.70710678, 0.0, 0.0, 0.70710678]}\n",
        ),
    )
    with caplog.at_level(logging.WARNING, logger="vind.config"):
        load_config_text(text)
    assert caplog.messages == []


# ---- extends


def test_extends_deep_merges_later_wins(tmp_path: Path) -> None:
    (tmp_path / "base.yaml").write_text(BASE, encoding="utf-8")
    (tmp_path / "extra.yaml").write_text(
        "system: {name: extra, description: from extra}\n", encoding="utf-8"
    )
    top = tmp_path / "deploy.yaml"
    top.write_text(
        "extends: [base.yaml, extra.yaml]\n"
        "system: {name: deployed}\n"
        "parameters:\n"
        "  sensors:\n"
        "    imu0:\n"
        "      mask: [yaw_rate]\n"  # lists replace
        "      noise: {std: [0.02]}\n"
        "      driver: {options: {seed: 7}}\n",  # mappings merge
        encoding="utf-8",
    )
    config = load_config(top)
    assert config.extends == ("base.yaml", "extra.yaml")
    assert config.system.name == "deployed"
    assert config.system.description == "from extra"
    imu = config.parameters.sensors["imu0"]
    assert imu.mask == ("yaw_rate",)
    assert imu.driver.kind == "sim_imu"
    assert dict(imu.driver.options) == {"seed": 7}
    assert imu.rate_hz == 100.0


def test_replace_tag_replaces_a_base_mapping(tmp_path: Path) -> None:
    (tmp_path / "base.yaml").write_text(
        BASE.replace("{kind: sim_imu}", "{kind: sim_imu, options: {seed: 1, noise: true}}"),
        encoding="utf-8",
    )
    top = tmp_path / "top.yaml"
    top.write_text(
        "extends: base.yaml\n"
        "parameters:\n"
        "  sensors:\n"
        "    imu0:\n"
        "      driver: !replace {kind: xsens_serial, options: {port: /dev/ttyUSB0}}\n",
        encoding="utf-8",
    )
    driver = load_config(top).parameters.sensors["imu0"].driver
    assert driver.kind == "xsens_serial"
    assert dict(driver.options) == {"port": "/dev/ttyUSB0"}


def test_unknown_tag_on_a_mapping_is_a_problem() -> None:
    text = BASE.replace("driver: {kind: sim_imu}", "driver: !merge {kind: sim_imu}")
    assert problems_of_text(text) == [
        "robot.yaml:16:15: parameters.sensors.imu0.driver: expected a plain mapping or list (or "
        "one tagged !replace), got unsupported YAML tag !merge"
    ]


def test_diamond_extends_is_not_a_cycle(tmp_path: Path) -> None:
    (tmp_path / "root.yaml").write_text(BASE, encoding="utf-8")
    (tmp_path / "left.yaml").write_text("extends: root.yaml\n", encoding="utf-8")
    (tmp_path / "right.yaml").write_text("extends: root.yaml\n", encoding="utf-8")
    top = tmp_path / "top.yaml"
    top.write_text("extends: [left.yaml, right.yaml]\n", encoding="utf-8")
    assert load_config(top).sensor_names == ("imu0", "odom")


def test_load_config_text_resolves_extends_against_base_dir(tmp_path: Path) -> None:
    (tmp_path / "base.yaml").write_text(BASE, encoding="utf-8")
    config = load_config_text("extends: base.yaml\nsystem: {name: t}\n", base_dir=tmp_path)
    assert config.system.name == "t"
    assert config.filter_names == ("ekf",)


def test_sensor_params_alone_validate() -> None:
    params = SensorParams.model_validate(
        {"rate_hz": 10, "driver": {"kind": "replay"}, "noise": {"diagonal": [1, 2]}}
    )
    assert params.noise is not None
    assert params.noise.matrix().tolist() == [[1.0, 0.0], [0.0, 2.0]]
