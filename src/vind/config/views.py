"""Resolved, read-only views of a validated configuration.

The schema models mirror the file: a sensor's topology and its parameters sit in two places,
defaults such as "topic = sensor name" are left as ``null``. The views join them and resolve
the defaults, and give the numbers in the form the rest of Vind wants: masks as bitfields,
covariances and extrinsics as numpy arrays (fresh copies on every call).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from vind.config.frozen import FrozenDict
from vind.config.layouts import (
    IMU_STREAMS,
    MESSAGE_COMPONENTS,
    MotionModelLayout,
    is_pose,
    mask_from_names,
    orientation_components,
    position_components,
    state_layout,
)

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from vind.config.schema import (
        FilterParams,
        FilterTopology,
        SensorParams,
        SensorTopology,
        VindConfig,
    )

__all__ = [
    "Filter",
    "NodeSpec",
    "Sensor",
    "Stream",
    "default_components",
    "make_filter",
    "make_nodes",
    "make_sensor",
    "used_components",
]


def default_components(message: str, producer: str) -> tuple[str, ...]:
    """Components a sensor uses when its mask is not given: all, the position for position
    producers, the orientation for attitude producers (roll and pitch only in 3D: an IMU
    without a magnetometer cannot know the heading)."""
    if producer in {"trilateration", "gnss"} and is_pose(message):
        return position_components(message)
    if producer in {"mahony", "attitude"} and is_pose(message):
        rot = orientation_components(message)
        return rot[:2] if len(rot) == 3 else rot
    return MESSAGE_COMPONENTS[message]


def used_components(message: str, producer: str, mask: tuple[str, ...] | None) -> tuple[str, ...]:
    """The mask's components in covariance order (the default set when ``mask`` is None)."""
    if mask is None:
        return default_components(message, producer)
    return tuple(c for c in MESSAGE_COMPONENTS[message] if c in mask)


def sensor_covariance(message: str, producer: str, params: SensorParams) -> NDArray[np.float64]:
    """Measurement covariance over the used components (k × k, covariance order)."""
    comps = MESSAGE_COMPONENTS[message]
    used = used_components(message, producer, params.mask)
    if params.noise is None and params.use_message_covariance:
        return np.zeros((len(used), len(used)))  # taken from each message at run time
    if params.noise is None:
        if params.imu is None:
            raise ValueError("sensor has neither noise nor imu noise densities")
        gyro = params.imu.gyro_noise_density**2 * params.rate_hz
        accel = params.imu.accel_noise_density**2 * params.rate_hz
        full = np.diag([gyro] * 3 + [accel] * 3)
        size: int | None = len(comps)
    else:
        size = params.noise.size
        full = params.noise.matrix(len(used) if size is None else size)
    if size is None or size == len(used):
        return full
    index = [comps.index(c) for c in used]
    return full[np.ix_(index, index)]


@dataclass(frozen=True, slots=True)
class Stream:
    """One message stream of a sensor (an imu sensor has two, every other sensor one).

    Attributes:
        sensor: the sensor's name.
        topic: topic the stream is published on.
        message: message type (never ``imu``).
        components: components carried, in the message's covariance order.
        mask: bitfield of ``components`` in ``message``'s covariance order.
        covariance_rows: measurement covariance over ``components`` (row tuples).
    """

    sensor: str
    topic: str
    message: str
    components: tuple[str, ...]
    mask: int
    covariance_rows: tuple[tuple[float, ...], ...]

    def covariance(self) -> NDArray[np.float64]:
        """Measurement covariance over ``components`` (k × k)."""
        return np.array(self.covariance_rows, dtype=np.float64).reshape(
            len(self.components), len(self.components)
        )


@dataclass(frozen=True, slots=True)
class Sensor:
    """A sensor with its topology and parameters, defaults resolved.

    Attributes:
        name: sensor name.
        message: message type (``imu`` for a gyro + accel pair).
        topic: topic (for imu: the prefix of ``<topic>/gyro`` and ``<topic>/accel``).
        host: host its driver runs on.
        node: node (process) running its driver.
        producer: ``none``, ``trilateration``, ``gnss``, ``mahony`` or ``attitude``.
        consumers: filter name -> role.
        components: used components, in covariance order.
        topology: the topology entry as written.
        params: the parameters as written.
    """

    name: str
    message: str
    topic: str
    host: str
    node: str
    producer: str
    consumers: FrozenDict[str, str]
    components: tuple[str, ...]
    topology: SensorTopology
    params: SensorParams

    @property
    def mask(self) -> int:
        """Bitfield of the used components (bit i = component i in covariance order)."""
        return mask_from_names(self.message, self.components)

    @property
    def topics(self) -> tuple[str, ...]:
        """Every topic the sensor publishes on."""
        return tuple(s.topic for s in self.streams)

    def covariance(self) -> NDArray[np.float64]:
        """Measurement covariance over the used components (k × k, covariance order)."""
        return sensor_covariance(self.message, self.producer, self.params)

    def full_covariance(self) -> NDArray[np.float64]:
        """Covariance over all components of the message (n × n), zero where not used."""
        comps = MESSAGE_COMPONENTS[self.message]
        index = [comps.index(c) for c in self.components]
        full = np.zeros((len(comps), len(comps)))
        full[np.ix_(index, index)] = self.covariance()
        return full

    def rotation_matrix(self) -> NDArray[np.float64]:
        """R (3×3) of the extrinsic: p_body = R p_sensor + t."""
        return self.params.extrinsic.rotation_matrix()

    def translation(self) -> NDArray[np.float64]:
        """t (3,) of the extrinsic (m)."""
        return self.params.extrinsic.translation_vector()

    def T_body_sensor(self) -> NDArray[np.float64]:
        """4×4 transform mapping sensor-frame points to the body frame."""
        return self.params.extrinsic.T_body_sensor()

    def role_for(self, filter_name: str) -> str | None:
        """The role this sensor has for ``filter_name`` (``None`` if it does not feed it)."""
        return self.consumers.get(filter_name)

    @property
    def streams(self) -> tuple[Stream, ...]:
        """The message streams (topic, message type, mask, covariance) of this sensor."""
        cov = self.covariance()
        if self.message != "imu":
            return (
                Stream(
                    self.name,
                    self.topic,
                    self.message,
                    self.components,
                    self.mask,
                    _rows(cov),
                ),
            )
        out = []
        for layout in IMU_STREAMS:
            comps = tuple(c for c in layout.components if c in self.components)
            if not comps:
                continue
            index = [self.components.index(c) for c in comps]
            out.append(
                Stream(
                    self.name,
                    self.topic + layout.suffix,
                    layout.message,
                    comps,
                    mask_from_names(layout.message, comps),
                    _rows(cov[np.ix_(index, index)]),
                )
            )
        return tuple(out)

    def imu_std_per_sample(self) -> tuple[float, float] | None:
        """(gyro rad/s, accel m/s²) white-noise std per sample from the densities, if given."""
        imu = self.params.imu
        if imu is None:
            return None
        root = math.sqrt(self.params.rate_hz)
        return (imu.gyro_noise_density * root, imu.accel_noise_density * root)


def _rows(matrix: NDArray[np.float64]) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(v) for v in row) for row in matrix)


def make_sensor(name: str, topology: SensorTopology, params: SensorParams) -> Sensor:
    """Join a sensor's topology entry and parameters into a :class:`Sensor`."""
    return Sensor(
        name=name,
        message=topology.message,
        topic=topology.topic or name,
        host=topology.host,
        node=topology.node or name,
        producer=topology.producer,
        consumers=FrozenDict(dict(topology.consumers)),
        components=used_components(topology.message, topology.producer, params.mask),
        topology=topology,
        params=params,
    )


@dataclass(frozen=True, slots=True)
class Filter:
    """A filter with its topology, parameters, state layout and the sensors it consumes.

    Attributes:
        name: filter name.
        host: host it runs on.
        node: node (process) running it.
        topic: topic its estimates are published on.
        layout: state layout of its motion model.
        inputs: sensors with role ``input`` (drive the prediction), in file order.
        measurements: sensors with role ``measurement``, in file order.
        topology: the topology entry as written.
        params: the parameters as written.
    """

    name: str
    host: str
    node: str
    topic: str
    layout: MotionModelLayout
    inputs: tuple[str, ...]
    measurements: tuple[str, ...]
    topology: FilterTopology
    params: FilterParams

    @property
    def state_size(self) -> int:
        """Number of states of the motion model."""
        return self.layout.size

    def process_noise(self) -> NDArray[np.float64]:
        """Q (n × n) per second."""
        return self.params.process_noise.matrix(self.layout.size)

    def initial_covariance(self) -> NDArray[np.float64]:
        """P0 (n × n)."""
        return self.params.initial_covariance.matrix(self.layout.size)

    def initial_state(self) -> NDArray[np.float64]:
        """x0 (n,): zeros unless given (by list or by state name)."""
        x0 = np.zeros(self.layout.size)
        given = self.params.initial_state
        if isinstance(given, FrozenDict):
            for key, value in given.items():
                x0[self.layout.states.index(key)] = value
        elif given is not None:
            x0[:] = given
        return x0


def make_filter(name: str, config: VindConfig) -> Filter:
    """Build the :class:`Filter` view of filter ``name`` of ``config``."""
    topology = config.topology.filters[name]
    params = config.parameters.filters[name]
    inputs: list[str] = []
    measurements: list[str] = []
    for sensor, topo in config.topology.sensors.items():
        role = topo.consumers.get(name)
        if role == "input":
            inputs.append(sensor)
        elif role == "measurement":
            measurements.append(sensor)
    return Filter(
        name=name,
        host=topology.host,
        node=topology.node or name,
        topic=topology.topic or name,
        layout=state_layout(params.motion_model),
        inputs=tuple(inputs),
        measurements=tuple(measurements),
        topology=topology,
        params=params,
    )


@dataclass(frozen=True, slots=True)
class NodeSpec:
    """A process: its host and the sensor drivers and filters it runs."""

    name: str
    host: str
    sensors: tuple[str, ...]
    filters: tuple[str, ...]


def make_nodes(config: VindConfig) -> FrozenDict[str, NodeSpec]:
    """Every node of ``config`` by name, sensors' nodes first, in file order."""
    hosts: dict[str, str] = {}
    sensors: dict[str, list[str]] = {}
    filters: dict[str, list[str]] = {}
    for name, topo in config.topology.sensors.items():
        node = topo.node or name
        hosts.setdefault(node, topo.host)
        sensors.setdefault(node, []).append(name)
        filters.setdefault(node, [])
    for name, ftopo in config.topology.filters.items():
        node = ftopo.node or name
        hosts.setdefault(node, ftopo.host)
        sensors.setdefault(node, [])
        filters.setdefault(node, []).append(name)
    return FrozenDict(
        {
            node: NodeSpec(node, hosts[node], tuple(sensors[node]), tuple(filters[node]))
            for node in hosts
        }
    )
