"""Every kind of mistake gives one problem at the exact file:line:col, with key path and text.

Each case breaks the small valid configuration of ``_helpers.BASE`` in one place; the marker
``@@`` in the edited text stands where the problem must point (it is removed before loading).
The problem line must be exactly ``robot.yaml:<line>:<col>: <key path>: <message>``.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from vind.config import load_config_text

from ._helpers import BASE, edit, locate, problems_of_file, problems_of_text

Change = tuple[str, str]

_IMU_RATE = "      rate_hz: 100\n"
_ODOM_RATE = "      rate_hz: 50\n"
_ODOM_MESSAGE = "      message: Twist2D\n"
_ODOM_CONSUMERS = "      consumers: {ekf: measurement}\n"
_IMU_CONSUMERS = "      consumers: {ekf: input}\n"
_ODOM_NOISE = "      noise: {std: [0.05, 0.05, 0.02]}\n"
_IMU_NOISE = "      noise: {std: [0.01, 0.1, 0.1]}\n"
_MODEL = "      motion_model: planar_imu\n"
_PROCESS = "      process_noise: {diagonal: [1, 1, 1, 1, 1, 1, 1, 1]}\n"
_FILTERS = "    ekf: {}\n"
_VERSION = "version: 1\n"
_COMPS = r"\(x, y, vx, vy, yaw, b_accx, b_accy, b_r\)"

# (id, changes to BASE, key path, message regex (full match))
CASES: list[tuple[str, list[Change], str, str]] = [
    # ---- types and values of single options
    (
        "wrong type",
        [(_IMU_RATE, "      rate_hz: @@fast\n")],
        "parameters.sensors.imu0.rate_hz",
        r"expected a number, got 'fast'",
    ),
    (
        "quoted number is a string",
        [(_IMU_RATE, '      rate_hz: @@"100"\n')],
        "parameters.sensors.imu0.rate_hz",
        r"expected a number, got '100'",
    ),
    (
        "negative rate",
        [(_IMU_RATE, "      rate_hz: @@-100\n")],
        "parameters.sensors.imu0.rate_hz",
        r"expected a positive number, got -100",
    ),
    (
        "zero rate",
        [(_ODOM_RATE, "      rate_hz: @@0\n")],
        "parameters.sensors.odom.rate_hz",
        r"expected a positive number, got 0",
    ),
    (
        "integer expected",
        [(_VERSION, "version: 1\ndirectory: {retries: @@1.5}\n")],
        "directory.retries",
        r"expected an integer, got 1.5",
    ),
    (
        "YAML 1.1 boolean is a string",
        [(_ODOM_RATE, "      rate_hz: 50\n      differential: @@yes\n")],
        "parameters.sensors.odom.differential",
        r"expected true or false, got 'yes'",
    ),
    (
        "number out of range",
        [
            (_MODEL, "      type: ukf\n      motion_model: planar_imu\n"),
            (_PROCESS, _PROCESS + "      ukf: {alpha: @@2}\n"),
        ],
        "parameters.filters.ekf.ukf.alpha",
        r"expected a number <= 1, got 2",
    ),
    (
        "bad enum value with suggestion",
        [(_ODOM_MESSAGE, "      message: @@twist2d\n")],
        "topology.sensors.odom.message",
        r"expected one of 'Pose2D', 'Twist2D', 'Accel2D', 'Pose3D', 'Twist3D', 'Accel3D' or "
        r"'imu', got 'twist2d', did you mean 'Twist2D'\?",
    ),
    (
        "bad filter type",
        [(_MODEL, "      type: @@ekff\n" + _MODEL)],
        "parameters.filters.ekf.type",
        r"expected one of 'kf', 'ekf' or 'ukf', got 'ekff', did you mean 'ekf'\?",
    ),
    (
        "bad role",
        [(_IMU_CONSUMERS, "      consumers: {ekf: @@inptu}\n")],
        "topology.sensors.imu0.consumers.ekf",
        r"expected one of 'input' or 'measurement', got 'inptu', did you mean 'input'\?",
    ),
    (
        "empty section",
        [(_VERSION, "version: 1\n@@transport: null\n")],
        "transport",
        r"expected a mapping, got null \(an empty section: remove it or fill it in\)",
    ),
    (
        "name that is not a name",
        [(_VERSION, 'version: 1\nhosts: {@@"lab pc": {address: 10.0.0.1}}\n')],
        "hosts['lab pc']",
        r"expected a host name or IP address, got the key 'lab pc'",
    ),
    (
        "bad endpoint",
        [(_VERSION, 'version: 1\ndirectory: {endpoint: @@"tcp://localhost"}\n')],
        "directory.endpoint",
        r"expected a ZeroMQ endpoint like 'tcp://127.0.0.1:5550', 'ipc:///tmp/x' or "
        r"'inproc://x', got 'tcp://localhost'",
    ),
    (
        "refresh not below ttl",
        [(_VERSION, "version: 1\n@@directory: {ttl_s: 1.0, refresh_s: 2.0}\n")],
        "directory",
        r"expected refresh_s < ttl_s, got refresh_s 2.0 >= ttl_s 1.0",
    ),
    (
        "explicit YAML tag that does not fit",
        [(_IMU_RATE, "      rate_hz: @@!!int fast\n")],
        "parameters.sensors.imu0.rate_hz",
        r"expected a value of YAML type !!int, got 'fast'",
    ),
    (
        "unsupported YAML tag",
        [(_IMU_RATE, "      rate_hz: @@!fast 100\n")],
        "parameters.sensors.imu0.rate_hz",
        r"expected a plain value, got unsupported YAML tag !fast",
    ),
    # ---- keys
    (
        "unknown key with suggestion",
        [(_ODOM_RATE, "      rate_hz: 50\n      @@timeout_ss: 1\n")],
        "parameters.sensors.odom.timeout_ss",
        r"unknown option, did you mean 'timeout_s'\?",
    ),
    (
        "unknown top-level key",
        [(_VERSION, "version: 1\n@@sytem: {name: x}\n")],
        "sytem",
        r"unknown option, did you mean 'system'\?",
    ),
    (
        "unknown key without a close match lists the options",
        [(_MODEL, _MODEL + "      @@differential: true\n")],
        "parameters.filters.ekf.differential",
        r"unknown option, expected one of type, motion_model, two_d, .*, gravity_m_s2",
    ),
    (
        "duplicate key",
        [(_IMU_RATE, "      rate_hz: 100\n      @@rate_hz: 200\n")],
        "parameters.sensors.imu0.rate_hz",
        r"expected each key once in a mapping, got a duplicate key \(first at line 15, "
        r"column 7\)",
    ),
    (
        "missing required sensor parameter (driver)",
        [
            (
                "    imu0:\n" + _IMU_RATE + "      driver: {kind: sim_imu}\n",
                "    @@imu0:\n" + _IMU_RATE,
            )
        ],
        "parameters.sensors.imu0.driver",
        r"missing required option \(expected: mapping\)",
    ),
    (
        "missing required sensor parameter (rate)",
        [("    odom:\n" + _ODOM_RATE, "    @@odom:\n")],
        "parameters.sensors.odom.rate_hz",
        r"missing required option \(expected: number > 0\)",
    ),
    (
        "imu sensor without noise or densities",
        [("    imu0:\n" + _IMU_RATE, "    @@imu0:\n" + _IMU_RATE), (_IMU_NOISE, "")],
        "parameters.sensors.imu0.noise",
        r"missing required option \(expected: mapping, or imu noise densities\)",
    ),
    # ---- topology against parameters
    (
        "topology sensor without parameters",
        [
            (
                _ODOM_CONSUMERS,
                _ODOM_CONSUMERS
                + "    @@gps:\n      message: Pose2D\n      consumers: {ekf: measurement}\n",
            )
        ],
        "topology.sensors.gps",
        r"sensor has no parameters: expected parameters.sensors.gps, got none",
    ),
    (
        "parameters of a sensor not in the topology",
        [
            (
                _ODOM_NOISE,
                _ODOM_NOISE + "    @@lidar:\n      rate_hz: 10\n      driver: {kind: sim_lidar}\n"
                "      noise: {std: [1, 1, 1]}\n",
            )
        ],
        "parameters.sensors.lidar",
        r"sensor is not in the topology: expected a sensor declared under topology.sensors "
        r"\(imu0, odom\), got 'lidar'",
    ),
    (
        "topology filter without parameters",
        [
            (_FILTERS, _FILTERS + "    @@ukf: {}\n"),
            (_ODOM_CONSUMERS, "      consumers: {ekf: measurement, ukf: measurement}\n"),
        ],
        "topology.filters.ukf",
        r"filter has no parameters: expected parameters.filters.ukf, got none",
    ),
    (
        "parameters of a filter not in the topology",
        [
            (
                _PROCESS,
                _PROCESS + "    @@ekf2:\n      motion_model: cv2d\n"
                "      process_noise: {scalar_identity: 1}\n",
            )
        ],
        "parameters.filters.ekf2",
        r"filter is not in the topology: expected a filter declared under topology.filters "
        r"\(ekf\), got 'ekf2'",
    ),
    (
        "filter nobody feeds",
        [
            (_FILTERS, _FILTERS + "    @@spare: {}\n"),
            (
                _PROCESS,
                _PROCESS + "    spare:\n      motion_model: cv2d\n"
                "      process_noise: {scalar_identity: 1}\n",
            ),
        ],
        "topology.filters.spare",
        r"expected at least one sensor listing this filter under consumers, got none",
    ),
    (
        "consumer naming an unknown filter",
        [(_ODOM_CONSUMERS, "      consumers: {ekf: measurement, @@ekff: measurement}\n")],
        "topology.sensors.odom.consumers.ekff",
        r"expected a filter declared under topology.filters \(ekf\), got 'ekff', did you mean "
        r"'ekf'\?",
    ),
    (
        "input role on a pose sensor",
        [
            (_ODOM_MESSAGE, "      message: Pose2D\n"),
            (_ODOM_CONSUMERS, "      consumers: {ekf: @@input}\n"),
        ],
        "topology.sensors.odom.consumers.ekf",
        r"expected role measurement for a Pose2D sensor \(role input needs message imu, Accel2D "
        r"or Accel3D\), got input",
    ),
    (
        "input role with a model that takes no input",
        [
            (_IMU_CONSUMERS, "      consumers: {ekf: @@input}\n"),
            (_MODEL, "      motion_model: cv2d\n"),
            (_PROCESS, "      process_noise: {diagonal: [1, 1, 1, 1, 1, 1]}\n"),
        ],
        "topology.sensors.imu0.consumers.ekf",
        r"expected role measurement: filter 'ekf' uses motion model cv2d, which takes no input "
        r"\(role input needs planar_imu or imu3d\), got input",
    ),
    (
        "IMU-driven model without input",
        [
            (_IMU_CONSUMERS, "      consumers: {ekf: measurement}\n      host: localhost\n"),
            (_MODEL, "      motion_model: @@planar_imu\n"),
        ],
        "parameters.filters.ekf.motion_model",
        r"expected one sensor with role input for filter 'ekf': motion model planar_imu is "
        r"driven by an IMU, got none",
    ),
    (
        "two inputs for one filter",
        [
            (
                _ODOM_CONSUMERS,
                _ODOM_CONSUMERS
                + "    imu1:\n      message: imu\n      consumers: {ekf: @@input}\n",
            ),
            (
                _ODOM_NOISE,
                _ODOM_NOISE + "    imu1:\n      rate_hz: 100\n      driver: {kind: sim_imu}\n"
                "      imu: {gyro_noise_density: 1.0e-4, accel_noise_density: 1.0e-3}\n",
            ),
        ],
        "topology.sensors.imu1.consumers.ekf",
        r"expected one input sensor for filter 'ekf', got also 'imu0'",
    ),
    (
        "3D message into a planar model",
        [
            (_ODOM_MESSAGE, "      message: Twist3D\n"),
            (_ODOM_CONSUMERS, "      consumers: {@@ekf: measurement}\n"),
            (_ODOM_NOISE, "      noise: {std: [0.05, 0.05, 0.05, 0.1, 0.1, 0.02]}\n"),
        ],
        "topology.sensors.odom.consumers.ekf",
        r"expected a 2D message \(Pose2D, Twist2D, Accel2D\) or imu for filter 'ekf' \(motion "
        r"model planar_imu\), got Twist3D",
    ),
    (
        "producer on a twist sensor",
        [(_ODOM_CONSUMERS, _ODOM_CONSUMERS + "      producer: @@gnss\n")],
        "topology.sensors.odom.producer",
        r"expected a Pose2D or Pose3D message for producer 'gnss', got message Twist2D",
    ),
    (
        "trilateration with too few beacons",
        [
            (_ODOM_MESSAGE, "      message: Pose2D\n      producer: trilateration\n"),
            (
                _ODOM_NOISE,
                _ODOM_NOISE
                + "      producer_options:\n        @@beacons: {a: [0, 0], b: [5, 0]}\n",
            ),
        ],
        "parameters.sensors.odom.producer_options.beacons",
        r"expected at least 3 beacons for trilateration in 2D, got 2",
    ),
    (
        "producer options without producer",
        [(_ODOM_NOISE, _ODOM_NOISE + "      @@producer_options: {datum: [45.0, 7.0, 200.0]}\n")],
        "parameters.sensors.odom.producer_options",
        r"expected no producer_options: the sensor's topology names no producer",
    ),
    # ---- masks and noise
    (
        "unknown mask component",
        [("      mask: [yaw_rate, ax, ay]\n", "      mask: [yaw_rate, ax, @@ayy]\n")],
        "parameters.sensors.imu0.mask[2]",
        r"expected a component of imu \(roll_rate, pitch_rate, yaw_rate, ax, ay, az\), got "
        r"'ayy', did you mean 'ay'\?",
    ),
    (
        "mask component of another message type",
        [(_ODOM_NOISE, _ODOM_NOISE + "      mask: [vx, @@yaw]\n")],
        "parameters.sensors.odom.mask[1]",
        r"expected a component of Twist2D \(vx, vy, yaw_rate\), got 'yaw'",
    ),
    (
        "wrong noise length",
        [(_ODOM_NOISE, "      noise: {@@std: [0.05, 0.05]}\n")],
        "parameters.sensors.odom.noise.std",
        r"expected 3 values \(one per component of Twist2D: vx, vy, yaw_rate\), got 2",
    ),
    (
        "noise length fits neither mask nor message",
        [(_IMU_NOISE, "      noise: {@@diagonal: [1, 1, 1, 1]}\n")],
        "parameters.sensors.imu0.noise.diagonal",
        r"expected 3 values \(one per used component: yaw_rate, ax, ay\) or 6 \(every component "
        r"of imu\), got 4",
    ),
    (
        "two forms of noise",
        [(_ODOM_NOISE, "      @@noise: {std: [0.05, 0.05, 0.02], diagonal: [1, 1, 1]}\n")],
        "parameters.sensors.odom.noise",
        r"expected exactly one of std, diagonal, covariance, scalar_identity, got std and "
        r"diagonal",
    ),
    (
        "non-symmetric covariance",
        [(_ODOM_NOISE, "      noise: {covariance: [[1, @@0.5, 0], [0, 1, 0], [0, 0, 1]]}\n")],
        "parameters.sensors.odom.noise.covariance[0][1]",
        r"expected a symmetric matrix, got 0.5 here and 0.0 at \[1\]\[0\]",
    ),
    (
        "covariance not positive definite",
        [(_ODOM_NOISE, "      noise: {@@covariance: [[1, 2, 0], [2, 1, 0], [0, 0, 1]]}\n")],
        "parameters.sensors.odom.noise.covariance",
        r"expected a positive definite matrix, got smallest eigenvalue -1",
    ),
    (
        "non-square covariance",
        [(_ODOM_NOISE, "      noise: {@@covariance: [[1, 0, 0], [0, 1], [0, 0, 1]]}\n")],
        "parameters.sensors.odom.noise.covariance",
        r"expected a square matrix \(3 rows of 3 numbers\), got row 1 of length 2",
    ),
    (
        "zero measurement noise",
        [(_ODOM_NOISE, "      noise: {std: [0.05, @@0, 0.02]}\n")],
        "parameters.sensors.odom.noise.std[1]",
        r"expected a positive value \(measurement noise must be positive definite\), got 0.0",
    ),
    (
        "negative variance",
        [(_ODOM_NOISE, "      noise: {diagonal: [0.05, @@-1, 0.02]}\n")],
        "parameters.sensors.odom.noise.diagonal[1]",
        r"expected a non-negative number, got -1",
    ),
    # ---- extrinsics
    (
        "non-unit quaternion",
        [(_ODOM_NOISE, _ODOM_NOISE + "      extrinsic: {@@rotation_wxyz: [1, 0, 0, 0.5]}\n")],
        "parameters.sensors.odom.extrinsic.rotation_wxyz",
        r"expected a unit quaternion \[w, x, y, z\] \(norm within 0.001 of 1\), got "
        r"\[1.0, 0.0, 0.0, 0.5\] of norm 1.11803",
    ),
    (
        "two rotations",
        [
            (
                _ODOM_NOISE,
                _ODOM_NOISE + "      @@extrinsic: {rotation_wxyz: [1, 0, 0, 0], "
                "rotation_euler_zyx_deg: [0, 0, 0]}\n",
            )
        ],
        "parameters.sensors.odom.extrinsic",
        r"expected at most one of rotation_wxyz, rotation_euler_zyx_deg, got both",
    ),
    (
        "translation of two numbers",
        [(_ODOM_NOISE, _ODOM_NOISE + "      extrinsic: {@@translation: [1, 2]}\n")],
        "parameters.sensors.odom.extrinsic.translation",
        r"expected a list of 3 numbers, got \[1.0, 2.0\]",
    ),
    # ---- flags that do not fit the message
    (
        "differential on a twist sensor",
        [(_ODOM_RATE, "      rate_hz: 50\n      differential: @@true\n")],
        "parameters.sensors.odom.differential",
        r"expected false: differential applies to Pose2D/Pose3D sensors, got true for message "
        r"Twist2D",
    ),
    (
        "remove_gravity on a twist sensor",
        [(_ODOM_RATE, "      rate_hz: 50\n      remove_gravity: @@true\n")],
        "parameters.sensors.odom.remove_gravity",
        r"expected false: remove_gravity applies to imu and Accel3D sensors, got true for "
        r"message Twist2D",
    ),
    (
        "imu densities on a non-imu sensor",
        [
            (
                _ODOM_NOISE,
                _ODOM_NOISE + "      @@imu: {gyro_noise_density: 1.0e-4, accel_noise_density: "
                "1.0e-3}\n",
            )
        ],
        "parameters.sensors.odom.imu",
        r"expected no imu block: noise densities apply to message imu, got message Twist2D",
    ),
    # ---- filters
    (
        "wrong process_noise length",
        [(_PROCESS, "      process_noise: {@@diagonal: [1, 1, 1]}\n")],
        "parameters.filters.ekf.process_noise.diagonal",
        rf"expected 8 values, one per state of planar_imu {_COMPS}, got 3",
    ),
    (
        "wrong initial_covariance length",
        [(_PROCESS, _PROCESS + "      initial_covariance: {@@std: [1, 1]}\n")],
        "parameters.filters.ekf.initial_covariance.std",
        rf"expected 8 values, one per state of planar_imu {_COMPS}, got 2",
    ),
    (
        "wrong initial_state length",
        [(_PROCESS, _PROCESS + "      @@initial_state: [0, 0, 0]\n")],
        "parameters.filters.ekf.initial_state",
        rf"expected 8 values, one per state of planar_imu {_COMPS}, got 3",
    ),
    (
        "unknown state name in initial_state",
        [(_PROCESS, _PROCESS + "      initial_state: {x: 1, @@yawn: 0.5}\n")],
        "parameters.filters.ekf.initial_state.yawn",
        rf"expected a state of planar_imu {_COMPS}, got 'yawn', did you mean 'yaw'\?",
    ),
    (
        "initial_state neither list nor mapping",
        [(_PROCESS, _PROCESS + "      initial_state: @@zero\n")],
        "parameters.filters.ekf.initial_state",
        r"expected a list or a mapping, got 'zero'",
    ),
    (
        "kf with a nonlinear model",
        [(_MODEL, "      type: @@kf\n" + _MODEL)],
        "parameters.filters.ekf.type",
        r"expected ekf or ukf for the nonlinear motion model planar_imu \(kf needs a linear one: "
        r"point_cv2d, point_ca2d, point_cv3d, point_ca3d\), got 'kf'",
    ),
    (
        "ukf block on an ekf",
        [(_PROCESS, _PROCESS + "      @@ukf: {alpha: 0.5}\n")],
        "parameters.filters.ekf.ukf",
        r"expected no ukf block: it applies to type ukf, got type 'ekf'",
    ),
    (
        "two_d on a planar model",
        [(_PROCESS, _PROCESS + "      two_d: @@true\n")],
        "parameters.filters.ekf.two_d",
        r"expected false: two_d constrains a 3D motion model, and planar_imu is planar, got true",
    ),
    # ---- hosts, nodes, topics, transport, security
    (
        "undeclared host",
        [(_ODOM_CONSUMERS, _ODOM_CONSUMERS + "      host: @@robot\n")],
        "topology.sensors.odom.host",
        r"expected a host declared under hosts \(localhost\), got 'robot'",
    ),
    (
        "misspelt host",
        [
            (_VERSION, "version: 1\nhosts: {lab-pc: {address: 10.0.0.2}}\n"),
            (_FILTERS, "    ekf: {host: @@lab_pc}\n"),
        ],
        "topology.filters.ekf.host",
        r"expected a host declared under hosts \(localhost, lab-pc\), got 'lab_pc', did you "
        r"mean 'lab-pc'\?",
    ),
    (
        "node on two hosts",
        [
            (_VERSION, "version: 1\nhosts: {robot: {address: 10.0.0.2}}\n"),
            (_ODOM_CONSUMERS, _ODOM_CONSUMERS + "      host: robot\n      node: @@imu0\n"),
        ],
        "topology.sensors.odom.node",
        r"expected host 'localhost' for node 'imu0' \(a node is one process; sensor 'imu0' runs "
        r"it there\), got 'robot'",
    ),
    (
        "topic used twice",
        [(_ODOM_CONSUMERS, _ODOM_CONSUMERS + "      topic: @@imu0/gyro\n")],
        "topology.sensors.odom.topic",
        r"expected a topic of its own, got 'imu0/gyro' used by sensor 'imu0'",
    ),
    (
        "ipc across hosts",
        [
            (
                _VERSION,
                "version: 1\nhosts: {robot: {address: 10.0.0.2}}\ntransport: {kind: @@ipc}\n",
            ),
            (_ODOM_CONSUMERS, _ODOM_CONSUMERS + "      host: robot\n"),
        ],
        "transport.kind",
        r"expected tcp: sensors and filters run on hosts localhost, robot, and ipc works within "
        r"one host, got 'ipc'",
    ),
    (
        "inproc with several nodes",
        [(_VERSION, "version: 1\ntransport: {kind: @@inproc}\n")],
        "transport.kind",
        r"expected tcp or ipc: inproc works within one process, got 3 nodes \(ekf, imu0, odom\)",
    ),
    (
        "security rule for an unknown topic",
        [(_VERSION, "version: 1\nsecurity: {allow: {@@imu/gyro: [imu0]}}\n")],
        "security.allow.imu/gyro",
        r"expected a topic of this configuration \(imu0/gyro, imu0/accel, odom, ekf\), got "
        r"'imu/gyro', did you mean 'imu0/gyro'\?",
    ),
    (
        "security rule for an unknown node",
        [(_VERSION, "version: 1\nsecurity: {allow: {odom: [@@odometry]}}\n")],
        "security.allow.odom[0]",
        r"expected a node of this configuration \(ekf, imu0, odom\), got 'odometry', did you "
        r"mean 'odom'\?",
    ),
    (
        "extends of the wrong type",
        [(_VERSION, "version: 1\nextends: @@3\n")],
        "extends",
        r"expected a file name or a list of file names, got 3",
    ),
    (
        "wrong schema version",
        [(_VERSION, "version: @@2\n")],
        "version",
        r"expected one of 1, got 2",
    ),
]


@pytest.mark.parametrize(
    ("changes", "path", "message"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_one_mistake_one_exact_problem(changes: list[Change], path: str, message: str) -> None:
    text, line, column = locate(edit(BASE, *changes))
    problems = problems_of_text(text)
    assert len(problems) == 1, problems
    prefix = f"robot.yaml:{line}:{column}: {path}: "
    assert problems[0].startswith(prefix), (problems[0], prefix)
    assert re.fullmatch(message, problems[0][len(prefix) :]), problems[0]


def test_base_is_valid() -> None:
    config = load_config_text(BASE, "robot.yaml")
    assert config.sensor_names == ("imu0", "odom")


def test_case_count() -> None:
    assert len(CASES) >= 25
    assert len({c[0] for c in CASES}) == len(CASES)


# ---- problems without a key path, and several at once


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (
            edit(BASE, (_IMU_CONSUMERS, "      consumers: {ekf: input\n")),
            "robot.yaml:7:9: invalid YAML: expected ',' or '}', but got ':' (while parsing a "
            "flow mapping started at 6:18)",
        ),
        ("a: b: c\n", "robot.yaml:1:5: invalid YAML: mapping values are not allowed here"),
        ("- a\n- b\n", "robot.yaml:1:1: expected a mapping at the top of the file, got a list"),
        ("---\na: 1\n---\nb: 2\n", None),
    ],
    ids=["unclosed flow mapping", "mapping in a plain value", "list at the top", "two documents"],
)
def test_bad_yaml_syntax_gives_file_line_col(text: str, expected: str | None) -> None:
    problems = problems_of_text(text)
    assert len(problems) == 1, problems
    if expected is None:
        assert re.match(r"robot\.yaml:3:1: invalid YAML: .*single document", problems[0])
    else:
        assert problems[0] == expected


def test_empty_file_misses_both_parts() -> None:
    assert problems_of_text("") == [
        "robot.yaml:1:1: topology: missing required option (expected: mapping)",
        "robot.yaml:1:1: parameters: missing required option (expected: mapping)",
    ]


def test_several_errors_reported_at_once_in_file_order() -> None:
    text = edit(
        BASE,
        (_IMU_RATE, "      rate_hz: -100\n"),
        ("      mask: [yaw_rate, ax, ay]\n", "      mask: [yaw_rate, ax, ayy]\n"),
        (_ODOM_CONSUMERS, "      consumers: {ekf: measurement, ekff: measurement}\n"),
        (_ODOM_RATE, "      rate_hx: 50\n"),
        (_PROCESS, "      process_noise: {diagonal: [1, 1, 1]}\n"),
        (_VERSION, "version: 1\ntransport: {kind: udp}\n"),
    )
    assert problems_of_text(text) == [
        "robot.yaml:2:19: transport.kind: expected one of 'tcp', 'ipc' or 'inproc', got 'udp'",
        "robot.yaml:10:37: topology.sensors.odom.consumers.ekff: expected a filter declared "
        "under topology.filters (ekf), got 'ekff', did you mean 'ekf'?",
        "robot.yaml:16:16: parameters.sensors.imu0.rate_hz: expected a positive number, got -100",
        "robot.yaml:18:28: parameters.sensors.imu0.mask[2]: expected a component of imu "
        "(roll_rate, pitch_rate, yaw_rate, ax, ay, az), got 'ayy', did you mean 'ay'?",
        "robot.yaml:20:5: parameters.sensors.odom.rate_hz: missing required option (expected: "
        "number > 0)",
        "robot.yaml:21:7: parameters.sensors.odom.rate_hx: unknown option, did you mean 'rate_hz'?",
        "robot.yaml:27:23: parameters.filters.ekf.process_noise.diagonal: expected 8 values, one "
        "per state of planar_imu (x, y, vx, vy, yaw, b_accx, b_accy, b_r), got 3",
    ]


def test_misspelt_sensor_is_reported_on_both_sides() -> None:
    text = edit(BASE, ("    odom:\n" + _ODOM_RATE, "    odon:\n" + _ODOM_RATE))
    assert problems_of_text(text) == [
        "robot.yaml:7:5: topology.sensors.odom: sensor has no parameters: expected "
        "parameters.sensors.odom, got none",
        "robot.yaml:19:5: parameters.sensors.odon: sensor is not in the topology: expected a "
        "sensor declared under topology.sensors (imu0, odom), got 'odon', did you mean 'odom'?",
    ]


def test_every_duplicate_key_is_reported() -> None:
    text = edit(
        BASE,
        (_IMU_RATE, "      rate_hz: 100\n      rate_hz: 200\n"),
        (_ODOM_RATE, "      rate_hz: 50\n      rate_hz: 60\n"),
    )
    problems = problems_of_text(text)
    assert [p.split(": ")[0:2] for p in problems] == [
        ["robot.yaml:16:7", "parameters.sensors.imu0.rate_hz"],
        ["robot.yaml:22:7", "parameters.sensors.odom.rate_hz"],
    ]


def test_a_bad_sensor_entry_does_not_hide_its_other_problems() -> None:
    # rate_hz is invalid, so the entry fails as a whole; the mask is still checked
    text = edit(
        BASE,
        (_IMU_RATE, "      rate_hz: fast\n"),
        ("      mask: [yaw_rate, ax, ay]\n", "      mask: [yaw_rate, ax, ayy]\n"),
    )
    problems = problems_of_text(text)
    assert len(problems) == 2
    assert "rate_hz: expected a number" in problems[0]
    assert "mask[2]: expected a component of imu" in problems[1]


# ---- extends


def _write(directory: Path, name: str, text: str) -> Path:
    path = directory / name
    path.write_text(text, encoding="utf-8")
    return path


def test_extends_missing_file(tmp_path: Path) -> None:
    top = _write(tmp_path, "robot.yaml", "extends: [base.yaml]\n" + BASE)
    assert problems_of_file(top) == [
        f"{top}:1:11: extends[0]: expected an existing file, got 'base.yaml' (no file "
        f"{tmp_path / 'base.yaml'})"
    ]


def test_extends_cycle(tmp_path: Path) -> None:
    _write(tmp_path, "a.yaml", "extends: b.yaml\n" + BASE)
    _write(tmp_path, "b.yaml", "version: 1\nextends: c.yaml\n")
    _write(tmp_path, "c.yaml", "\nextends: [a.yaml]\n")
    problems = problems_of_file(tmp_path / "a.yaml")
    a, b, c = (str(tmp_path / n) for n in ("a.yaml", "b.yaml", "c.yaml"))
    assert problems == [
        f"{c}:2:11: extends[0]: expected no cycle of extends, got {a} -> {b} -> {c} -> {a}"
    ]


def test_self_extension_is_a_cycle(tmp_path: Path) -> None:
    top = _write(tmp_path, "robot.yaml", "extends: robot.yaml\n" + BASE)
    assert problems_of_file(top) == [
        f"{top}:1:10: extends: expected no cycle of extends, got {top} -> {top}"
    ]


def test_error_inside_extended_file_points_to_that_file(tmp_path: Path) -> None:
    (tmp_path / "common").mkdir()
    base_text, line, column = locate(edit(BASE, (_IMU_RATE, "      rate_hz: @@-5\n")))
    _write(tmp_path / "common", "base.yaml", base_text)
    top = _write(
        tmp_path,
        "robot.yaml",
        "extends: common/base.yaml\nparameters:\n  sensors:\n    odom: {rate_hz: -1}\n",
    )
    assert problems_of_file(top) == [
        f"{top}:4:21: parameters.sensors.odom.rate_hz: expected a positive number, got -1",
        f"{tmp_path / 'common' / 'base.yaml'}:{line}:{column}: parameters.sensors.imu0.rate_hz: "
        "expected a positive number, got -5",
    ]


def test_relative_names_of_bases_follow_the_given_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "deploy").mkdir()
    _write(tmp_path, "base.yaml", "version: 1\nbogus: 1\n")
    _write(tmp_path / "deploy", "lab.yaml", "extends: ../base.yaml\n" + BASE.replace(_VERSION, ""))
    monkeypatch.chdir(tmp_path)
    assert problems_of_file(Path("deploy/lab.yaml")) == [
        "base.yaml:2:1: bogus: unknown option, expected one of version, extends, system, "
        "directory, transport, security, hosts, topology, parameters"
    ]


def test_syntax_error_in_base_stops_validation(tmp_path: Path) -> None:
    _write(tmp_path, "base.yaml", "parameters: [\n")
    top = _write(tmp_path, "robot.yaml", "extends: base.yaml\ntopology: {sensors: {}}\n")
    problems = problems_of_file(top)
    assert len(problems) == 1
    assert problems[0].startswith(f"{tmp_path / 'base.yaml'}:2:1: invalid YAML: ")
