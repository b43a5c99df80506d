"""Reading robot_localization parameter files: its state order, its sensor parameter names,
typed parameter reads that collect problems, and the command line's mount and rate options.
:mod:`vind.config.robot_localization` writes the Vind configuration from these."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from vind.config.fields import NAME_PATTERN
from vind.config.source import Document
from vind.config.text import KeyPath, show

__all__ = ["RL_STATES", "Mount", "parse_mount", "parse_rate"]


#: robot_localization's 15 states, in the order of its ``_config`` vectors and matrices.
RL_STATES = (
    *("x", "y", "z", "roll", "pitch", "yaw"),
    *("vx", "vy", "vz", "vroll", "vpitch", "vyaw"),
    *("ax", "ay", "az"),
)
_N = len(RL_STATES)

#: the Vind component each ``_config`` entry selects, per message part
_POSE = dict(zip(range(6), ("x", "y", "z", "roll", "pitch", "yaw"), strict=True))
_TWIST = dict(
    zip(range(6, 12), ("vx", "vy", "vz", "roll_rate", "pitch_rate", "yaw_rate"), strict=True)
)
_IMU = {**{i: c for i, c in _TWIST.items() if i >= 9}, 12: "ax", 13: "ay", 14: "az"}
#: the entries two_d_mode ignores (robot_localization sets them false)
_TWO_D_OFF = {2, 3, 4, 8, 9, 10, 14}

#: robot_localization's defaults where a file leaves a parameter out
_DEFAULT_Q = (
    *(0.05, 0.05, 0.06, 0.03, 0.03, 0.06),
    *(0.025, 0.025, 0.04, 0.01, 0.01, 0.02),
    *(0.01, 0.01, 0.015),
)
_DEFAULT_P0 = 1e-9
_DEFAULT_FREQUENCY = 30.0

#: parameters only navsat_transform_node has
_NAVSAT_KEYS = {"magnetic_declination_radians", "yaw_offset", "zero_altitude", "datum"}

_SENSOR_KEY = re.compile(r"^(odom|pose|twist|imu)(\d+)$")
_SENSOR_PARAM = re.compile(r"^(odom|pose|twist|imu)(\d+)_(.+)$")

#: filter-level parameters with no Vind counterpart, and why
_DROPPED_FILTER = {
    "use_control": "Vind's omni3d model takes no control input (cmd_vel)",
    "stamped_control": "no control input in Vind",
    "control_timeout": "no control input in Vind",
    "control_config": "no control input in Vind",
    "acceleration_limits": "no control input in Vind",
    "deceleration_limits": "no control input in Vind",
    "acceleration_gains": "no control input in Vind",
    "deceleration_gains": "no control input in Vind",
    "dynamic_process_noise_covariance": "Vind's process noise is a fixed density (Q = Qc·dt), "
    "not scaled by the velocity",
    "publish_tf": "Vind publishes estimates on its own transport, not on tf",
    "publish_acceleration": "every Vind estimate carries the whole state",
    "transform_time_offset": "no tf output in Vind",
    "transform_timeout": "no tf lookups in Vind: mountings are configured (extrinsic)",
    "print_diagnostics": "Vind's filters always publish their diagnostics",
    "debug": "no debug file in Vind",
    "debug_out_file": "no debug file in Vind",
    "permit_corrected_publication": "Vind publishes on its output grid only",
    "reset_on_time_jump": "Vind's replay and live nodes do not reset on clock jumps",
    "disabled_at_startup": "Vind filters start with their node",
    "use_sim_time": "Vind replays on the recording's stamps",
    "clear_params": "a roslaunch setting",
    "tf_prefix": "no tf in Vind",
    "filter_type": "",  # read for the filter type
    "map_frame": "",  # read for the frames
    "odom_frame": "",
}

#: per-sensor parameters with no Vind counterpart, and why
_DROPPED_SENSOR = {
    "queue_size": "Vind queues by transport high-water mark (transport.recv_hwm), not per sensor",
    "nodelay": "a ROS transport hint (TCP_NODELAY); Vind's ZeroMQ transport has none per sensor",
    "pose_use_child_frame": "Vind fuses poses in the sensor frame given by its extrinsic",
}


@dataclass(frozen=True)
class Mount:
    """A sensor's mounting on the body: translation (m), then yaw, pitch, roll (deg) - the
    order of tf's ``static_transform_publisher x y z yaw pitch roll``, in degrees."""

    x: float
    y: float
    z: float
    yaw_deg: float
    pitch_deg: float
    roll_deg: float


def parse_mount(text: str) -> tuple[str, Mount]:
    """``imu0=0,-0.3,0.52,-90,0,90`` -> (``imu0``, the mounting).

    Raises:
        ValueError: not NAME=six numbers.
    """
    name, sep, values = text.partition("=")
    parts = [p for p in re.split(r"[,\s]+", values.strip()) if p]
    try:
        numbers = [float(p) for p in parts]
    except ValueError:
        numbers = []
    if not sep or not name.strip() or len(numbers) != 6 or not all(map(math.isfinite, numbers)):
        raise ValueError(
            f"expected NAME=x,y,z,yaw,pitch,roll (m and degrees, as static_transform_publisher "
            f"in degrees), got {text!r}"
        )
    return name.strip(), Mount(*numbers)


def parse_rate(text: str) -> tuple[str, float]:
    """``odom0=50`` -> (``odom0``, 50.0).

    Raises:
        ValueError: not NAME=a positive number.
    """
    name, sep, value = text.partition("=")
    try:
        hz = float(value)
    except ValueError:
        hz = math.nan
    if not sep or not name.strip() or not (hz > 0 and math.isfinite(hz)):
        raise ValueError(f"expected INPUT=HZ with a positive rate, got {text!r}")
    return name.strip(), hz


@dataclass
class _Sensor:
    name: str
    message: str
    topic: str
    part: str | None
    mask: list[str]
    rl: str  # the robot_localization input (odom0)
    differential: bool = False
    relative: bool = False
    threshold: float | None = None
    remove_gravity: bool = False
    mount: Mount | None = None
    rate_hz: float | None = None
    timeout_s: float | None = None


class _Problems:
    """Problems of the input file, with positions."""

    def __init__(self, doc: Document) -> None:
        self.doc = doc
        self.lines: list[str] = []

    def add(self, path: KeyPath, message: str) -> None:
        # a value read twice (frequency: by the filter and by its sensors' rates) is one problem
        line = str(self.doc.problem(path, message))
        if line not in self.lines:
            self.lines.append(line)


def _is_filter_params(data: Mapping[str, Any]) -> bool:
    keys = set(data)
    if keys & _NAVSAT_KEYS:  # navsat_transform shares "frequency" with the filters
        return False
    markers = {"frequency", "two_d_mode", "process_noise_covariance", "world_frame"}
    return bool(keys & markers) or any(_SENSOR_KEY.match(str(k)) for k in keys)


def _nodes(
    doc: Document, problems: _Problems, default_name: str
) -> tuple[list[tuple[str, KeyPath, dict[str, Any]]], list[str]]:
    """(node name, key path of its parameters, parameters) of every node in the file, and the
    top-level keys that are no node's parameters."""
    data = doc.data
    if not isinstance(data, dict):
        problems.add((), f"expected a mapping of robot_localization parameters, got {show(data)}")
        return [], []
    if _is_filter_params(data):
        return [(default_name, (), data)], []
    out: list[tuple[str, KeyPath, dict[str, Any]]] = []
    other: list[str] = []
    for key, value in data.items():
        if not isinstance(value, dict):
            other.append(str(key))
            continue
        params: dict[str, Any] = value
        path: KeyPath = (key,)
        if isinstance(value.get("ros__parameters"), dict):
            params, path = value["ros__parameters"], (key, "ros__parameters")
        out.append((str(key), path, params))
    return out, other


def _bool(params: Mapping[str, Any], key: str, default: bool, p: _Problems, path: KeyPath) -> bool:
    value = params.get(key, default)
    if not isinstance(value, bool):
        p.add((*path, key), f"expected true or false, got {show(value)}")
        return default
    return value


def _number(
    params: Mapping[str, Any], key: str, default: float | None, p: _Problems, path: KeyPath
) -> float | None:
    value = params.get(key, default)
    if value is None:
        return None
    if isinstance(value, str):  # roslaunch files quote numbers at times ("0.1383")
        try:
            value = float(value)
        except ValueError:
            p.add((*path, key), f"expected a number, got {show(value)}")
            return default
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        p.add((*path, key), f"expected a number, got {show(value)}")
        return default
    return float(value)


def _vector(
    params: Mapping[str, Any], key: str, sizes: Sequence[int], p: _Problems, path: KeyPath
) -> list[float] | None:
    value = params.get(key)
    if value is None:
        return None
    if (
        not isinstance(value, list)
        or len(value) not in sizes
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        want = " or ".join(str(s) for s in sizes)
        got = f"{len(value)} values" if isinstance(value, list) else show(value)
        p.add((*path, key), f"expected a list of {want} numbers, got {got}")
        return None
    return [float(v) for v in value]


def _config_vector(params: Mapping[str, Any], key: str, p: _Problems, path: KeyPath) -> list[bool]:
    value = params.get(key)
    if value is None:
        p.add(
            (*path, key.removesuffix("_config")),
            f"{key}: expected the input's 15-element _config vector (it defaults to all false: "
            "the input would be unused), got nothing",
        )
        return [False] * _N
    if (
        not isinstance(value, list)
        or len(value) != _N
        or not all(isinstance(v, bool) for v in value)
    ):
        if isinstance(value, list) and len(value) == _N:
            # the right length: name the entry that is no boolean, and which state it is
            i = next(i for i, v in enumerate(value) if not isinstance(v, bool))
            got = f"{show(value[i])} for {RL_STATES[i]} (entry {i})"
        else:
            got = f"{len(value)} values" if isinstance(value, list) else show(value)
        p.add((*path, key), f"expected 15 booleans ({' '.join(RL_STATES)}), got {got}")
        return [False] * _N
    return list(value)


def _name(text: str) -> str:
    name = re.sub(r"[^A-Za-z0-9_\-]", "_", text).strip("_") or "filter"
    if not re.match(NAME_PATTERN, name):
        name = f"f_{name}"
    return name


def _topic(topic: str) -> str:
    # a relative ROS name resolves in the node's namespace; the usual launch puts the nodes at
    # the root, where it resolves to /name, which is what a bag records
    return topic if topic.startswith("/") else f"/{topic}"
