"""robot_localization parameter files -> Vind configurations.

:func:`convert_robot_localization` reads the parameters of robot_localization's state
estimation nodes (``ekf_localization_node`` / ``ukf_localization_node``; ROS 1 style: the
parameters at the top of the file or under the node's name; ROS 2 style: under
``<node>: ros__parameters:``, ``/**`` included) and writes the equivalent Vind configuration:
one filter per node, on Vind's ``omni3d`` model (robot_localization's 15-state
omnidirectional model, same state order), every sensor a measurement fused with each message's
own covariance, as robot_localization fuses it.

How the inputs map (``N`` is the input's number; the 15-element ``_config`` vector is
x y z, roll pitch yaw, vx vy vz, vroll vpitch vyaw, ax ay az):

=================================  ==============================================================
robot_localization                 Vind
=================================  ==============================================================
``odomN`` (nav_msgs/Odometry)      the pose part -> a ``Pose3D`` sensor ``odomN_pose`` (replay
                                   part ``pose``), the twist part -> ``Twist3D`` ``odomN_twist``
                                   (part ``twist``); a sensor whose other part is unused keeps
                                   the name ``odomN``
``poseN`` / ``twistN``             ``Pose3D`` / ``Twist3D``
``imuN`` (sensor_msgs/Imu)         rates and accelerations -> an ``imu`` sensor ``imuN``;
                                   orientation -> ``Pose3D`` ``imuN_orientation`` (part
                                   ``orientation``)
``_differential``, ``_relative``   ``differential``, ``relative`` of the pose sensors
``_*rejection_threshold`` t        ``mahalanobis_threshold`` t² (robot_localization compares the
                                   squared Mahalanobis distance with t²; Vind's threshold is on
                                   the NIS, that squared distance)
``_remove_gravitational_acc...``   ``remove_gravity``
``frequency``                      ``output_rate_hz``
``sensor_timeout``                 every sensor's ``timeout_s``
``two_d_mode``                     ``two_d`` (z, roll, pitch and their rates dropped from masks)
``process_noise_covariance``       ``process_noise`` (225 values: the matrix; 15: its diagonal)
``initial_estimate_covariance``    ``initial_covariance``
``initial_state``                  ``initial_state``
``world_frame``, ``base_link...``  ``frames.world``, ``frames.body``
``predict_to_current_time``        ``predict_to_now``
``smooth_lagged_data`` +           ``lag_window_s`` = ``history_length`` (0 without smoothing:
``history_length``                 robot_localization then drops measurements older than its
                                   last update)
``alpha``, ``beta``, ``kappa``     ``ukf`` parameters
``gravitational_acceleration``     ``gravity_m_s2``
=================================  ==============================================================

What cannot be carried over is named, with the reason, in :attr:`Conversion.dropped`, and
written as a comment at the top of the file: the queue sizes, control input, dynamic process
noise, tf publishing and the other ROS-only settings. Two things a robot_localization file
does not hold and a Vind file needs are asked for by the caller, and named in
:attr:`Conversion.assumptions` when not given: each sensor's mounting (robot_localization looks
it up in tf at run time) and its nominal rate.
"""

from __future__ import annotations

import re
import textwrap
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from vind.config.loader import load_config_text
from vind.config.options import inline_yaml
from vind.config.rl_params import (
    _DEFAULT_FREQUENCY,
    _DEFAULT_P0,
    _DEFAULT_Q,
    _DROPPED_FILTER,
    _DROPPED_SENSOR,
    _IMU,
    _N,
    _NAVSAT_KEYS,
    _POSE,
    _SENSOR_KEY,
    _SENSOR_PARAM,
    _TWIST,
    _TWO_D_OFF,
    RL_STATES,
    Mount,
    _bool,
    _config_vector,
    _is_filter_params,
    _name,
    _nodes,
    _number,
    _Problems,
    _Sensor,
    _topic,
    _vector,
    parse_mount,
    parse_rate,
)
from vind.config.source import config_error, parse_text
from vind.config.text import KeyPath, show

__all__ = [
    "RL_STATES",
    "Conversion",
    "Mount",
    "convert_robot_localization",
    "parse_mount",
    "parse_rate",
]


@dataclass
class Conversion:
    """The result of a conversion.

    Attributes:
        text: the Vind configuration (YAML, commented), validated by the loader.
        filters: the filters written: Vind name -> the robot_localization node it came from.
        carried: robot_localization parameter -> where it went in the Vind file.
        dropped: (parameter, reason) of everything not carried over.
        assumptions: what the file had to assume (no mounting, no rate given).
    """

    text: str
    filters: dict[str, str] = field(default_factory=dict)
    carried: dict[str, str] = field(default_factory=dict)
    dropped: list[tuple[str, str]] = field(default_factory=list)
    assumptions: list[str] = field(default_factory=list)


class _NodeConverter:
    def __init__(
        self,
        node: str,
        path: KeyPath,
        params: dict[str, Any],
        problems: _Problems,
        conv: Conversion,
        mounts: Mapping[str, Mount],
        rates: Mapping[str, float],
        filter_type: str | None,
        prefix: str,
    ) -> None:
        self.node = node
        self.path = path
        self.params = params
        self.p = problems
        self.conv = conv
        self.mounts = mounts
        self.rates = rates
        self.filter_type = filter_type
        self.prefix = prefix
        self.used: set[str] = set()
        self.sensors: list[_Sensor] = []
        self.filter_name = _name(node)
        self.sensor_timeout: float | None = None

    def key(self, k: str) -> str:
        # node.parameter, as ROS 2 names a parameter (ros__parameters is only the file's
        # nesting); a flat ROS 1 file's parameters by their own name
        return f"{self.node}.{k}" if self.path else k

    def carry(self, k: str, where: str) -> None:
        self.used.add(k)
        self.conv.carried[self.key(k)] = where

    def drop(self, k: str, reason: str) -> None:
        self.used.add(k)
        self.conv.dropped.append((self.key(k), reason))

    # -- sensors ------------------------------------------------------------------------------

    def convert_sensors(self, two_d: bool) -> None:
        inputs = sorted(
            (m.group(1), int(m.group(2)), k)
            for k in self.params
            if (m := _SENSOR_KEY.match(str(k)))
        )
        order = {"odom": 0, "pose": 1, "twist": 2, "imu": 3}
        # robot_localization reads its inputs by type, then by number
        inputs.sort(key=lambda t: (order[t[0]], t[1]))
        for kind, _, rl in inputs:
            topic = self.params[rl]
            if not isinstance(topic, str) or not topic:
                self.p.add((*self.path, rl), f"expected the input's topic name, got {show(topic)}")
                self.used.add(rl)
                continue
            self.used.add(rl)
            self.carry(rl, f"driver.options.topic of the sensors from {rl}")
            config = _config_vector(self.params, f"{rl}_config", self.p, self.path)
            self.used.add(f"{rl}_config")
            selected = {i for i, on in enumerate(config) if on}
            if two_d and selected & _TWO_D_OFF:
                names = ", ".join(RL_STATES[i] for i in sorted(selected & _TWO_D_OFF))
                self.conv.dropped.append(
                    (
                        self.key(f"{rl}_config"),
                        f"{names}: two_d_mode ignores them (as robot_localization does)",
                    )
                )
                selected -= _TWO_D_OFF
            self._sensor(kind, rl, _topic(topic), selected)
        for k in list(self.params):
            m = _SENSOR_PARAM.match(str(k))
            if m and f"{m.group(1)}{m.group(2)}" not in self.params and k not in self.used:
                self.drop(k, f"no input {m.group(1)}{m.group(2)} is declared in this node")

    def _sensor(self, kind: str, rl: str, topic: str, selected: set[int]) -> None:
        def comps(table: Mapping[int, str]) -> list[str]:
            return [table[i] for i in sorted(selected) if i in table]

        made: list[
            tuple[str, str, str | None, list[str], str]
        ] = []  # name, message, part, mask, what
        ignored: list[int] = []
        if kind == "odom":
            pose, twist = comps(_POSE), comps(_TWIST)
            both = bool(pose) and bool(twist)
            if pose:
                made.append((f"{rl}_pose" if both else rl, "Pose3D", "pose", pose, "pose"))
            if twist:
                made.append((f"{rl}_twist" if both else rl, "Twist3D", "twist", twist, "twist"))
            ignored = [i for i in selected if i >= 12]
            why = "an Odometry message carries no acceleration"
        elif kind == "pose":
            if comps(_POSE):
                made.append((rl, "Pose3D", "pose", comps(_POSE), "pose"))
            ignored = [i for i in selected if i >= 6]
            why = "a PoseWithCovarianceStamped carries only a pose"
        elif kind == "twist":
            if comps(_TWIST):
                made.append((rl, "Twist3D", "twist", comps(_TWIST), "twist"))
            ignored = [i for i in selected if i not in _TWIST]
            why = "a TwistWithCovarianceStamped carries only a twist"
        else:  # imu
            rates = comps(_IMU)
            orientation = [c for c in comps(_POSE) if c in ("roll", "pitch", "yaw")]
            if rates:
                made.append((rl, "imu", None, rates, "imu"))
            if orientation:
                made.append(
                    (f"{rl}_orientation", "Pose3D", "orientation", orientation, "orientation")
                )
            ignored = [i for i in selected if i in (0, 1, 2, 6, 7, 8)]
            why = "an Imu message carries no position or linear velocity"
        if ignored:
            names = ", ".join(RL_STATES[i] for i in sorted(ignored))
            self.conv.dropped.append((self.key(f"{rl}_config"), f"{names}: {why}"))
        if not made:
            self.conv.dropped.append(
                (self.key(rl), "its _config selects nothing this message carries: no sensor")
            )
        differential = _bool(self.params, f"{rl}_differential", False, self.p, self.path)
        relative = _bool(self.params, f"{rl}_relative", False, self.p, self.path)
        for suffix in ("differential", "relative"):
            if f"{rl}_{suffix}" in self.params:
                self.used.add(f"{rl}_{suffix}")
        if differential and relative:
            self.conv.dropped.append(
                (
                    self.key(f"{rl}_relative"),
                    "Vind takes differential or relative, not both: kept differential",
                )
            )
            relative = False
        thresholds = {
            "pose": _number(self.params, f"{rl}_pose_rejection_threshold", None, self.p, self.path),
            "twist": _number(
                self.params, f"{rl}_twist_rejection_threshold", None, self.p, self.path
            ),
            "accel": _number(
                self.params,
                f"{rl}_linear_acceleration_rejection_threshold",
                None,
                self.p,
                self.path,
            ),
        }
        if kind in ("pose", "twist"):
            plain = _number(self.params, f"{rl}_rejection_threshold", None, self.p, self.path)
            thresholds[kind] = plain
            self.used.add(f"{rl}_rejection_threshold")
        for what in ("pose", "twist"):
            self.used.add(f"{rl}_{what}_rejection_threshold")
        self.used.add(f"{rl}_linear_acceleration_rejection_threshold")
        remove_gravity = _bool(
            self.params, f"{rl}_remove_gravitational_acceleration", False, self.p, self.path
        )
        timeout = self.sensor_timeout
        names = ", ".join(f"{self.prefix}{m[0]}" for m in made)
        present = [k for k in self.params if str(k).startswith(f"{rl}_")]
        for k in present:
            suffix = str(k)[len(rl) + 1 :]
            if suffix == "config":
                self.carry(k, f"mask of {names}")
            elif suffix in ("differential", "relative") and k not in dict(self.conv.dropped):
                self.carry(k, f"{suffix} of the pose sensors ({names})")
            elif suffix.endswith("rejection_threshold"):
                self.carry(k, f"mahalanobis_threshold (squared) of {names}")
        for name, message, part, mask, what in made:
            full = f"{self.prefix}{name}"
            s = _Sensor(full, message, topic, part, mask, rl)
            if what in ("pose", "orientation"):
                s.differential, s.relative = differential, relative
                s.threshold = thresholds["pose"]
            elif what == "twist":
                s.threshold = thresholds["twist"]
            else:  # imu: one gate for the rates and the accelerations
                gyro = any(c.endswith("_rate") for c in mask)
                accel = any(c in ("ax", "ay", "az") for c in mask)
                given = [
                    t
                    for t, used in ((thresholds["twist"], gyro), (thresholds["accel"], accel))
                    if used and t is not None
                ]
                if given:
                    s.threshold = min(given)
                    if len(set(given)) > 1:
                        self.conv.dropped.append(
                            (
                                self.key(f"{rl}_twist_rejection_threshold"),
                                "Vind gates an imu "
                                "sensor's rates and accelerations with one threshold: the smaller "
                                f"({min(given):g}) applies to both",
                            )
                        )
                s.remove_gravity = remove_gravity
                if f"{rl}_remove_gravitational_acceleration" in self.params:
                    self.carry(f"{rl}_remove_gravitational_acceleration", f"{full}.remove_gravity")
            if what in ("twist", "imu") and (differential or relative):
                self.conv.dropped.append(
                    (
                        self.key(f"{rl}_differential" if differential else f"{rl}_relative"),
                        f"no effect on {full}'s velocities (as in robot_localization)",
                    )
                )
            s.mount = self.mounts.get(rl) or self.mounts.get(name)
            s.rate_hz = self.rates.get(rl) or self.rates.get(name)
            s.timeout_s = timeout
            self.sensors.append(s)
        if kind != "imu" and f"{rl}_remove_gravitational_acceleration" in self.params:
            self.drop(f"{rl}_remove_gravitational_acceleration", "applies to imu inputs only")
        for suffix, reason in _DROPPED_SENSOR.items():
            if f"{rl}_{suffix}" in self.params:
                self.drop(f"{rl}_{suffix}", reason)

    # -- the filter ---------------------------------------------------------------------------

    def convert(self) -> list[str]:
        pr, p, path = self.params, self.p, self.path
        frequency = _number(pr, "frequency", _DEFAULT_FREQUENCY, p, path) or _DEFAULT_FREQUENCY
        if frequency <= 0:
            p.add((*path, "frequency"), f"expected a positive number, got {show(pr['frequency'])}")
            frequency = _DEFAULT_FREQUENCY
        self.sensor_timeout = _number(pr, "sensor_timeout", 1.0 / frequency, p, path)
        if self.sensor_timeout is not None and self.sensor_timeout <= 0:
            p.add(
                (*path, "sensor_timeout"),
                f"expected a positive number, got {show(pr['sensor_timeout'])}",
            )
            self.sensor_timeout = 1.0 / frequency
        two_d = _bool(pr, "two_d_mode", False, p, path)
        name = self.filter_name
        self.convert_sensors(two_d)
        for k, where in (
            ("frequency", f"filters.{name}.output_rate_hz"),
            ("sensor_timeout", "every sensor's timeout_s"),
            ("two_d_mode", f"filters.{name}.two_d"),
        ):
            if k in pr:
                self.carry(k, where)
        # the filter type
        ftype = self.filter_type
        if ftype is None:
            declared = pr.get("filter_type")
            if isinstance(declared, str) and declared.lower() in ("ekf", "ukf"):
                ftype = declared.lower()
            elif declared is not None:
                p.add(
                    (*path, "filter_type"),
                    f"expected ekf or ukf (robot_localization's filters), got {show(declared)}",
                )
                ftype = "ekf"
            elif "ukf" in self.node.lower() or any(k in pr for k in ("alpha", "beta", "kappa")):
                ftype = "ukf"
            else:
                ftype = "ekf"
                self.conv.assumptions.append(
                    f"{name}: the file does not say ekf or ukf (the node's executable does): "
                    "wrote an EKF (--type ukf for the UKF)"
                )
        if "filter_type" in pr:
            self.carry("filter_type", f"filters.{name}.type")
        # matrices
        q = self._matrix("process_noise_covariance", f"filters.{name}.process_noise")
        p0 = self._matrix("initial_estimate_covariance", f"filters.{name}.initial_covariance")
        x0 = _vector(pr, "initial_state", (_N,), p, path)
        if "initial_state" in pr:
            self.carry("initial_state", f"filters.{name}.initial_state")
        # frames
        odom = pr.get("odom_frame", "odom")
        world = pr.get("world_frame", odom)
        body = pr.get("base_link_frame", "base_link")
        for k in ("odom_frame", "map_frame", "world_frame", "base_link_frame"):
            if k in pr:
                self.carry(
                    k,
                    f"filters.{name}.frames"
                    if k in ("world_frame", "base_link_frame", "odom_frame")
                    else "(read to name the world frame)",
                )
        predict = _bool(pr, "predict_to_current_time", False, p, path)
        if "predict_to_current_time" in pr:
            self.carry("predict_to_current_time", f"filters.{name}.predict_to_now")
        smooth = _bool(pr, "smooth_lagged_data", False, p, path)
        history = _number(pr, "history_length", 0.0, p, path) or 0.0
        lag = history if smooth else 0.0
        if "smooth_lagged_data" in pr:
            self.carry("smooth_lagged_data", f"filters.{name}.lag_window_s")
        if "history_length" in pr:
            if smooth:
                self.carry("history_length", f"filters.{name}.lag_window_s")
            else:
                self.drop("history_length", "used only with smooth_lagged_data: true")
        gravity = _number(pr, "gravitational_acceleration", None, p, path)
        if gravity is not None:
            self.carry("gravitational_acceleration", f"filters.{name}.gravity_m_s2")
        ukf: dict[str, float] = {}
        for k, default in (("alpha", 1e-3), ("kappa", 0.0), ("beta", 2.0)):
            if k in pr:
                v = _number(pr, k, default, p, path)
                ukf[k] = default if v is None else v
                if ftype == "ukf":
                    self.carry(k, f"filters.{name}.ukf.{k}")
                else:
                    self.drop(k, "a UKF parameter, and this is an EKF")
        # everything else
        for k in pr:
            if k in self.used:
                continue
            reason = _DROPPED_FILTER.get(str(k))
            if reason == "":
                self.used.add(k)
                continue
            self.drop(k, reason or "not a robot_localization filter parameter this converter knows")
        return self._filter_lines(
            name,
            ftype,
            two_d,
            frequency,
            q,
            p0,
            x0,
            str(world),
            str(body),
            predict,
            lag,
            gravity,
            ukf,
        )

    def _matrix(self, key: str, where: str) -> tuple[str, list[float] | list[list[float]]]:
        values = _vector(self.params, key, (_N, _N * _N), self.p, self.path)
        if key in self.params:
            self.carry(key, where)
        if values is None:
            default = list(_DEFAULT_Q) if key == "process_noise_covariance" else [_DEFAULT_P0] * _N
            self.conv.assumptions.append(
                f"{self.filter_name}: no {key}: robot_localization's default written"
            )
            return "diagonal", default
        if len(values) == _N:
            return "diagonal", values
        rows = [values[i * _N : (i + 1) * _N] for i in range(_N)]
        off = any(rows[i][j] != 0.0 for i in range(_N) for j in range(_N) if i != j)
        if not off:
            return "diagonal", [rows[i][i] for i in range(_N)]
        return "covariance", rows

    def _filter_lines(
        self,
        name: str,
        ftype: str,
        two_d: bool,
        frequency: float,
        q: tuple[str, Any],
        p0: tuple[str, Any],
        x0: list[float] | None,
        world: str,
        body: str,
        predict: bool,
        lag: float,
        gravity: float | None,
        ukf: Mapping[str, float],
    ) -> list[str]:
        lines = [
            f"    {name}:   # from robot_localization node {self.node}",
            f"      type: {ftype}",
            "      motion_model: omni3d   # robot_localization's model and state order",
            f"      two_d: {'true' if two_d else 'false'}",
        ]
        for key, (form, values) in (("process_noise", q), ("initial_covariance", p0)):
            if form == "diagonal":
                lines.append(f"      {key}:")
                lines.append(f"        diagonal: {inline_yaml(values)}")
            else:
                lines.append(f"      {key}:")
                lines.append("        covariance:")
                lines.extend(f"          - {inline_yaml(row)}" for row in values)
        if x0 is not None:
            lines.append(f"      initial_state: {inline_yaml(x0)}")
        lines += [
            f"      output_rate_hz: {frequency:g}",
            f"      predict_to_now: {'true' if predict else 'false'}",
            f"      lag_window_s: {lag:g}",
            f"      frames: {{world: {world}, body: {body}}}",
        ]
        if gravity is not None:
            lines.append(f"      gravity_m_s2: {gravity:g}")
        if ftype == "ukf":
            u = {"alpha": 1e-3, "beta": 2.0, "kappa": 0.0, **ukf}
            lines.append(
                f"      ukf: {{alpha: {u['alpha']:g}, beta: {u['beta']:g}, kappa: {u['kappa']:g}}}"
            )
        return lines


def _sensor_lines(
    s: _Sensor, filter_name: str, default_rate: float, conv: Conversion
) -> tuple[str, list[str]]:
    topo = f"    {s.name}: {{message: {s.message}, consumers: {{{filter_name}: measurement}}}}"
    rate = s.rate_hz
    if rate is None:
        rate = default_rate
        note = (
            f"{s.rl}: robot_localization does not know its rate; rate_hz set to the filter's "
            f"frequency ({default_rate:g} Hz): give --rate {s.rl}=HZ"
        )
        if note not in conv.assumptions:
            conv.assumptions.append(note)
    opts = f"topic: {s.topic}" + (f", part: {s.part}" if s.part else "")
    lines = [
        f"    {s.name}:" + (f"   # from {s.rl}" if s.name != s.rl else ""),
        f"      rate_hz: {rate:g}",
        f"      driver: {{kind: replay, options: {{{opts}}}}}",
        f"      mask: [{', '.join(s.mask)}]",
        "      use_message_covariance: true",
    ]
    if s.timeout_s is not None:
        lines.append(f"      timeout_s: {s.timeout_s:g}")
    if s.differential:
        lines.append("      differential: true")
    if s.relative:
        lines.append("      relative: true")
    if s.remove_gravity:
        lines.append("      remove_gravity: true")
    if s.threshold is not None:
        lines.append(
            f"      mahalanobis_threshold: {s.threshold**2:g}   # robot_localization's "
            f"{s.threshold:g}, squared"
        )
    if s.mount is not None:
        m = s.mount
        lines.append("      extrinsic:")
        lines.append(f"        translation: {inline_yaml([m.x, m.y, m.z])}")
        lines.append(
            f"        rotation_euler_zyx_deg: {inline_yaml([m.yaw_deg, m.pitch_deg, m.roll_deg])}"
        )
    else:
        note = (
            f"{s.rl}: robot_localization takes its mounting from tf at run time; the file "
            f"assumes the sensor frame is the body frame: give --mount "
            f"{s.rl}=x,y,z,yaw,pitch,roll if it is not"
        )
        if note not in conv.assumptions:
            conv.assumptions.append(note)
    return topo, lines


def _comment(text: str) -> list[str]:
    return textwrap.wrap(text, 96, initial_indent="#   ", subsequent_indent="#       ")


def convert_robot_localization(
    text: str,
    name: str = "<params>",
    *,
    filter_type: str | None = None,
    mounts: Mapping[str, Mount] | None = None,
    rates: Mapping[str, float] | None = None,
    system_name: str | None = None,
) -> Conversion:
    """Convert a robot_localization parameter file's text into a Vind configuration.

    Args:
        text: the parameter file (YAML).
        name: its name in messages and in the written file's header.
        filter_type: ``ekf`` or ``ukf`` for every filter (default: the file's ``filter_type``,
            else ``ukf`` for a node named ``*ukf*`` or given ``alpha``/``beta``/``kappa``,
            else ``ekf``).
        mounts: per robot_localization input (``imu0``) its mounting on the body.
        rates: per input its nominal rate (Hz).
        system_name: the Vind system's name (default: from the file name).

    Raises:
        ConfigError: the file is no YAML, holds no robot_localization filter node, or a
            parameter has the wrong type or size (each with file:line:col).
    """
    doc, parse_problems = parse_text(text, name)
    if parse_problems or doc.broken:
        raise config_error([str(q) for q in parse_problems] or [f"{name}: cannot be read"])
    problems = _Problems(doc)
    stem = re.sub(r"\.ya?ml$", "", name.rsplit("/", 1)[-1])
    nodes, other = _nodes(doc, problems, _name(stem) or "ekf")
    conv = Conversion("")
    conv.dropped.extend((key, "not a node's parameters") for key in other)
    filter_nodes = [n for n in nodes if _is_filter_params(n[2])]
    converters: list[_NodeConverter] = []
    for node, path, params in nodes:
        if not _is_filter_params(params):
            reason = "not a robot_localization filter node"
            if "navsat" in node or set(params) & _NAVSAT_KEYS:
                reason += (
                    "; navsat_transform's work (fixes -> local positions) is Vind's gnss producer: "
                    "a Pose3D sensor with producer: gnss and a datum"
                )
            conv.dropped.append((node, reason))
            continue
        prefix = "" if len(filter_nodes) == 1 else f"{_name(node)}_"
        converters.append(
            _NodeConverter(
                node, path, params, problems, conv, mounts or {}, rates or {}, filter_type, prefix
            )
        )
    if not converters:
        problems.add(
            (),
            "expected the parameters of a robot_localization filter node "
            "(frequency, odom0, imu0, ... at the top, under the node's name, or under "
            "<node>: ros__parameters:), found none",
        )
    topo: list[str] = []
    sensor_lines: list[str] = []
    filter_lines: list[str] = []
    filter_names: set[str] = set()
    for c in converters:
        lines = c.convert()
        if c.filter_name in filter_names:
            problems.add(c.path, f"two nodes convert to the filter name {c.filter_name!r}")
        filter_names.add(c.filter_name)
        conv.filters[c.filter_name] = c.node
        filter_lines.extend(lines)
        frequency = (
            _number(c.params, "frequency", _DEFAULT_FREQUENCY, problems, c.path)
            or _DEFAULT_FREQUENCY
        )
        for s in c.sensors:
            t, ls = _sensor_lines(s, c.filter_name, frequency, conv)
            topo.append(t)
            sensor_lines.extend(ls)
        if not c.sensors and not problems.lines:
            problems.add(
                c.path,
                f"node {c.node} has no input (odom0, imu0, pose0, twist0, ...) "
                "that selects anything: a filter needs at least one sensor",
            )
    known = {s.rl for c in converters for s in c.sensors} | {
        s.name for c in converters for s in c.sensors
    }
    for what, given in (("--mount", mounts or {}), ("--rate", rates or {})):
        for key in given:
            if key not in known:
                problems.lines.append(
                    f"{name}: {what} {key}: expected one of the inputs "
                    f"{', '.join(sorted(known)) or '(none)'}, got {key!r}"
                )
    if problems.lines:
        raise config_error(problems.lines, "robot_localization parameters")
    header = [
        f"# Converted from robot_localization parameters {name} by",
        "# `vind config from-robot-localization`. Every input is a measurement fused with each",
        "# message's own covariance (use_message_covariance), as robot_localization fuses it.",
    ]
    if conv.dropped:
        header.append("#")
        header.append("# Not carried over:")
        for param, reason in conv.dropped:
            header.extend(_comment(f"{param}: {reason}"))
    if conv.assumptions:
        header.append("#")
        header.append("# Assumed (check these):")
        for a in conv.assumptions:
            header.extend(_comment(a))
    sys_name = _name(system_name or stem)
    body = [
        "version: 1",
        f"system: {{name: {sys_name}, description: "
        f"{inline_yaml(f'converted from robot_localization {name}')}}}",
        "",
        "topology:",
        "  sensors:",
        *topo,
        "  filters:",
        *(f"    {n}: {{}}" for n in conv.filters),
        "",
        "parameters:",
        "  sensors:",
        *sensor_lines,
        "  filters:",
        *filter_lines,
    ]
    conv.text = "\n".join([*header, *body]) + "\n"
    load_config_text(conv.text, f"<converted {name}>")
    return conv
