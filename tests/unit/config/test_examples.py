"""The example configurations of examples/config/ load, with the values they say."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vind.config import check_config, load_config

EXAMPLES = Path(__file__).resolve().parents[3] / "examples" / "config"


@pytest.mark.parametrize("name", ["robot_base.yaml", "deployment_lab.yaml", "rl_3d.yaml"])
def test_example_is_valid(name: str) -> None:
    assert check_config(EXAMPLES / name) == []


def test_robot_base() -> None:
    config = load_config(EXAMPLES / "robot_base.yaml")
    assert config.system.name == "pioneer"
    assert config.sensor_names == ("xsens", "wheels", "uwb")
    assert config.filter_names == ("ekf_imu", "ukf_odom")
    xsens = config.sensor("xsens")
    assert xsens.topics == ("xsens/gyro", "xsens/accel")
    np.testing.assert_allclose(
        xsens.rotation_matrix(), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12
    )
    uwb = config.sensor("uwb")
    assert (uwb.producer, uwb.components, uwb.mask) == ("trilateration", ("x", "y"), 0b011)
    assert uwb.params.producer_options is not None
    assert uwb.params.producer_options.beacons is not None
    assert len(uwb.params.producer_options.beacons) == 4
    assert config.filter("ekf_imu").inputs == ("xsens",)
    assert config.filter("ukf_odom").topic == "odom_estimate"
    assert config.filter("ukf_odom").initial_state().tolist() == [1.0, 2.0, 0.0, 0.0, 0.0]
    assert {s.host for s in config.sensors()} == {"localhost"}


def test_deployment_extends_the_base() -> None:
    config = load_config(EXAMPLES / "deployment_lab.yaml")
    assert config.extends == ("robot_base.yaml",)
    assert config.system.name == "pioneer-lab"
    assert config.system.description.startswith("Pioneer 3-DX")  # from the base
    assert [s.name for s in config.sensors_on_host("robot")] == ["xsens", "wheels", "uwb", "gnss"]
    assert [f.name for f in config.filters_on_host("lab-pc")] == ["ekf_imu", "ukf_odom"]
    assert config.host_address("lab-pc") == "192.168.1.10"
    assert config.security.enabled
    uwb = config.sensor("uwb")
    assert uwb.params.driver.kind == "process"  # !replace: the simulator's options are gone
    assert dict(uwb.params.driver.options) == {"command": ("uwb-bridge", "--port", "/dev/ttyUSB1")}
    np.testing.assert_allclose(np.sqrt(np.diag(uwb.covariance())), [0.15, 0.15])
    assert uwb.params.mahalanobis_threshold == 9.21  # kept from the base
    xsens = config.sensor("xsens")
    assert (xsens.params.driver.kind, dict(xsens.params.driver.options)) == (
        "mavlink", {"device": "/dev/ttyACM0", "baud": 115200},
    )  # fmt: skip
    # the IMU and the GNSS receiver of one board share its serial port, so one node reads it
    assert xsens.node == config.sensor("gnss").node == "autopilot"
    assert config.sensor("wheels").params.driver.kind == "external"


def test_robot_localization_style_3d() -> None:
    config = load_config(EXAMPLES / "rl_3d.yaml")
    odom = config.filter("ekf_odom")
    assert odom.layout.name == "omni3d"
    assert odom.state_size == 15
    assert odom.params.frames.world == "odom"
    assert config.filter("ekf_map").params.frames.world == "map"
    assert [s.name for s in config.sensors_for_filter("ekf_map")] == ["wheel_odom", "imu", "gps"]
    np.testing.assert_array_equal(odom.initial_covariance(), 1e-9 * np.eye(15))
    wheel = config.sensor("wheel_odom")
    assert wheel.mask == 0b100111
    imu = config.sensor("imu")
    np.testing.assert_allclose(imu.rotation_matrix(), np.diag([1.0, -1.0, -1.0]), atol=1e-12)
    assert imu.params.remove_gravity
    vo = config.sensor("vo")
    assert vo.params.differential
    assert vo.covariance().shape == (6, 6)
    gps = config.sensor("gps")
    assert gps.components == ("x", "y", "z")
    assert gps.params.producer_options is not None
    assert gps.params.producer_options.datum == (49.8728, 8.6512, 144.0)
