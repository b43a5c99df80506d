"""From a configuration to a running fusion core: filters, models and streams.

``build_fusion(config, "ekf0")`` turns the configuration's view of one filter (its motion model,
tuning, and the sensors it consumes in which role) into a :class:`FusionCore` plus the bindings
of each core stream to its transport topic and to a recording's stream, so that the live filter
node and ``vind replay`` are configured by the same code.

A ``Range`` sensor becomes one :class:`~vind.fusion.RangeStream` with a range model per
beacon (its ``producer_options.beacons``, else the beacons of the recording it is replayed
from, passed in as ``beacons``), bound like every stream to its transport topic (``Range``
messages) and to a recording's ranges (``driver.options.topic``). A Range sensor whose
``range_model`` estimates its scale or bias adds those states to the filter: the motion model
becomes an
:class:`~vind.models.Augmented` one (states ``<sensor>.range_scale``, ``<sensor>.range_bias_m``
after the base's), every stream is built against it, and the initial belief gets the
configured initial values and sigmas.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vind.config import Filter, Sensor, Stream, VindConfig
from vind.config.layouts import MESSAGE_COMPONENTS, RANGE_MESSAGE
from vind.config.schema import RangeModel
from vind.errors import ConfigError, EstimationError
from vind.filters import (
    BayesFilter,
    ExtendedKalmanFilter,
    KalmanFilter,
    UnscentedKalmanFilter,
)
from vind.fusion.core import FusionCore
from vind.fusion.streams import InputPart, InputStream, MeasurementStream, RangeStream
from vind.geometry import quat_from_rotvec
from vind.layouts import COMPONENT_KINEMATICS, MESSAGE_LAYOUTS, OUT_OF_PLANE_COMPONENTS
from vind.models import (
    Augmented,
    MeasurementModel,
    MotionModel,
    RangeMeasurement,
    measurement_class,
)
from vind.models.registry import motion_model_spec
from vind.msg import MessageKind, kind_from_name

__all__ = [
    "FusionPlan",
    "StreamBinding",
    "build_filter",
    "build_fusion",
    "build_motion_model",
    "range_recording_topic",
    "range_state_names",
]

FloatArray = NDArray[np.float64]

#: the twist a differential pose sensor becomes, component by component
_DIFFERENTIAL = {
    MessageKind.POSE2D: (MessageKind.TWIST2D, {"x": "vx", "y": "vy", "yaw": "yaw_rate"}),
    MessageKind.POSE3D: (
        MessageKind.TWIST3D,
        {
            "x": "vx",
            "y": "vy",
            "z": "vz",
            "roll": "roll_rate",
            "pitch": "pitch_rate",
            "yaw": "yaw_rate",
        },
    ),
}


@dataclass(frozen=True)
class StreamBinding:
    """Where one stream of the core comes from.

    Attributes:
        stream: the core's stream name (equal to the transport topic).
        sensor: the sensor's name.
        kind: message kind on the wire.
        topic: transport topic.
        role: ``input`` or ``measurement``.
        recording_topic: the recording topic/folder the sensor is bound to for replay
            (``driver.options.topic``, default the sensor's topic), or None.
        recording_part: which part of that recorded topic: ``gyro``, ``accel``, ``orientation``,
            ``pose``, ``twist`` (``driver.options.part``, default from the message type);
            ``range`` for a Range sensor: the recording's ranges of that name.
    """

    stream: str
    sensor: str
    kind: MessageKind
    topic: str
    role: str
    recording_topic: str | None
    recording_part: str


@dataclass(frozen=True)
class FusionPlan:
    """A filter ready to run: its core, its stream bindings and its output settings.

    ``bindings`` are the streams that arrive as messages, live or replayed (a Range sensor's
    stream among them, bound to its ``Range`` topic and to a recording's ranges).
    """

    name: str
    core: FusionCore
    bindings: tuple[StreamBinding, ...]
    output_rate_hz: float
    predict_to_now: bool
    publish_on_update: bool
    world_frame: str
    body_frame: str
    topic: str


def build_filter(f: Filter) -> BayesFilter:
    """The filter object of a configured filter (KF, EKF or UKF)."""
    kind = f.params.type
    if kind == "ekf":
        return ExtendedKalmanFilter()
    if kind == "ukf":
        u = f.params.ukf
        return UnscentedKalmanFilter(alpha=u.alpha, beta=u.beta, kappa=u.kappa)
    return KalmanFilter()


#: constructor parameters a motion model may take, filled from the IMU its filter is driven by
_IMU_PARAMETERS = {
    "accel_noise_density": "accel_noise_density",
    "gyro_noise_density": "gyro_noise_density",
    "accel_bias_random_walk": "accel_random_walk",
    "gyro_bias_random_walk": "gyro_random_walk",
}


def build_motion_model(f: Filter, config: VindConfig) -> MotionModel:
    """The motion model of a configured filter, from the registry's spec of its name.

    Each parameter the model's constructor takes is filled from the filter's configuration:
    ``Qc`` from ``process_noise``, ``two_d`` and ``gravity_m_s2`` from the options of those
    names, and IMU noise densities (a model that builds its process noise from them, as
    ``imu3d`` does) from the filter's first input sensor's ``imu`` parameters.
    """
    p = f.params
    try:
        spec = motion_model_spec(p.motion_model)
    except (EstimationError, KeyError, ValueError) as err:
        raise _problem(f, str(err)) from err
    accepted = {prm.name for prm in spec.parameters}
    kwargs: dict[str, Any] = {}
    if "Qc" in accepted:
        kwargs["Qc"] = f.process_noise()
    if "two_d" in accepted:
        kwargs["two_d"] = p.two_d
    if "gravity_m_s2" in accepted:
        kwargs["gravity_m_s2"] = p.gravity_m_s2
    wanted = [name for name in _IMU_PARAMETERS if name in accepted]
    if wanted:
        if not f.inputs:
            raise _problem(f, f"{spec.name} needs an imu sensor with role input")
        imu = config.sensor(f.inputs[0]).params.imu
        if imu is None:
            raise _problem(
                f,
                f"{spec.name} builds its process noise from the IMU noise densities: give "
                f"parameters.sensors.{f.inputs[0]}.imu",
            )
        for name in wanted:
            kwargs[name] = getattr(imu, _IMU_PARAMETERS[name])
    try:
        return spec.build(**kwargs)
    except (EstimationError, ValueError, TypeError) as err:
        raise _problem(f, str(err)) from err


def _problem(f: Filter, text: str) -> ConfigError:
    return ConfigError(f"filters.{f.name}: {text}")


def _initial_belief(f: Filter, mm: MotionModel) -> tuple[FloatArray, FloatArray]:
    x0 = f.initial_state()
    P0 = f.initial_covariance()
    if mm.dim_x != mm.dim_dx:  # imu3d: rotation vector in the configuration, quaternion in x
        p, v, th, rest = x0[0:3], x0[3:6], x0[6:9], x0[9:]
        x0 = np.concatenate([p, v, np.asarray(quat_from_rotvec(th)), rest])
    return x0, P0


def _full_noise(stream: Stream) -> FloatArray:
    """The stream's configured covariance in the full layout of its message."""
    comps = MESSAGE_COMPONENTS[stream.message]
    full = np.zeros((len(comps), len(comps)))
    idx = [comps.index(c) for c in stream.components]
    full[np.ix_(idx, idx)] = stream.covariance()
    return full


def _default_part(kind: MessageKind) -> str:
    return {
        MessageKind.POSE2D: "pose",
        MessageKind.POSE3D: "pose",
        MessageKind.TWIST2D: "twist",
        MessageKind.TWIST3D: "twist",
        MessageKind.ACCEL2D: "accel",
        MessageKind.ACCEL3D: "accel",
    }[kind]


def _recording_binding(sensor: Sensor, stream: Stream) -> tuple[str | None, str]:
    opts: Mapping[str, Any] = sensor.params.driver.options
    topic = opts.get("topic", sensor.topic)
    kind = kind_from_name(stream.message)
    if sensor.message == "imu":
        part = "gyro" if stream.topic.endswith("/gyro") else "accel"
    else:
        part = str(opts.get("part", _default_part(kind)))
    return (str(topic) if topic is not None else None), part


def stream_sources(config: VindConfig) -> list[tuple[Sensor, str, str | None, str]]:
    """(sensor, live topic, recorded topic, part) of every stream a filter of ``config``
    consumes: what its bindings would name, from the configuration alone (no core is built,
    so nothing a recording must supply, such as beacon positions, is needed)."""
    out: list[tuple[Sensor, str, str | None, str]] = []
    seen: set[str] = set()
    for f in config.filters():
        for sensor in config.sensors_for_filter(f.name):
            if sensor.name in seen:
                continue
            seen.add(sensor.name)
            out += [(sensor, live, rec, part) for _, live, rec, part in _sensor_sources(sensor)]
    return out


def _sensor_sources(sensor: Sensor) -> list[tuple[MessageKind, str, str | None, str]]:
    """(kind, live topic, recorded topic, part) of each of a sensor's streams."""
    if sensor.message == RANGE_MESSAGE:
        (stream,) = sensor.streams
        return [(MessageKind.RANGE, stream.topic, range_recording_topic(sensor), "range")]
    return [
        (kind_from_name(st.message), st.topic, *_recording_binding(sensor, st))
        for st in sensor.streams
    ]


def range_recording_topic(sensor: Sensor) -> str:
    """The recording range stream a Range sensor replays (``driver.options.topic``, default the
    sensor's topic)."""
    return str(sensor.params.driver.options.get("topic", sensor.topic))


def range_state_names(sensor: Sensor) -> tuple[str | None, str | None]:
    """Names of a Range sensor's estimated scale and bias states (None: fixed)."""
    rm = sensor.params.range_model or RangeModel()
    return (
        f"{sensor.name}.range_scale" if rm.estimate_scale else None,
        f"{sensor.name}.range_bias_m" if rm.estimate_bias else None,
    )


def yaw_offset_state_name(sensor: Sensor) -> str | None:
    """Name of a pose sensor's estimated heading-offset state (None: fixed or none)."""
    ho = sensor.params.heading_offset
    return f"{sensor.name}.yaw_offset" if ho is not None and ho.estimate else None


def _calibration_states(
    f: Filter, config: VindConfig
) -> tuple[list[str], list[float], list[float], list[float]]:
    """The estimated range scales and biases of a filter's Range sensors and the estimated
    heading offsets of its pose sensors: names, random-walk densities, initial values and
    initial sigmas."""
    names: list[str] = []
    walk: list[float] = []
    init: list[float] = []
    sigma: list[float] = []
    for sensor_name in (*f.inputs, *f.measurements):
        sensor = config.sensor(sensor_name)
        ho = sensor.params.heading_offset
        yaw_state = yaw_offset_state_name(sensor)
        if ho is not None and yaw_state is not None:
            names.append(yaw_state)
            walk.append(math.radians(ho.random_walk_deg))
            init.append(math.radians(ho.total_deg))
            sigma.append(math.radians(ho.sigma_deg))
        rm = sensor.params.range_model
        if sensor.message != RANGE_MESSAGE or rm is None:
            continue
        scale_state, bias_state = range_state_names(sensor)
        if scale_state is not None:
            names.append(scale_state)
            walk.append(rm.scale_random_walk)
            init.append(rm.scale)
            sigma.append(rm.scale_sigma)
        if bias_state is not None:
            names.append(bias_state)
            walk.append(rm.bias_random_walk_m)
            init.append(rm.bias_m)
            sigma.append(rm.bias_sigma_m)
    return names, walk, init, sigma


def _range_stream(
    mm: MotionModel,
    sensor: Sensor,
    stream: Stream,
    recorded: Mapping[int, Sequence[float]] | None,
) -> RangeStream:
    """A Range sensor's core stream: one range model per beacon."""
    p = sensor.params
    rm = p.range_model or RangeModel()
    scale_state, bias_state = range_state_names(sensor)
    given = p.producer_options.beacons if p.producer_options is not None else None
    if given is not None:  # the checks made the keys integer ids
        where = {int(k): tuple(v) for k, v in given.items()}
    elif recorded:
        where = {int(k): tuple(float(c) for c in v) for k, v in recorded.items()}
    else:
        raise ConfigError(
            f"sensors.{sensor.name}.producer_options.beacons: no beacon positions (give them "
            "here, or replay a recording whose ranges carry them)"
        )
    t = sensor.translation()
    models: dict[int, MeasurementModel] = {}
    for beacon, pos in sorted(where.items()):
        # planar beacons: at the configured height above the antenna (R_wb of a planar robot
        # leaves the antenna at height t_z)
        b = [*pos, rm.height_difference_m + float(t[2])] if len(pos) == 2 else list(pos)
        try:
            if rm.estimated:  # the model holds h = scale · d + bias: raw readings are fused
                models[beacon] = RangeMeasurement(
                    mm,
                    b,
                    t,
                    scale=1.0 if rm.estimate_scale else rm.scale,
                    bias_m=0.0 if rm.estimate_bias else rm.bias_m,
                    scale_state=scale_state,
                    bias_state=bias_state,
                )
            else:
                models[beacon] = RangeMeasurement(mm, b, t)
        except (EstimationError, ValueError, TypeError) as err:
            raise ConfigError(f"sensors.{sensor.name}: beacon {beacon}: {err}") from err
    try:
        return RangeStream(
            stream.topic,
            sensor.name,
            models,
            variance_m2=None if p.use_message_covariance else float(stream.covariance()[0, 0]),
            scale=1.0 if rm.estimated else rm.scale,
            bias_m=0.0 if rm.estimated else rm.bias_m,
            nis_gate=p.mahalanobis_threshold,
            time_offset_ns=round(p.time_offset_s * 1e9),
            timeout_s=p.timeout_s,
            huber=rm.robust == "huber",
        )
    except (EstimationError, ValueError, TypeError) as err:
        raise ConfigError(f"sensors.{sensor.name}: {err}") from err


def _measurement_model(
    mm: MotionModel, sensor: Sensor, stream: Stream, kind: MessageKind
) -> MeasurementModel:
    comps = MESSAGE_COMPONENTS[stream.message]
    used = set(stream.components)
    model_kind = kind
    if sensor.params.differential:
        if kind not in _DIFFERENTIAL:
            raise ConfigError(
                f"sensors.{sensor.name}.differential: only pose sensors can be differential, "
                f"this one publishes {stream.message}"
            )
        model_kind, rename = _DIFFERENTIAL[kind]
        used = {rename[c] for c in used}
        comps = MESSAGE_COMPONENTS[model_kind.value]
    if getattr(mm, "two_d", False) and used & OUT_OF_PLANE_COMPONENTS:
        kept = used - OUT_OF_PLANE_COMPONENTS
        if not kept:
            raise ConfigError(
                f"sensors.{sensor.name}: two_d drops every component it measures "
                f"({', '.join(c for c in comps if c in used)}): nothing is left to fuse"
            )
        used = kept
    # the mask says what the filters may use: a filter sharing the sensor leaves out the
    # components its model cannot predict (the configuration's checks refuse a component that
    # no consumer can predict)
    needs = dict(zip(comps, COMPONENT_KINEMATICS[model_kind], strict=True))
    predictable = {c for c in used if needs[c] in mm.kinematics}
    if not predictable:
        raise ConfigError(
            f"sensors.{sensor.name}: motion model {mm.name!r} can predict none of the "
            f"components it measures ({', '.join(c for c in comps if c in used)})"
        )
    mask = [c in predictable for c in comps]
    cls = measurement_class(model_kind)
    kwargs: dict[str, Any] = {
        "mask": mask,
        "R_body_sensor": sensor.rotation_matrix(),
        "t_body_sensor": sensor.translation(),
    }
    ho = sensor.params.heading_offset
    if ho is not None and model_kind in (MessageKind.POSE2D, MessageKind.POSE3D):
        kwargs["yaw_offset_rad"] = math.radians(ho.total_deg)
        kwargs["yaw_offset_state"] = yaw_offset_state_name(sensor)
    if model_kind in (MessageKind.ACCEL2D, MessageKind.ACCEL3D):
        # remove_gravity (as robot_localization's): the reading holds gravity and the filter
        # removes it, i.e. the model predicts the specific force.
        kwargs["gravity_removed"] = not sensor.params.remove_gravity
    try:
        return cls(mm, **kwargs)
    except (EstimationError, ValueError, TypeError) as err:
        raise ConfigError(f"sensors.{sensor.name}: {err}") from err


def body_up_at_start(config: VindConfig) -> dict[str, FloatArray]:
    """Per sensor, the world's up (+z) in the body frame at the start of the first filter that
    consumes it: +z of the body unless the filter's ``initial_state`` tilts the body (an IMU
    frame as the body, as EuRoC's). From the configuration alone, for ``vind doctor``'s
    gravity check."""
    out: dict[str, FloatArray] = {}
    for f in config.filters():
        try:
            mm = build_motion_model(f, config)
            x0, _ = _initial_belief(f, mm)
            R_world_body = np.asarray(mm.body_kinematics(x0)[1])
        except (ConfigError, EstimationError, ValueError):
            continue  # the configuration's own checks name what is wrong
        up = R_world_body.T @ np.array([0.0, 0.0, 1.0])
        for sensor in config.sensors_for_filter(f.name):
            out.setdefault(sensor.name, up)
    return out


def fused_twice(config: VindConfig) -> list[tuple[tuple[str, ...], str]]:
    """(key path, problem) for each sensor of a filter that reads the same recorded stream as
    an earlier one of that filter with components in common: the filter would fuse each of
    those messages twice and trust it twice as much. (Disjoint masks, one sensor taking the
    position and another the heading, are fine.) From the configuration alone: ``vind config
    check`` says it, and :func:`build_fusion` refuses it."""
    return [
        (("parameters", "sensors", sensor, "driver"), f"filter {f.name}: {why}")
        for f in config.filters()
        for sensor, why in _fused_twice_by(config, f)
    ]


def _fused_twice_by(config: VindConfig, f: Filter) -> list[tuple[str, str]]:
    """(sensor, why) for :func:`fused_twice`, for one filter."""
    out: list[tuple[str, str]] = []
    first: dict[tuple[str, str], tuple[str, set[str]]] = {}
    for sensor in config.sensors_for_filter(f.name):
        mask = sensor.params.mask
        for kind, _live, topic, part in _sensor_sources(sensor):
            if topic is None:
                continue
            used = set(mask) if mask is not None else set(MESSAGE_LAYOUTS[kind].components)
            other, other_used = first.setdefault((topic, part), (sensor.name, used))
            common = sorted(used & other_used)
            if other != sensor.name and common:
                out.append(
                    (
                        sensor.name,
                        f"{other} and {sensor.name} both read {topic}#{part} and use "
                        f"{', '.join(common)} of it: the filter would fuse each message twice "
                        "and trust it twice as much; bind one to another stream "
                        "(driver.options topic/part) or give them disjoint masks",
                    )
                )
    return out


def build_fusion(
    config: VindConfig,
    filter_name: str,
    initial_state: Mapping[str, float] | None = None,
    beacons: Mapping[str, Mapping[int, Sequence[float]]] | None = None,
) -> FusionPlan:
    """Build the fusion core of one configured filter.

    ``initial_state`` overrides entries of the configured initial state by state name (e.g. a
    surveyed start pose known only at run time). ``beacons`` gives, by Range sensor name, the
    beacon positions (id -> [x, y] or [x, y, z], m) to use where the sensor's configuration
    gives none (``vind replay`` passes the recording's).

    Raises:
        ConfigError: the configuration asks for something the models cannot do (e.g. a mask
            component the motion model cannot predict), naming the sensor.
    """
    f = config.filter(filter_name)
    base = build_motion_model(f, config)
    extra, walk, extra_x0, extra_sigma = _calibration_states(f, config)
    mm: MotionModel = base
    if extra:
        try:
            mm = Augmented(base, extra, walk, extra_x0)
        except (EstimationError, ValueError, TypeError) as err:
            raise ConfigError(f"filters.{f.name}: {err}") from err
    flt = build_filter(f)
    inputs: list[InputStream] = []
    measurements: list[MeasurementStream] = []
    ranges: list[RangeStream] = []
    bindings: list[StreamBinding] = []
    range_bindings: list[StreamBinding] = []  # after every other stream, as the core has them
    for role, names in (("input", f.inputs), ("measurement", f.measurements)):
        for sensor_name in names:
            sensor = config.sensor(sensor_name)
            p = sensor.params
            offset_ns = round(p.time_offset_s * 1e9)
            if sensor.message == RANGE_MESSAGE:  # the checks made its role measurement
                (stream,) = sensor.streams
                recorded = (beacons or {}).get(sensor.name)
                ranges.append(_range_stream(mm, sensor, stream, recorded))
                range_bindings.append(
                    StreamBinding(
                        stream.topic,
                        sensor.name,
                        MessageKind.RANGE,
                        stream.topic,
                        "measurement",
                        range_recording_topic(sensor),
                        "range",
                    )
                )
                continue
            for stream in sensor.streams:
                kind = kind_from_name(stream.message)
                rec_topic, part = _recording_binding(sensor, stream)
                bindings.append(
                    StreamBinding(
                        stream.topic, sensor.name, kind, stream.topic, role, rec_topic, part
                    )
                )
                if role == "input":
                    inputs.append(
                        InputStream(
                            stream.topic,
                            sensor.name,
                            InputPart.GYRO if kind is MessageKind.TWIST3D else InputPart.ACCEL,
                            sensor.rotation_matrix(),
                            offset_ns,
                            p.timeout_s,
                        )
                    )
                    continue
                model = _measurement_model(mm, sensor, stream, kind)
                measurements.append(
                    MeasurementStream(
                        stream.topic,
                        sensor.name,
                        model,
                        noise=None if p.use_message_covariance else _full_noise(stream),
                        nis_gate=p.mahalanobis_threshold,
                        time_offset_ns=offset_ns,
                        timeout_s=p.timeout_s,
                        differential=p.differential,
                        relative=p.relative,
                    )
                )
    twice = _fused_twice_by(config, f)
    if twice:
        raise ConfigError(f"filters.{f.name}: {twice[0][1]}")
    x0, P0 = _initial_belief(f, base)
    if extra:  # the calibration states: configured initial values, independent of the rest
        nb = P0.shape[0]
        k = len(extra)
        P = np.zeros((nb + k, nb + k))
        P[:nb, :nb] = P0
        P[nb:, nb:] = np.diag(np.square(extra_sigma))
        x0, P0 = np.concatenate([x0, extra_x0]), P
    for key, value in (initial_state or {}).items():
        if key not in mm.state_names:
            raise ConfigError(
                f"filters.{f.name}: no state {key!r} to initialise; {mm.name} has "
                + ", ".join(mm.state_names)
            )
        x0[mm.state_names.index(key)] = value
    try:
        core = FusionCore(
            flt,
            mm,
            x0,
            P0,
            inputs,
            measurements,
            ranges,
            lag_window_s=f.params.lag_window_s,
        )
    except (EstimationError, ValueError, TypeError) as err:
        raise ConfigError(f"filters.{f.name}: {err}") from err
    return FusionPlan(
        f.name,
        core,
        (*bindings, *range_bindings),
        f.params.output_rate_hz,
        f.params.predict_to_now,
        f.params.publish_on_update,
        f.params.frames.world,
        f.params.frames.body,
        f.topic,
    )
