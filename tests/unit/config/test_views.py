"""Accessors of a loaded configuration: resolved sensors and filters, numpy forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vind.config import Extrinsic, load_config_text

from ._helpers import BASE, edit


@pytest.fixture
def config_text() -> str:
    return edit(
        BASE,
        ("version: 1\n", "version: 1\nhosts: {robot: {address: 10.0.0.2}}\n"),
        ("      consumers: {ekf: measurement}\n",
         "      consumers: {ekf: measurement}\n      host: robot\n      node: base\n"),
        (
            "      noise: {std: [0.05, 0.05, 0.02]}\n",
            "      noise: {covariance: [[4, 1, 1], [1, 9, 0], [1, 0, 1]]}\n"
            "      mask: [vx, vy]\n"
            "      extrinsic: {translation: [0.1, 0.2, 0.3], rotation_euler_zyx_deg: [90, 0, 0]}\n",
        ),
        (
            "      process_noise: {diagonal: [1, 1, 1, 1, 1, 1, 1, 1]}\n",
            "      process_noise: {diagonal: [1, 2, 3, 4, 5, 6, 7, 8]}\n"
            "      initial_state: {yaw: 0.5, b_r: 0.01}\n"
            "      initial_covariance: {scalar_identity: 0.25}\n",
        ),
    )  # fmt: skip


def test_sensor_view_resolves_defaults(config_text: str) -> None:
    config = load_config_text(config_text)
    imu = config.sensor("imu0")
    assert (imu.name, imu.message, imu.topic, imu.node, imu.host) == (
        "imu0", "imu", "imu0", "imu0", "localhost",
    )  # fmt: skip
    assert imu.topics == ("imu0/gyro", "imu0/accel")
    assert imu.role_for("ekf") == "input"
    assert imu.role_for("other") is None
    odom = config.sensor("odom")
    assert (odom.node, odom.host, odom.topic) == ("base", "robot", "odom")
    assert odom.components == ("vx", "vy")
    assert odom.mask == 0b011


def test_full_noise_matrix_is_cut_to_the_mask(config_text: str) -> None:
    odom = load_config_text(config_text).sensor("odom")
    np.testing.assert_array_equal(odom.covariance(), [[4.0, 1.0], [1.0, 9.0]])
    np.testing.assert_array_equal(
        odom.full_covariance(), [[4.0, 1.0, 0.0], [1.0, 9.0, 0.0], [0.0, 0.0, 0.0]]
    )
    (stream,) = odom.streams
    assert (stream.topic, stream.message, stream.mask) == ("odom", "Twist2D", 0b011)
    np.testing.assert_array_equal(stream.covariance(), odom.covariance())


def test_imu_streams_split_mask_and_noise(config_text: str) -> None:
    imu = load_config_text(config_text).sensor("imu0")
    np.testing.assert_allclose(imu.covariance(), np.diag([1e-4, 1e-2, 1e-2]))
    gyro, accel = imu.streams
    assert (gyro.topic, gyro.message, gyro.components, gyro.mask) == (
        "imu0/gyro", "Twist3D", ("yaw_rate",), 1 << 5,
    )  # fmt: skip
    assert (accel.topic, accel.message, accel.components, accel.mask) == (
        "imu0/accel", "Accel3D", ("ax", "ay"), 0b011,
    )  # fmt: skip
    np.testing.assert_allclose(gyro.covariance(), [[1e-4]])
    np.testing.assert_allclose(accel.covariance(), np.diag([1e-2, 1e-2]))


def test_imu_noise_from_densities() -> None:
    text = edit(
        BASE,
        (
            "      noise: {std: [0.01, 0.1, 0.1]}\n",
            "      imu: {gyro_noise_density: 1.0e-3, accel_noise_density: 2.0e-2}\n",
        ),
    )
    imu = load_config_text(text).sensor("imu0")
    gyro_std, accel_std = imu.imu_std_per_sample() or (0.0, 0.0)
    assert gyro_std == pytest.approx(1e-3 * 10.0)
    assert accel_std == pytest.approx(2e-2 * 10.0)
    np.testing.assert_allclose(np.sqrt(np.diag(imu.covariance())), [1e-2, 0.2, 0.2])


def test_extrinsic_as_rotation_and_translation(config_text: str) -> None:
    odom = load_config_text(config_text).sensor("odom")
    R = odom.rotation_matrix()
    np.testing.assert_allclose(R, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_array_equal(odom.translation(), [0.1, 0.2, 0.3])
    T = odom.T_body_sensor()
    p_sensor = np.array([1.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(T @ p_sensor, [0.1, 1.2, 0.3, 1.0], atol=1e-15)
    c = math.cos(math.pi / 4)
    assert odom.params.extrinsic.q_wxyz == pytest.approx((c, 0.0, 0.0, c))


def test_extrinsic_defaults_to_identity() -> None:
    extrinsic = Extrinsic()
    assert extrinsic.is_identity
    np.testing.assert_array_equal(extrinsic.T_body_sensor(), np.eye(4))
    assert Extrinsic(rotation_wxyz=(0.0, 0.0, 0.0, 1.0 - 1e-9)).q_wxyz == (0.0, 0.0, 0.0, 1.0)


def test_filter_view(config_text: str) -> None:
    config = load_config_text(config_text)
    ekf = config.filter("ekf")
    assert (ekf.name, ekf.host, ekf.node, ekf.topic, ekf.state_size) == (
        "ekf", "localhost", "ekf", "ekf", 8,
    )  # fmt: skip
    assert ekf.inputs == ("imu0",)
    assert ekf.measurements == ("odom",)
    np.testing.assert_array_equal(np.diag(ekf.process_noise()), [1, 2, 3, 4, 5, 6, 7, 8])
    np.testing.assert_array_equal(ekf.initial_covariance(), 0.25 * np.eye(8))
    x0 = ekf.initial_state()
    assert x0[ekf.layout.states.index("yaw")] == 0.5
    assert x0[7] == 0.01
    assert x0.sum() == pytest.approx(0.51)


def test_lookups_by_filter_host_and_node(config_text: str) -> None:
    config = load_config_text(config_text)
    assert [s.name for s in config.sensors_for_filter("ekf")] == ["imu0", "odom"]
    assert [s.name for s in config.sensors_for_filter("ekf", role="input")] == ["imu0"]
    assert [s.name for s in config.sensors_on_host("robot")] == ["odom"]
    assert [s.name for s in config.sensors_on_host("localhost")] == ["imu0"]
    assert [f.name for f in config.filters_on_host("localhost")] == ["ekf"]
    assert config.host_names == ("localhost", "robot")
    assert config.host_address("robot") == "10.0.0.2"
    assert config.host_address("localhost") == "127.0.0.1"
    nodes = config.nodes()
    assert list(nodes) == ["imu0", "base", "ekf"]
    assert (nodes["base"].host, nodes["base"].sensors, nodes["base"].filters) == (
        "robot", ("odom",), (),
    )  # fmt: skip
    assert nodes["ekf"].filters == ("ekf",)


def test_unknown_names_raise_key_error_listing_the_known(config_text: str) -> None:
    config = load_config_text(config_text)
    with pytest.raises(KeyError, match=r"no sensor named 'gps'; sensors: imu0, odom"):
        config.sensor("gps")
    with pytest.raises(KeyError, match=r"no filter named 'ukf'; filters: ekf"):
        config.filter("ukf")
    with pytest.raises(KeyError, match=r"no filter named 'ukf'"):
        config.sensors_for_filter("ukf")
    with pytest.raises(KeyError, match=r"no host named 'lab'"):
        config.host_address("lab")


def test_views_are_frozen(config_text: str) -> None:
    config = load_config_text(config_text)
    sensor = config.sensor("odom")
    with pytest.raises(AttributeError):
        sensor.topic = "x"  # type: ignore[misc]
    matrix = sensor.covariance()
    matrix[0, 0] = 100.0
    assert sensor.covariance()[0, 0] == 4.0  # a fresh array on every call
