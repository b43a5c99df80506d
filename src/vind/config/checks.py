"""Cross-checks: the rules that relate several options of a configuration.

The schema models check each option alone; here the two parts of a file are held against each
other (every topology sensor has parameters and vice versa, consumers name existing filters,
roles fit message types and motion models, masks and noise fit message types, matrix sizes fit
state sizes, hosts, nodes and topics are consistent, ...).

The checks work on :class:`Parts`: the entries that validated on their own, plus the names as
written. The loader builds it from a file that may be broken elsewhere, so that every problem of
a file is reported at once; :meth:`Parts.from_config` builds it from a whole
:class:`~vind.config.schema.VindConfig`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from vind.config.layouts import (
    MESSAGE_COMPONENTS,
    MESSAGE_DIM,
    MOTION_MODELS,
    is_pose,
    is_range,
    orientation_components,
    position_components,
)
from vind.config.text import KeyPath, show, suggestion
from vind.config.views import used_components
from vind.layouts import COMPONENT_KINEMATICS, MOTION_LAYOUTS, MessageKind, kind_from_name

if TYPE_CHECKING:
    from vind.config.schema import (
        CovarianceSpec,
        FilterParams,
        FilterTopology,
        ProducerOptions,
        SensorParams,
        SensorTopology,
        VindConfig,
    )
    from vind.config.system import SecurityConfig, TransportConfig

__all__ = ["LOCALHOST", "Finding", "Parts", "cross_check"]

#: The host every configuration has (127.0.0.1), declared or not. Defined here, below the
#: schema, because the cross-checks need it and the schema runs the cross-checks.
LOCALHOST = "localhost"

#: Relative tolerance of the symmetry check and of the eigenvalue sign checks.
MATRIX_TOL = 1e-9
_INPUT_MESSAGES = ("imu", "Accel2D", "Accel3D")
_IMU_MODELS = tuple(name for name, layout in MOTION_MODELS.items() if layout.imu_driven)


@dataclass(frozen=True, slots=True)
class Finding:
    """One problem found by a cross-check.

    Attributes:
        path: key path of the offending option.
        message: what was expected and what came.
        at_key: point at the key of ``path`` rather than at its value.
    """

    path: KeyPath
    message: str
    at_key: bool = False


@dataclass
class Parts:
    """What the cross-checks look at.

    The ``*_names`` tuples hold every name written in the file, the mappings only the entries
    that validated on their own; ``None`` means that section did not validate (its checks are
    skipped: its own problems are already reported).
    """

    topology_sensor_names: tuple[str, ...] = ()
    parameter_sensor_names: tuple[str, ...] = ()
    topology_filter_names: tuple[str, ...] = ()
    parameter_filter_names: tuple[str, ...] = ()
    sensor_topology: dict[str, SensorTopology] = field(default_factory=dict)
    sensor_params: dict[str, SensorParams] = field(default_factory=dict)
    filter_topology: dict[str, FilterTopology] = field(default_factory=dict)
    filter_params: dict[str, FilterParams] = field(default_factory=dict)
    host_names: tuple[str, ...] | None = ()
    transport: TransportConfig | None = None
    security: SecurityConfig | None = None
    invalid: dict[tuple[str, str], frozenset[str]] = field(default_factory=dict)

    def ok(self, section: str, name: str, *fields: str) -> bool:
        """True when entry ``name`` of ``section`` exists and ``fields`` of it are valid.

        ``section`` is one of ``sensor_topology``, ``sensor_params``, ``filter_topology``,
        ``filter_params``; an entry may be partly valid (its invalid fields are listed in
        :attr:`invalid`, and are absent from the object).
        """
        if name not in getattr(self, section):
            return False
        bad = self.invalid.get((section, name), frozenset())
        return not bad.intersection(fields)

    @property
    def topology_complete(self) -> bool:
        """True when every sensor and filter of the topology validated in full."""
        return (
            len(self.sensor_topology) == len(self.topology_sensor_names)
            and len(self.filter_topology) == len(self.topology_filter_names)
            and not any(
                bad for (section, _), bad in self.invalid.items() if section.endswith("topology")
            )
        )

    @classmethod
    def from_config(cls, config: VindConfig) -> Parts:
        """The parts of a whole configuration."""
        return cls(
            topology_sensor_names=tuple(config.topology.sensors),
            parameter_sensor_names=tuple(config.parameters.sensors),
            topology_filter_names=tuple(config.topology.filters),
            parameter_filter_names=tuple(config.parameters.filters),
            sensor_topology=dict(config.topology.sensors),
            sensor_params=dict(config.parameters.sensors),
            filter_topology=dict(config.topology.filters),
            filter_params=dict(config.parameters.filters),
            host_names=tuple(config.hosts),
            transport=config.transport,
            security=config.security,
        )


def cross_check(parts: Parts) -> list[Finding]:
    """Every cross-check problem of ``parts`` (empty when consistent)."""
    out: list[Finding] = []
    _check_names(parts, out)
    _check_sensor_topology(parts, out)
    _check_sensor_params(parts, out)
    _check_filters(parts, out)
    _check_nodes_and_topics(parts, out)
    return out


# ---------------------------------------------------------------------------------------------


def _check_names(parts: Parts, out: list[Finding]) -> None:
    for kind in ("sensors", "filters"):
        in_topology = (
            parts.topology_sensor_names if kind == "sensors" else parts.topology_filter_names
        )
        in_parameters = (
            parts.parameter_sensor_names if kind == "sensors" else parts.parameter_filter_names
        )
        only_topology = [n for n in in_topology if n not in in_parameters]
        only_parameters = [n for n in in_parameters if n not in in_topology]
        what = kind[:-1]
        for name in only_topology:
            out.append(
                Finding(
                    ("topology", kind, name),
                    f"{what} has no parameters: expected parameters.{kind}.{name}, got none",
                    at_key=True,
                )
            )
        for name in only_parameters:
            out.append(
                Finding(
                    ("parameters", kind, name),
                    f"{what} is not in the topology: expected a {what} declared under "
                    f"topology.{kind}{_listing(in_topology)}, got {name!r}"
                    + suggestion(name, only_topology),
                    at_key=True,
                )
            )


def _listing(names: tuple[str, ...] | list[str]) -> str:
    return f" ({', '.join(names)})" if names else ""


def _check_host(parts: Parts, path: KeyPath, host: str, out: list[Finding]) -> None:
    if parts.host_names is None or host == LOCALHOST or host in parts.host_names:
        return
    declared = (LOCALHOST, *[h for h in parts.host_names if h != LOCALHOST])
    out.append(
        Finding(
            path,
            f"expected a host declared under hosts ({', '.join(declared)}), got {host!r}"
            + suggestion(host, declared),
        )
    )


def _message_fits(message: str, model: str, two_d: bool) -> bool:
    if message == "imu" or is_range(message):
        return True  # ranges: every model holds a position
    layout = MOTION_MODELS[model]
    if layout.dim == 2:
        return MESSAGE_DIM[message] == 2
    return MESSAGE_DIM[message] == 3 or two_d


def _check_sensor_topology(parts: Parts, out: list[Finding]) -> None:
    for name, topo in parts.sensor_topology.items():
        if (
            parts.ok("sensor_topology", name, "message", "consumers")
            and topo.message in _KIND_NAMES
        ):
            _check_observable_mask(parts, name, topo.message, topo.consumers, out)
        base: KeyPath = ("topology", "sensors", name)
        if parts.ok("sensor_topology", name, "host"):
            _check_host(parts, (*base, "host"), topo.host, out)
        if not parts.ok("sensor_topology", name, "message", "consumers", "producer"):
            continue
        if topo.producer != "none" and not is_pose(topo.message):
            out.append(
                Finding(
                    (*base, "producer"),
                    f"expected a Pose2D or Pose3D message for producer {topo.producer!r}, got "
                    f"message {topo.message}",
                )
            )
        for filt, role in topo.consumers.items():
            path: KeyPath = (*base, "consumers", filt)
            if filt not in parts.topology_filter_names:
                out.append(
                    Finding(
                        path,
                        "expected a filter declared under topology.filters"
                        f"{_listing(parts.topology_filter_names)}, got {filt!r}"
                        + suggestion(filt, parts.topology_filter_names),
                        at_key=True,
                    )
                )
                continue
            params = (
                parts.filter_params[filt]
                if parts.ok("filter_params", filt, "motion_model", "two_d")
                else None
            )
            if role == "input" and topo.message not in _INPUT_MESSAGES:
                out.append(
                    Finding(
                        path,
                        "expected role measurement for a "
                        f"{topo.message} sensor (role input needs message imu, Accel2D or "
                        "Accel3D), got input",
                    )
                )
            elif role == "input" and params is not None:
                layout = MOTION_MODELS[params.motion_model]
                if not layout.imu_driven:
                    out.append(
                        Finding(
                            path,
                            f"expected role measurement: filter {filt!r} uses motion model "
                            f"{params.motion_model}, which takes no input (role input needs "
                            f"{' or '.join(_IMU_MODELS)}), got input",
                        )
                    )
            if (
                params is not None
                and is_range(topo.message)
                and parts.ok("filter_params", filt, "type")
                and parts.filter_params[filt].type == "kf"
            ):
                out.append(
                    Finding(
                        path,
                        f"expected filter {filt!r} of type ekf or ukf: a Range sensor's "
                        "measurement is nonlinear (kf takes linear ones only), got kf",
                        at_key=True,
                    )
                )
            if params is not None and not _message_fits(
                topo.message, params.motion_model, params.two_d
            ):
                layout = MOTION_MODELS[params.motion_model]
                wanted = "a 2D message (Pose2D, Twist2D, Accel2D) or imu"
                if layout.dim == 3:
                    wanted = "a 3D message (Pose3D, Twist3D, Accel3D) or imu (or set two_d)"
                out.append(
                    Finding(
                        path,
                        f"expected {wanted} for filter {filt!r} (motion model "
                        f"{params.motion_model}), got {topo.message}",
                        at_key=True,
                    )
                )


_KIND_NAMES = frozenset(k.value for k in MessageKind)


def _orientation_components(message: str) -> set[str]:
    return set(MESSAGE_COMPONENTS[message]) - set(position_components(message))


def _check_observable_mask(
    parts: Parts, sensor: str, message: str, consumers: Mapping[str, str], out: list[Finding]
) -> None:
    """Each component a sensor's mask names must be one that at least one of the filters it is
    a measurement for can predict (a point mass has no orientation: a pose's yaw cannot be
    fused into it). The mask says what the filters *may* use: a filter sharing the sensor with
    one that can use a component leaves out what its own model cannot predict."""
    if not parts.ok("sensor_params", sensor, "mask") or sensor not in parts.sensor_params:
        return
    mask = parts.sensor_params[sensor].mask
    models = {
        filt: parts.filter_params[filt].motion_model
        for filt, role in consumers.items()
        if role == "measurement"
        and filt in parts.filter_params
        and parts.ok("filter_params", filt, "motion_model")
    }
    if not mask or not models:
        return
    comps = MESSAGE_COMPONENTS[message]
    needs = COMPONENT_KINEMATICS[kind_from_name(message)]
    has = frozenset().union(*(MOTION_LAYOUTS[m].kinematics for m in models.values()))
    usable = [c for c, need in zip(comps, needs, strict=True) if need in has]
    which = ", ".join(f"{f!r} ({m})" for f, m in models.items())
    for i, comp in enumerate(mask):
        if comp not in comps:
            continue  # named by the mask check
        need = needs[comps.index(comp)]
        if need not in has:
            out.append(
                Finding(
                    ("parameters", "sensors", sensor, "mask", i),
                    f"expected a component its filter{'s' if len(models) > 1 else ''} {which} "
                    f"can predict ({', '.join(usable) or 'none'}): no model there has "
                    f"{(need or 'angular acceleration').replace('_', ' ')}, got {comp!r}",
                )
            )


def _check_sensor_params(parts: Parts, out: list[Finding]) -> None:
    for name, params in parts.sensor_params.items():
        if not parts.ok("sensor_topology", name, "message", "producer"):
            continue  # unknown or invalid topology entry: reported elsewhere
        topo = parts.sensor_topology[name]
        base: KeyPath = ("parameters", "sensors", name)
        message = topo.message
        comps = MESSAGE_COMPONENTS[message]
        producer = topo.producer

        def ok(*fields: str, sensor: str = name) -> bool:
            return parts.ok("sensor_params", sensor, *fields)

        mask_ok = ok("mask") and _check_mask(base, message, producer, params.mask, out)

        # noise
        if not ok("noise", "imu", "use_message_covariance"):
            pass
        elif params.use_message_covariance and params.noise is not None:
            out.append(
                Finding(
                    (*base, "noise"),
                    "expected no noise: use_message_covariance is true, so each message's own "
                    "covariance is used",
                    at_key=True,
                )
            )
        elif params.noise is None:
            if params.imu is None and not params.use_message_covariance:
                wanted = "mapping" if message != "imu" else "mapping, or imu noise densities"
                out.append(
                    Finding((*base, "noise"), f"missing required option (expected: {wanted})")
                )
        elif mask_ok:
            used = used_components(message, producer, params.mask)
            size = params.noise.size
            if size is not None and size not in {len(used), len(comps)}:
                if len(used) == len(comps):
                    wanted = f"{len(comps)} values (one per component of {message}: "
                    wanted += f"{', '.join(comps)})"
                else:
                    wanted = f"{len(used)} values (one per used component: {', '.join(used)}) "
                    wanted += f"or {len(comps)} (every component of {message})"
                out.append(
                    Finding((*base, "noise", params.noise.form), f"expected {wanted}, got {size}")
                )
            else:
                _check_spec((*base, "noise"), params.noise, out, definite=True)
        if ok("imu") and params.imu is not None and message != "imu":
            out.append(
                Finding(
                    (*base, "imu"),
                    f"expected no imu block: noise densities apply to message imu, got message "
                    f"{message}",
                    at_key=True,
                )
            )
        for flag in ("differential", "relative"):
            if ok(flag) and getattr(params, flag) and not is_pose(message):
                out.append(
                    Finding(
                        (*base, flag),
                        f"expected false: {flag} applies to Pose2D/Pose3D sensors, got true for "
                        f"message {message}",
                    )
                )
        if ok("remove_gravity") and params.remove_gravity and message not in {"imu", "Accel3D"}:
            out.append(
                Finding(
                    (*base, "remove_gravity"),
                    f"expected false: remove_gravity applies to imu and Accel3D sensors, got "
                    f"true for message {message}",
                )
            )
        if ok("range_model") and params.range_model is not None and not is_range(message):
            out.append(
                Finding(
                    (*base, "range_model"),
                    f"expected no range_model: it applies to Range sensors, got message {message}",
                    at_key=True,
                )
            )
        if ok("heading_offset") and params.heading_offset is not None:
            if not is_pose(message) or topo.producer != "none":
                out.append(
                    Finding(
                        (*base, "heading_offset"),
                        "expected no heading_offset: it applies to the orientation of Pose2D and "
                        f"Pose3D sensors, got message {message}"
                        + (f" with producer {topo.producer}" if topo.producer != "none" else ""),
                        at_key=True,
                    )
                )
            elif (
                ok("mask")
                and params.mask is not None
                and not (orientation := _orientation_components(message)) & set(params.mask)
            ):
                out.append(
                    Finding(
                        (*base, "heading_offset"),
                        "expected a mask with an orientation component "
                        f"({', '.join(sorted(orientation))}): the offset turns the orientation, "
                        "and this sensor fuses none",
                        at_key=True,
                    )
                )
        if ok("producer_options"):
            _check_producer(base, topo, params, out)


def _check_mask(
    base: KeyPath, message: str, producer: str, mask: tuple[str, ...] | None, out: list[Finding]
) -> bool:
    if mask is None:
        return True
    comps = MESSAGE_COMPONENTS[message]
    ok = True
    if not mask:
        out.append(
            Finding((*base, "mask"), f"expected at least one component of {message}, got []")
        )
        return False
    allowed = comps
    what = f"a component of {message}"
    if producer in {"trilateration", "gnss"} and is_pose(message):
        allowed = position_components(message)
        what = f"a position component of {message} (producer {producer})"
    elif producer in ATTITUDE_OPTIONS_FOR and is_pose(message):
        allowed = orientation_components(message)
        what = f"an orientation component of {message} (producer {producer})"
    seen: set[str] = set()
    for i, comp in enumerate(mask):
        if comp in seen:
            out.append(
                Finding((*base, "mask", i), f"expected each component once, got {comp!r} again")
            )
            ok = False
        elif comp not in allowed:
            out.append(
                Finding(
                    (*base, "mask", i),
                    f"expected {what} ({', '.join(allowed)}), got {comp!r}"
                    + suggestion(comp, allowed),
                )
            )
            ok = False
        seen.add(comp)
    return ok


def _check_spec(base: KeyPath, spec: CovarianceSpec, out: list[Finding], *, definite: bool) -> None:
    """Symmetry and (semi-)definiteness of a covariance spec whose size is already right."""
    need = "positive" if definite else "non-negative"
    if spec.std is not None or spec.diagonal is not None:
        values = spec.std if spec.std is not None else spec.diagonal
        assert values is not None
        if definite:
            for i, v in enumerate(values):
                if v <= 0.0:
                    out.append(
                        Finding(
                            (*base, spec.form, i),
                            f"expected a {need} value (measurement noise must be positive "
                            f"definite), got {show(v)}",
                        )
                    )
        return
    if spec.scalar_identity is not None:
        if definite and spec.scalar_identity <= 0.0:
            out.append(
                Finding(
                    (*base, "scalar_identity"),
                    f"expected a {need} variance (measurement noise must be positive definite), "
                    f"got {show(spec.scalar_identity)}",
                )
            )
        return
    assert spec.covariance is not None
    matrix = np.array(spec.covariance, dtype=np.float64)
    scale = max(1.0, float(np.max(np.abs(matrix))))
    n = len(matrix)
    for i in range(n):
        for j in range(i + 1, n):
            if abs(matrix[i, j] - matrix[j, i]) > MATRIX_TOL * scale:
                out.append(
                    Finding(
                        (*base, "covariance", i, j),
                        f"expected a symmetric matrix, got {show(float(matrix[i, j]))} here and "
                        f"{show(float(matrix[j, i]))} at [{j}][{i}]",
                    )
                )
                return
    smallest = float(np.linalg.eigvalsh(matrix).min())
    if smallest < -MATRIX_TOL * scale or (definite and smallest <= MATRIX_TOL * scale):
        kind = "positive definite" if definite else "positive semi-definite"
        out.append(
            Finding(
                (*base, "covariance"),
                f"expected a {kind} matrix, got smallest eigenvalue {smallest:.6g}",
            )
        )


def _check_producer(
    base: KeyPath, topo: SensorTopology, params: SensorParams, out: list[Finding]
) -> None:
    options = params.producer_options
    producer = topo.producer
    if is_range(topo.message):
        if producer == "none":
            _check_range_beacons(base, params, out)
        return  # a producer on a Range sensor is reported on the topology side
    if producer == "none":
        if options is not None:
            out.append(
                Finding(
                    (*base, "producer_options"),
                    "expected no producer_options: the sensor's topology names no producer",
                    at_key=True,
                )
            )
        return
    if not is_pose(topo.message):
        return  # reported on the topology side
    if options is not None:
        _check_option_owners(base, producer, options, out)
    if producer in ATTITUDE_OPTIONS_FOR and params.driver.kind not in {"sim", "replay"}:
        # the producers run on the IMU samples a sim or replay driver has; a device driver of
        # its own would publish its device's data unchanged and the producer would never run
        out.append(
            Finding(
                (*base, "driver", "kind"),
                f"expected driver kind sim or replay for producer {producer} (it reads their "
                f"IMU samples), got {params.driver.kind!r}",
            )
        )
    dim = MESSAGE_DIM[topo.message]
    if producer == "trilateration":
        if options is None or options.beacons is None:
            out.append(
                Finding(
                    (*base, "producer_options", "beacons"),
                    "missing required option for producer trilateration (expected: mapping "
                    "<beacon> -> position)",
                )
            )
        else:
            needed = dim + 1
            if len(options.beacons) < needed:
                out.append(
                    Finding(
                        (*base, "producer_options", "beacons"),
                        f"expected at least {needed} beacons for trilateration in {dim}D, got "
                        f"{len(options.beacons)}",
                    )
                )
            for beacon, position in options.beacons.items():
                if len(position) not in ({2, 3} if dim == 2 else {3}):
                    wanted = "[x, y] or [x, y, z]" if dim == 2 else "[x, y, z]"
                    out.append(
                        Finding(
                            (*base, "producer_options", "beacons", beacon),
                            f"expected a position {wanted}, got {show(list(position))}",
                        )
                    )
        if options is not None and options.datum is not None:
            out.append(
                Finding(
                    (*base, "producer_options", "datum"),
                    "expected no datum: it applies to producer gnss, got producer trilateration",
                    at_key=True,
                )
            )
    # gnss without a datum: the first valid fix is the local frame's origin
    elif producer == "gnss" and options is not None and options.beacons is not None:
        out.append(
            Finding(
                (*base, "producer_options", "beacons"),
                "expected no beacons: they apply to producer trilateration, got producer gnss",
                at_key=True,
            )
        )


#: The attitude producers and the producer_options that belong to them only.
ATTITUDE_OPTIONS_FOR = {"mahony", "attitude"}
_OPTION_OWNERS: dict[str, frozenset[str]] = {
    "kp": frozenset({"mahony"}),
    "ki": frozenset({"mahony"}),
    "tau_acc_s": frozenset({"attitude"}),
    "gyro_noise_density": frozenset(ATTITUDE_OPTIONS_FOR),
    "gyro_bias_sigma_rad_s": frozenset(ATTITUDE_OPTIONS_FOR),
    "initial_yaw_rad": frozenset(ATTITUDE_OPTIONS_FOR),
    "beacons": frozenset({"trilateration"}),
    "datum": frozenset({"gnss"}),
}


def _check_option_owners(
    base: KeyPath, producer: str, options: ProducerOptions, out: list[Finding]
) -> None:
    """An option of another producer is refused (trilateration's and gnss's own checks name
    beacons and datum themselves)."""
    for key, owners in _OPTION_OWNERS.items():
        if key in {"beacons", "datum"} and producer in {"trilateration", "gnss"}:
            continue
        if getattr(options, key) is not None and producer not in owners:
            out.append(
                Finding(
                    (*base, "producer_options", key),
                    f"expected no {key}: it applies to producer {' or '.join(sorted(owners))}, "
                    f"got producer {producer}",
                    at_key=True,
                )
            )


def _check_range_beacons(base: KeyPath, params: SensorParams, out: list[Finding]) -> None:
    """A Range sensor's producer_options: optional beacons by integer id, nothing else."""
    options = params.producer_options
    if options is None:
        return
    if options.datum is not None:
        out.append(
            Finding(
                (*base, "producer_options", "datum"),
                "expected no datum: it applies to producer gnss, got a Range sensor",
                at_key=True,
            )
        )
    if options.beacons is None:
        return
    if not options.beacons:
        out.append(
            Finding(
                (*base, "producer_options", "beacons"),
                "expected at least one beacon (or no beacons: the recording's), got {}",
            )
        )
    for beacon, position in options.beacons.items():
        path: KeyPath = (*base, "producer_options", "beacons", beacon)
        if not beacon.isdigit():
            out.append(
                Finding(
                    path,
                    "expected a beacon id (a non-negative integer, as the ranges name their "
                    f"beacons), got {beacon!r}",
                    at_key=True,
                )
            )
        if len(position) not in (2, 3):
            out.append(
                Finding(
                    path, f"expected a position [x, y] or [x, y, z], got {show(list(position))}"
                )
            )


def _check_filters(parts: Parts, out: list[Finding]) -> None:
    for name, topo in parts.filter_topology.items():
        if parts.ok("filter_topology", name, "host"):
            _check_host(parts, ("topology", "filters", name, "host"), topo.host, out)
    inputs: dict[str, list[str]] = {}
    consumed: set[str] = set()
    for sensor, stopo in parts.sensor_topology.items():
        if not parts.ok("sensor_topology", sensor, "consumers", "message"):
            continue
        for filt, role in stopo.consumers.items():
            consumed.add(filt)
            if role == "input" and stopo.message in _INPUT_MESSAGES:
                inputs.setdefault(filt, []).append(sensor)
    for name in parts.topology_filter_names:
        if name not in consumed and parts.topology_complete:
            out.append(
                Finding(
                    ("topology", "filters", name),
                    "expected at least one sensor listing this filter under consumers, got none",
                    at_key=True,
                )
            )
    for name, params in parts.filter_params.items():

        def ok(*fields: str, filt: str = name) -> bool:
            return parts.ok("filter_params", filt, *fields)

        if not ok("motion_model"):
            continue
        base: KeyPath = ("parameters", "filters", name)
        layout = MOTION_MODELS[params.motion_model]
        states = layout.states
        for option in ("process_noise", "initial_covariance"):
            if not ok(option):
                continue
            spec: CovarianceSpec = getattr(params, option)
            if spec.size is not None and spec.size != layout.size:
                out.append(
                    Finding(
                        (*base, option, spec.form),
                        f"expected {layout.size} values, one per state of {params.motion_model} "
                        f"({', '.join(states)}), got {spec.size}",
                    )
                )
            else:
                _check_spec((*base, option), spec, out, definite=False)
        state = params.initial_state if ok("initial_state") else None
        if isinstance(state, Mapping):
            for key in state:
                if key not in states:
                    out.append(
                        Finding(
                            (*base, "initial_state", key),
                            f"expected a state of {params.motion_model} ({', '.join(states)}), "
                            f"got {key!r}" + suggestion(key, states),
                            at_key=True,
                        )
                    )
        elif state is not None and len(state) != layout.size:
            out.append(
                Finding(
                    (*base, "initial_state"),
                    f"expected {layout.size} values, one per state of {params.motion_model} "
                    f"({', '.join(states)}), got {len(state)}",
                )
            )
        if ok("type") and params.type == "kf" and not layout.linear:
            linear = [m for m, lay in MOTION_MODELS.items() if lay.linear]
            out.append(
                Finding(
                    (*base, "type"),
                    f"expected ekf or ukf for the nonlinear motion model {params.motion_model} "
                    f"(kf needs a linear one: {', '.join(linear)}), got 'kf'",
                )
            )
        if ok("type", "ukf") and params.type != "ukf" and params.ukf != type(params.ukf)():
            out.append(
                Finding(
                    (*base, "ukf"),
                    f"expected no ukf block: it applies to type ukf, got type {params.type!r}",
                    at_key=True,
                )
            )
        if ok("two_d") and params.two_d and layout.dim == 2:
            out.append(
                Finding(
                    (*base, "two_d"),
                    f"expected false: two_d constrains a 3D motion model, and "
                    f"{params.motion_model} is planar, got true",
                )
            )
        if layout.imu_driven and name in parts.topology_filter_names:
            feeding = inputs.get(name, [])
            if not feeding and parts.topology_complete:
                out.append(
                    Finding(
                        (*base, "motion_model"),
                        f"expected one sensor with role input for filter {name!r}: motion model "
                        f"{params.motion_model} is driven by an IMU, got none",
                    )
                )
            for extra in feeding[1:]:
                out.append(
                    Finding(
                        ("topology", "sensors", extra, "consumers", name),
                        f"expected one input sensor for filter {name!r}, got also {feeding[0]!r}",
                    )
                )


def _check_nodes_and_topics(parts: Parts, out: list[Finding]) -> None:
    node_host: dict[str, tuple[str, str]] = {}
    topics: dict[str, str] = {}
    nodes: set[str] = set()
    hosts: set[str] = set()

    def claim(topic: str, owner: str, path: KeyPath, at_key: bool) -> None:
        if topic in topics:
            out.append(
                Finding(
                    path,
                    f"expected a topic of its own, got {topic!r} used by {topics[topic]}",
                    at_key=at_key,
                )
            )
        else:
            topics[topic] = owner

    def place(node: str, host: str, owner: str, base: KeyPath, explicit_node: bool) -> None:
        nodes.add(node)
        hosts.add(host)
        if node in node_host and node_host[node][0] != host:
            first_host, first_owner = node_host[node]
            path: KeyPath = (*base, "node") if explicit_node else (*base, "host")
            out.append(
                Finding(
                    path,
                    f"expected host {first_host!r} for node {node!r} (a node is one process; "
                    f"{first_owner} runs it there), got {host!r}",
                )
            )
        else:
            node_host.setdefault(node, (host, owner))

    for name, topo in parts.sensor_topology.items():
        if not parts.ok("sensor_topology", name, "host", "node", "topic", "message"):
            continue
        base: KeyPath = ("topology", "sensors", name)
        place(topo.node or name, topo.host, f"sensor {name!r}", base, topo.node is not None)
        topic = topo.topic or name
        path = (*base, "topic") if topo.topic is not None else base
        if topo.message == "imu":
            for suffix in ("/gyro", "/accel"):
                claim(topic + suffix, f"sensor {name!r}", path, topo.topic is None)
        else:
            claim(topic, f"sensor {name!r}", path, topo.topic is None)
    for name, ftopo in parts.filter_topology.items():
        if not parts.ok("filter_topology", name, "host", "node", "topic"):
            continue
        base = ("topology", "filters", name)
        place(ftopo.node or name, ftopo.host, f"filter {name!r}", base, ftopo.node is not None)
        path = (*base, "topic") if ftopo.topic is not None else base
        claim(ftopo.topic or name, f"filter {name!r}", path, ftopo.topic is None)

    transport = parts.transport
    if transport is not None and transport.kind != "tcp":
        if len(hosts) > 1 or (hosts and hosts != {LOCALHOST}):
            out.append(
                Finding(
                    ("transport", "kind"),
                    f"expected tcp: sensors and filters run on hosts {', '.join(sorted(hosts))}, "
                    f"and {transport.kind} works within one host, got {transport.kind!r}",
                )
            )
        elif transport.kind == "inproc" and len(nodes) > 1:
            out.append(
                Finding(
                    ("transport", "kind"),
                    f"expected tcp or ipc: inproc works within one process, got {len(nodes)} "
                    f"nodes ({', '.join(sorted(nodes))})",
                )
            )

    security = parts.security
    if security is not None and parts.topology_complete:
        for topic, allowed in security.allow.items():
            if topic not in topics:
                out.append(
                    Finding(
                        ("security", "allow", topic),
                        f"expected a topic of this configuration ({', '.join(topics)}), got "
                        f"{topic!r}" + suggestion(topic, topics),
                        at_key=True,
                    )
                )
            for i, node in enumerate(allowed):
                if node not in nodes:
                    out.append(
                        Finding(
                            ("security", "allow", topic, i),
                            f"expected a node of this configuration ({', '.join(sorted(nodes))}), "
                            f"got {node!r}" + suggestion(node, nodes),
                        )
                    )
