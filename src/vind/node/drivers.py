"""Sensor drivers: what publishes a sensor's data on a node, and the registry of driver kinds.

A driver kind is a :class:`DriverSpec`: its name (the ``driver.kind`` of a sensor in the
configuration), a one-line description, the options it takes (``driver.options``) and the
factory that builds it. Kinds come from three places, looked up in this order:

1. the built-in kinds, ``sim`` (a :mod:`vind.sim` scenario's sensor, paced on the wall clock),
   ``replay`` (a recorded stream at ``rate`` × real time), the device drivers ``mavlink``
   (:mod:`vind.node.mavlink`) and ``nmea`` (:mod:`vind.node.nmea`), ``process`` (a sensor
   program writing JSON lines, :mod:`vind.node.process_driver`) and ``external`` (published by
   a program outside ``vind run``), and any kind registered in this process with
   :func:`register_driver`;
2. the Python entry point group ``vind.drivers``: an installed distribution declares
   ``<kind> = <module>:<DriverSpec object>``. Every process ``vind run`` starts looks the group
   up itself (the launcher gives its children the parent's ``sys.path``, so a plugin installed in
   the environment or put on ``PYTHONPATH`` is found in each of them);
3. a ``module:callable`` kind, imported when the sensor starts: the callable is either a
   :class:`DriverSpec` or a :data:`DriverFactory` (whose options are then not checked here).

Dependency direction: this module imports :mod:`vind.sim` (lazily, when a ``sim`` driver
starts); :mod:`vind.sim` is a lower layer (a source of data) and imports nothing from
:mod:`vind.node`. The device modules import nothing from this one (their specs are defined
here), so they are imported lazily when such a driver starts, with their optional
dependencies (the ``devices`` extra).

:func:`check_drivers` is what ``vind config check`` asks of the drivers: a kind that exists,
options it takes, and (unless offline) a device that is there.
"""

from __future__ import annotations

import dataclasses
import importlib
import logging
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from importlib import metadata
from importlib.machinery import PathFinder
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from vind.config import Sensor, VindConfig
from vind.errors import ConfigError
from vind.msg import MessageBatch, MessageKind, SensorMessage, kind_from_name

if TYPE_CHECKING:
    from vind.observers.attitude_producer import AttitudeProducer

__all__ = [
    "DEVICE_KINDS",
    "ENTRY_POINT_GROUP",
    "EXTERNAL",
    "MAVLINK",
    "NMEA",
    "PROCESS",
    "REPLAY",
    "SIM",
    "Driver",
    "DriverFactory",
    "DriverParameter",
    "DriverSpec",
    "PacedDriver",
    "ReplayDriver",
    "SimDriver",
    "attach_drivers",
    "attitude_imu_topic",
    "attitude_producer",
    "check_driver_kind",
    "check_drivers",
    "check_known_options",
    "driver_spec",
    "driver_specs",
    "make_driver",
    "refresh_entry_points",
    "register_driver",
]

log = logging.getLogger(__name__)

#: The entry point group third-party drivers register in.
ENTRY_POINT_GROUP = "vind.drivers"


class Driver(Protocol):
    """Publishes one sensor's data on a node."""

    def poll(self, now_ns: int) -> int:
        """Publish what is due at ``now_ns``; returns how many messages were published."""
        ...

    @property
    def done(self) -> bool:
        """No more data to publish."""
        ...


#: ``factory(node, config, sensor, driver options, start_ns)`` → a driver publishing on ``node``;
#: ``start_ns`` is the wall-clock time of the run's origin (shared by every process).
DriverFactory = Callable[[Any, VindConfig, Sensor, Mapping[str, Any], int], Driver]


@dataclass(frozen=True)
class DriverParameter:
    """One option of a driver kind (a key of ``driver.options``).

    Attributes:
        name: the option's key.
        description: what it sets, with its unit.
        default: the value used when the option is absent (ignored if ``required``).
        required: the option must be given.
    """

    name: str
    description: str
    default: Any = None
    required: bool = False


@dataclass(frozen=True)
class DriverSpec:
    """A driver kind.

    Attributes:
        name: the kind, as a configuration names it (``driver.kind``).
        description: one line saying what the driver publishes.
        parameters: the options it takes; ``None`` = free-form (the factory checks them).
        factory: builds the driver (see :data:`DriverFactory`).
    """

    name: str
    description: str
    parameters: tuple[DriverParameter, ...] | None
    factory: DriverFactory

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"DriverSpec.name: expected a kind name, got {self.name!r}")
        if not callable(self.factory):
            raise TypeError(f"DriverSpec {self.name}: the factory must be callable")

    def check_options(self, sensor: str, options: Mapping[str, Any]) -> None:
        """Raise ``ConfigError`` for an option this kind does not take or a missing required
        one (``sensor`` names the sensor in the message)."""
        if self.parameters is None:
            return
        known = {p.name for p in self.parameters}
        unknown = sorted(set(options) - known)
        if unknown:
            raise ConfigError(
                f"sensors.{sensor}.driver.options: driver {self.name!r} takes no option "
                f"{', '.join(map(repr, unknown))}; its options: "
                + (", ".join(sorted(known)) or "none")
            )
        for p in self.parameters:
            if p.required and p.name not in options:
                raise ConfigError(
                    f"sensors.{sensor}.driver.options.{p.name}: required by driver "
                    f"{self.name!r} ({p.description})"
                )

    def describe(self) -> str:
        """``name: description`` and one line per option, for help texts."""
        lines = [f"{self.name}: {self.description}"]
        for p in self.parameters or ():
            default = " (required)" if p.required else f" (default {p.default!r})"
            lines.append(f"  {p.name}: {p.description}{default}")
        if self.parameters is None:
            lines.append("  options: free-form")
        return "\n".join(lines)


_REGISTERED: dict[str, DriverSpec] = {}
# entry points of ``vind.drivers``: loaded once per process, on the first look-up that needs them
_FROM_ENTRY_POINTS: dict[str, DriverSpec] = {}
_ENTRY_POINT_ERRORS: dict[str, str] = {}
_ENTRY_POINTS_LOADED: list[bool] = []


def register_driver(spec: DriverSpec) -> None:
    """Plug in a driver kind in this process (it replaces a kind of the same name).

    For the processes ``vind run`` starts, declare the kind as an entry point of the group
    ``vind.drivers`` instead, or name it ``module:callable`` in the configuration.
    """
    if not isinstance(spec, DriverSpec):
        raise TypeError(f"register_driver: expected a DriverSpec, got {type(spec).__name__}")
    if ":" in spec.name:
        raise ValueError(f"register_driver: a kind has no ':' (got {spec.name!r})")
    _REGISTERED[spec.name] = spec


def _load_entry_points() -> None:
    if _ENTRY_POINTS_LOADED:
        return
    _ENTRY_POINTS_LOADED.append(True)
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        where = f"entry point {ep.name} = {ep.value} (group {ENTRY_POINT_GROUP})"
        try:
            obj = ep.load()
        except Exception as err:  # a broken plugin must not take every other driver down
            _ENTRY_POINT_ERRORS[ep.name] = f"{where}: cannot load: {err}"
            log.warning("%s: cannot load: %s", where, err)
            continue
        if not isinstance(obj, DriverSpec) or obj.name != ep.name:
            _ENTRY_POINT_ERRORS[ep.name] = (
                f"{where}: expected a DriverSpec named {ep.name!r}, got {obj!r}"
            )
            log.warning("%s", _ENTRY_POINT_ERRORS[ep.name])
            continue
        _FROM_ENTRY_POINTS.setdefault(ep.name, obj)


def refresh_entry_points() -> None:
    """Look the entry point group up again on the next look-up (after a plugin was installed
    or its directory put on ``sys.path`` in a running process)."""
    _ENTRY_POINTS_LOADED.clear()
    _FROM_ENTRY_POINTS.clear()
    _ENTRY_POINT_ERRORS.clear()


def driver_specs() -> dict[str, DriverSpec]:
    """Every driver kind known in this process (built in, registered, entry points), by name."""
    _load_entry_points()
    return {**_FROM_ENTRY_POINTS, **_REGISTERED}


def _from_callable(kind: str, where: str) -> DriverSpec:
    module_name, _, attr = kind.partition(":")
    try:
        obj: Any = importlib.import_module(module_name)
    except ImportError as err:
        raise ConfigError(f"{where}: cannot import {module_name!r}: {err}") from err
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ConfigError(f"{where}: module {module_name!r} has no {attr!r}") from None
    if isinstance(obj, DriverSpec):
        return obj
    if not callable(obj):
        raise ConfigError(f"{where}: {kind} is neither a DriverSpec nor a driver factory")
    doc = (obj.__doc__ or "").strip().splitlines()
    return DriverSpec(kind, doc[0] if doc else f"the driver factory {kind}", None, obj)


def driver_spec(kind: str, *, where: str = "driver.kind") -> DriverSpec:
    """The driver kind ``kind`` (a registered name or ``module:callable``).

    Raises:
        ConfigError: unknown kind (listing the known ones), or a ``module:callable`` that does
            not import.
    """
    if ":" in kind:
        return _from_callable(kind, where)
    spec = _REGISTERED.get(kind)
    if spec is not None:
        return spec
    specs = driver_specs()
    if kind in specs:
        return specs[kind]
    if kind in _ENTRY_POINT_ERRORS:
        raise ConfigError(f"{where}: {_ENTRY_POINT_ERRORS[kind]}")
    raise ConfigError(
        f"{where}: no driver {kind!r} on this machine; registered kinds: "
        + "; ".join(f"{s.name} ({s.description})" for s in sorted(specs.values(), key=_name))
        + f" (or name a factory as module:callable, or install one in the entry point group "
        f"{ENTRY_POINT_GROUP})"
    )


def _name(spec: DriverSpec) -> str:
    return spec.name


def check_driver_kind(kind: str, where: str, path: Sequence[str]) -> None:
    """Check, without importing any plugin, that a process whose ``sys.path`` is ``path`` will
    find driver ``kind``: a kind of this process, an entry point of a distribution on
    ``path``, or a ``module:callable`` whose top-level module is on ``path``.

    The supervisor of ``vind run`` calls it before it starts node processes, so that a
    misspelt kind is one clear error instead of a node restarting forever.

    Raises:
        ConfigError: the kind will not be found (listing the kinds that will).
    """
    if ":" in kind:
        top = kind.partition(":")[0].split(".")[0]
        if top not in sys.builtin_module_names and PathFinder.find_spec(top, list(path)) is None:
            raise ConfigError(
                f"{where}: cannot import {top!r} (no such module on the node processes' path)"
            )
        return
    if kind in _REGISTERED:
        return
    found = {
        ep.name: ep.value
        for dist in metadata.distributions(path=list(path))
        for ep in dist.entry_points.select(group=ENTRY_POINT_GROUP)
    }
    if kind in found:
        return
    known = sorted({*_REGISTERED, *found})
    raise ConfigError(
        f"{where}: no driver {kind!r} on this machine; registered kinds: {', '.join(known)} "
        f"(or name a factory as module:callable, or install one in the entry point group "
        f"{ENTRY_POINT_GROUP})"
    )


def check_known_options(sensor: Sensor) -> None:
    """Check the options of a sensor whose kind is built in or registered in this process
    (other kinds are checked by their node process, which imports them).

    Raises:
        ConfigError: an option the kind does not take, or a required one missing.
    """
    spec = _REGISTERED.get(sensor.params.driver.kind)
    if spec is not None:
        spec.check_options(sensor.name, sensor.params.driver.options)


def make_driver(node: Any, config: VindConfig, sensor: Sensor, start_ns: int) -> Driver:
    """The driver of a configured sensor, publishing on ``node``."""
    options = sensor.params.driver.options
    spec = driver_spec(sensor.params.driver.kind, where=f"sensors.{sensor.name}.driver.kind")
    spec.check_options(sensor.name, options)
    return spec.factory(node, config, sensor, options, start_ns)


def attach_drivers(node: Any, drivers: Iterable[Driver], period_s: float = 0.002) -> None:
    """Poll ``drivers`` on ``node``'s loop every ``period_s`` (they publish what is due).

    A driver whose data end (a simulated run's length, a recording's last message: one with
    an ``end_note``) leaves the node DEGRADED with that note as a lasting condition
    (:meth:`~vind.node.Node.set_condition`): the sensor is silent for good, and a node that
    says OK would hide it."""
    due = list(drivers)
    if not due:
        return
    ended: set[int] = set()

    def pump() -> None:
        now = node.clock.now_ns()
        for i, d in enumerate(due):
            d.poll(now)
            note = getattr(d, "end_note", None)
            if note is None or i in ended or not d.done:
                continue
            ended.add(i)
            log.warning("%s: %s", node.name, note)
            node.set_condition(f"driver {i}", note)

    node.timer(period_s, pump)


# --- the built-in drivers -----------------------------------------------------------------------


class PacedDriver:
    """Publishes time-ordered (topic, message) pairs when the wall clock reaches their stamp.

    The base of drivers whose data are known ahead (simulated, recorded): build the items, and
    the node's timer (:func:`attach_drivers`) publishes each when it is due.

    Args:
        node: the node to publish on.
        sensor: the configured sensor (one publisher per stream topic).
        items: (topic, message) pairs sorted by stamp.
    """

    def __init__(self, node: Any, sensor: Sensor, items: list[tuple[str, SensorMessage]]) -> None:
        self.node = node
        self.sensor = sensor
        self._pubs = {}
        for stream in sensor.streams:
            self._pubs[stream.topic] = node.publisher(stream.topic, kind_from_name(stream.message))
        self._items = items
        self._i = 0
        self.published = 0
        #: what the node says once every item is published
        self.end_note = (
            f"{sensor.name}: no more data (its {sensor.params.driver.kind} driver ended)"
        )
        # skip what is already past (a restarted driver resumes at the present)
        now = node.clock.now_ns()
        while self._i < len(items) and items[self._i][1].stamp_ns < now - 50_000_000:
            self._i += 1

    def poll(self, now_ns: int) -> int:
        n = 0
        items = self._items
        while self._i < len(items) and items[self._i][1].stamp_ns <= now_ns:
            topic, msg = items[self._i]
            self._pubs[topic].publish(msg)
            self._i += 1
            n += 1
        self.published += n
        return n

    @property
    def done(self) -> bool:
        return self._i >= len(self._items)


def _stream_topic(sensor: Sensor, kind: MessageKind) -> str | None:
    for s in sensor.streams:
        if kind_from_name(s.message) is kind:
            return s.topic
    return None


#: vind.observers.attitude_producer.ATTITUDE_PRODUCERS, named here so that a node whose sensors
#: have no attitude producer does not import the observers at start
_ATTITUDE_PRODUCERS = ("mahony", "attitude")


def attitude_producer(sensor: Sensor) -> AttitudeProducer:
    """The settings of a sensor's attitude producer (``producer: mahony`` / ``attitude``) from
    its ``producer_options``, its IMU noise and its rate.

    Raises:
        ConfigError: The sensor has no attitude producer.
    """
    from vind.observers.attitude_producer import AttitudeProducer

    if sensor.producer not in _ATTITUDE_PRODUCERS:
        raise ConfigError(
            f"sensors.{sensor.name}.producer: expected one of {', '.join(_ATTITUDE_PRODUCERS)}, "
            f"got {sensor.producer}"
        )
    o = sensor.params.producer_options
    imu = sensor.params.imu
    defaults = AttitudeProducer(sensor.producer)
    gyro_noise = (
        o.gyro_noise_density
        if o is not None and o.gyro_noise_density is not None
        else (imu.gyro_noise_density if imu is not None else defaults.gyro_noise_density)
    )

    def pick(name: str) -> Any:
        value = getattr(o, name) if o is not None else None
        return getattr(defaults, name) if value is None else value

    return AttitudeProducer(
        sensor.producer,
        kp=float(pick("kp")),
        ki=float(pick("ki")),
        tau_acc_s=pick("tau_acc_s"),
        gyro_noise_density=float(gyro_noise),
        gyro_bias_sigma_rad_s=float(pick("gyro_bias_sigma_rad_s")),
        initial_yaw_rad=float(pick("initial_yaw_rad")),
        rate_hz=float(sensor.params.rate_hz),
    )


def attitude_imu_topic(sensor: Sensor) -> str:
    """The recorded IMU an attitude producer reads in replay: ``driver.options.topic`` (a
    replay driver), else ``driver.options.sensor`` (a sim driver's scenario IMU), else the
    sensor's own topic."""
    opts = sensor.params.driver.options
    return str(opts.get("topic", opts.get("sensor", sensor.topic)))


def _imu_batches(
    sensor: Sensor, messages: Sequence[SensorMessage], source: str
) -> tuple[MessageBatch, MessageBatch]:
    """A simulated IMU's gyro (Twist3D) and accelerometer (Accel3D) messages as batches."""
    gyro = [m for m in messages if m.kind is MessageKind.TWIST3D]
    accel = [m for m in messages if m.kind is MessageKind.ACCEL3D]
    if not gyro or not accel:
        raise ConfigError(
            f"sensors.{sensor.name}.producer: {sensor.producer} reads an IMU's gyro and "
            f"accelerometer, but the simulated {source!r} publishes "
            f"{', '.join(sorted({m.kind.value for m in messages})) or 'nothing'}"
        )
    return MessageBatch.from_messages(gyro), MessageBatch.from_messages(accel)


class SimDriver(PacedDriver):
    """A simulated sensor of a :mod:`vind.sim` scenario, published in real time.

    Options: see :data:`SIM`. Every process simulates the same seeded run, so sensors in
    different processes see one trajectory; sim time 0 is ``start_ns`` on the wall clock (given
    by the launcher).
    """

    def __init__(
        self, node: Any, sensor: Sensor, options: Mapping[str, Any], start_ns: int
    ) -> None:
        from vind.sim import scenarios, simulate

        name = str(options.get("scenario", "pioneer_paper"))
        factory = getattr(scenarios, f"{name}_scenario", None) or getattr(scenarios, name, None)
        if factory is None:
            raise ConfigError(
                f"sensors.{sensor.name}.driver.options.scenario: unknown scenario {name!r}"
            )
        duration = float(options.get("duration_s", 120.0))
        ended = (
            f"{sensor.name}: its simulated run ended at {duration:g} s "
            f"(sensors.{sensor.name}.driver.options.duration_s sets how long it runs)"
        )
        scenario = factory(duration)
        source = str(options.get("sensor", sensor.name))
        names = [s.name for s in scenario.sensors]
        if source not in names:
            raise ConfigError(
                f"sensors.{sensor.name}.driver.options.sensor: scenario {name} has no sensor "
                f"{source!r} (it has {', '.join(sorted(names))})"
            )
        # simulate only this sensor: each sensor draws from its own seeded generator, so its
        # data equal those of the whole scenario's run (other processes simulate the others)
        only = tuple(s for s in scenario.sensors if s.name == source)
        outages = options.get("outages", True)
        if not isinstance(outages, bool):
            raise ConfigError(
                f"sensors.{sensor.name}.driver.options.outages: expected true or false, "
                f"got {outages!r}"
            )
        if not outages:
            only = tuple(dataclasses.replace(s, dropouts=()) for s in only)
        sim = simulate(
            dataclasses.replace(scenario, sensors=only), seed=int(options.get("seed", 0))
        )
        messages = sim.streams[source]
        if sensor.producer in _ATTITUDE_PRODUCERS:
            # the producer runs here, in the sensor's node, on the simulated IMU's samples
            from vind.observers.attitude_producer import attitude_messages

            gyro, accel = _imu_batches(sensor, messages, source)
            batch = attitude_messages(
                attitude_producer(sensor),
                gyro,
                accel,
                kind_from_name(sensor.message),
                frame_id=source,
                source_id=sensor.name,
            )
            items_a = [(sensor.topic, m.shifted(start_ns)) for m in batch]
            super().__init__(node, sensor, items_a)
            self.end_note = ended
            return
        if sensor.message == "Range":  # a beacon system's raw ranges instead of its positions
            (simulated,) = only
            range_messages = getattr(simulated, "range_messages", None)
            if range_messages is None:
                raise ConfigError(
                    f"sensors.{sensor.name}: the simulated {source!r} measures no ranges"
                )
            messages = range_messages(sim.samples[source], beacon_position=False)
        # the topic of each kind once: a sensor's streams are rebuilt on every access, and an
        # IMU simulated for minutes has tens of thousands of messages
        topics = {kind: _stream_topic(sensor, kind) for kind in {m.kind for m in messages}}
        if sensor.message != "imu":
            only_kind = kind_from_name(sensor.message)
            topics = {k: t for k, t in topics.items() if k is only_kind}
        items: list[tuple[str, SensorMessage]] = []
        for m in messages:
            topic = topics.get(m.kind)
            if topic is not None:
                items.append((topic, m.shifted(start_ns)))
        if not items:
            raise ConfigError(
                f"sensors.{sensor.name}: the simulated {source!r} publishes none of "
                f"{', '.join(s.message for s in sensor.streams)}"
            )
        super().__init__(node, sensor, items)
        self.end_note = ended


class ReplayDriver(PacedDriver):
    """A recorded stream published at ``rate`` × real time; the recording's first stamp is
    mapped to ``start_ns``. Options: see :data:`REPLAY`."""

    def __init__(
        self, node: Any, sensor: Sensor, options: Mapping[str, Any], start_ns: int
    ) -> None:
        from vind.interop import open_recording

        if "file" not in options:
            raise ConfigError(f"sensors.{sensor.name}.driver.options.file: expected a recording")
        rec = open_recording(str(options["file"]))
        rate = float(options.get("rate", 1.0))
        if not rate > 0:
            raise ConfigError(f"sensors.{sensor.name}.driver.options.rate: expected > 0")
        topic = str(options.get("topic", sensor.topic))
        t0 = rec.start_ns
        items: list[tuple[str, SensorMessage]] = []
        if sensor.producer in _ATTITUDE_PRODUCERS:
            # the producer runs here, in the sensor's node, on the recorded IMU's samples
            from vind.observers.attitude_producer import attitude_messages

            produced = attitude_messages(
                attitude_producer(sensor),
                rec.stream(f"{topic}#gyro"),
                rec.stream(f"{topic}#accel"),
                kind_from_name(sensor.message),
                frame_id=topic,
                source_id=sensor.name,
            )
            for m in produced:
                stamp = start_ns + round((m.stamp_ns - t0) / rate)
                items.append((sensor.topic, m.shifted(stamp - m.stamp_ns)))
            super().__init__(node, sensor, items)
            return
        for stream in sensor.streams:
            kind = kind_from_name(stream.message)
            part = (
                ("gyro" if stream.topic.endswith("/gyro") else "accel")
                if sensor.message == "imu"
                else str(
                    options.get(
                        "part", {"Pose": "pose", "Twist": "twist"}.get(kind.value[:-2], "accel")
                    )
                )
            )
            batch: MessageBatch = rec.stream(f"{topic}#{part}")
            for i in range(len(batch)):
                m = batch.message(i)
                stamp = start_ns + round((m.stamp_ns - t0) / rate)
                items.append((stream.topic, m.shifted(stamp - m.stamp_ns)))
        items.sort(key=lambda tm: tm[1].stamp_ns)
        super().__init__(node, sensor, items)


#: The ``sim`` driver kind.
SIM = DriverSpec(
    "sim",
    "a sensor of a vind.sim scenario, simulated and published in real time",
    (
        DriverParameter("scenario", "the vind.sim scenario", "pioneer_paper"),
        DriverParameter("sensor", "the scenario's sensor (default: the configured sensor's name)"),
        DriverParameter("seed", "the simulation's seed (the same in every process)", 0),
        DriverParameter("duration_s", "the simulated run's length [s]", 120.0),
        DriverParameter(
            "outages",
            "keep the scenario's scripted outages (the Pioneer's Hexamite is silent from 30 to "
            "35 s); false: steady data, single lost messages only",
            True,
        ),
        # configurations name the preset for the reader's benefit (examples/pioneer); the
        # scenario already builds its sensor from it
        DriverParameter(
            "preset", "the vind.sim sensor preset (informational: the scenario defines it)"
        ),
    ),
    lambda node, _config, sensor, options, start_ns: SimDriver(node, sensor, options, start_ns),
)

#: The ``replay`` driver kind.
REPLAY = DriverSpec(
    "replay",
    "a recorded stream published at rate x real time",
    (
        # ``vind replay`` binds sensors to a recording given on its command line, so a replay
        # driver's configuration may leave ``file`` out; ``vind run`` then refuses it (below)
        DriverParameter("file", "the recording (any format vind.interop reads)"),
        DriverParameter("topic", "the recording's source (default: the sensor's topic)"),
        DriverParameter("part", "the stream's part: pose, twist, accel, orientation, ..."),
        DriverParameter("rate", "playback speed, x real time", 1.0),
    ),
    lambda node, _config, sensor, options, start_ns: ReplayDriver(node, sensor, options, start_ns),
)

register_driver(SIM)
register_driver(REPLAY)


# --- device drivers (their modules are imported when such a driver starts) ----------------------


def _mavlink(
    node: Any, config: VindConfig, sensor: Sensor, options: Mapping[str, Any], start_ns: int
) -> Driver:
    from vind.node.mavlink import make_mavlink_driver

    return make_mavlink_driver(node, config, sensor, options, start_ns)


def _nmea(
    node: Any, config: VindConfig, sensor: Sensor, options: Mapping[str, Any], start_ns: int
) -> Driver:
    from vind.node.nmea import make_nmea_driver

    return make_nmea_driver(node, config, sensor, options, start_ns)


def _process(
    node: Any, config: VindConfig, sensor: Sensor, options: Mapping[str, Any], start_ns: int
) -> Driver:
    from vind.node.process_driver import make_process_driver

    return make_process_driver(node, config, sensor, options, start_ns)


class ElsewhereDriver:
    """The driver of an ``external`` sensor: its data are published by a program of the user's
    (a :class:`~vind.node.Node`) that ``vind run`` does not start, so there is nothing to do
    here; the launcher starts no process for a node made of such sensors only."""

    def poll(self, now_ns: int) -> int:
        return 0

    @property
    def done(self) -> bool:
        return True


#: The ``mavlink`` driver kind.
MAVLINK = DriverSpec(
    "mavlink",
    "a MAVLink board (ArduPilot, PX4, ArduIMU) over serial or UDP: IMU, attitude or GNSS",
    (
        DriverParameter(
            "device",
            "serial device path (/dev/ttyACM0) or udp://HOST:PORT to listen on",
            required=True,
        ),
        DriverParameter("baud", "serial speed [baud]", 57600),
        DriverParameter(
            "board_frame",
            "frd: MAVLink's forward-right-down body and north-east-down attitude, published as "
            "forward-left-up / east-north-up; flu: published as they come",
            "frd",
        ),
        DriverParameter("system_id", "only messages from this MAVLink system id (default: any)"),
        DriverParameter("gnss_message", "GPS_RAW_INT or GLOBAL_POSITION_INT", "GPS_RAW_INT"),
        DriverParameter(
            "raw_accel_scale", "RAW_IMU accelerometer unit [m/s² per count]", 9.80665e-3
        ),
        DriverParameter("raw_gyro_scale", "RAW_IMU gyroscope unit [rad/s per count]", 1e-3),
        DriverParameter("uere_m", "GNSS σ per unit of DOP when h_acc is not sent [m]", 4.0),
        DriverParameter("reconnect_s", "how often a missing device is tried again [s]", 1.0),
    ),
    _mavlink,
)

#: The ``nmea`` driver kind.
NMEA = DriverSpec(
    "nmea",
    "an NMEA 0183 GNSS receiver (GGA/RMC/GST) over serial, TCP or a file, as local positions",
    (
        DriverParameter(
            "device",
            "serial device path, tcp://HOST:PORT, or a file (replayed) / FIFO",
            required=True,
        ),
        DriverParameter("baud", "serial speed [baud]", 9600),
        DriverParameter(
            "uere_m", "σ_horizontal = HDOP × uere_m when the receiver sends no GST [m]", 4.0
        ),
        DriverParameter("gst_wait_s", "how long a GGA waits for its epoch's GST [s]", 0.5),
        DriverParameter("require_checksum", "refuse sentences without a checksum", True),
        DriverParameter("rate", "a file's playback speed, x real time", 1.0),
        DriverParameter("reconnect_s", "how often a missing device is tried again [s]", 1.0),
    ),
    _nmea,
)

#: The ``process`` driver kind.
PROCESS = DriverSpec(
    "process",
    "a sensor program of yours, started by the node, writing one JSON message per line",
    (
        DriverParameter(
            "command",
            "the program and its arguments (a list, or a string split like a shell); "
            "the word {python} stands for this Python",
            required=True,
        ),
        DriverParameter("cwd", "its working directory (relative: to where the node started)"),
        DriverParameter("env", "environment variables to add (a mapping)"),
        DriverParameter(
            "restart_s", "delay before a program that exited is started again [s]", 1.0
        ),
    ),
    _process,
)

#: The ``external`` driver kind.
EXTERNAL = DriverSpec(
    "external",
    "published by a program outside vind run (your own Node); vind run starts nothing for it",
    (),
    lambda _node, _config, _sensor, _options, _start_ns: ElsewhereDriver(),
)

#: The kinds that read a device given by their ``device`` option.
DEVICE_KINDS = ("mavlink", "nmea")

for _spec in (MAVLINK, NMEA, PROCESS, EXTERNAL):
    register_driver(_spec)


def check_drivers(
    config: VindConfig, *, offline: bool = False
) -> list[tuple[tuple[str, ...], str]]:
    """What keeps the configuration's drivers from starting on this machine, as (key path,
    message) pairs: a kind that no process will find, an option the kind does not take or a
    required one missing, a ``module:callable`` that does not import, and unless ``offline``
    a device (serial port, file) of a device driver that is not there or not readable, or a
    sensor program that is not found, or a replay driver's recording that is not there. (Keys
    and other files are the loader's checks.)

    Built-in and registered kinds are checked here; entry points and ``module:callable``
    kinds are looked up on this process's ``sys.path`` (which ``vind run`` gives its node
    processes) without importing a plugin.
    """
    from vind.node.devices import device_problem

    out: list[tuple[tuple[str, ...], str]] = []
    path = list(sys.path)
    for name in config.sensor_names:
        sensor = config.sensor(name)
        d = sensor.params.driver
        base = ("parameters", "sensors", name, "driver")
        kind = d.kind
        spec = _REGISTERED.get(kind)
        if spec is None:
            try:
                check_driver_kind(kind, "driver.kind", path)
            except ConfigError as err:
                out.append(((*base, "kind"), str(err).removeprefix("driver.kind: ")))
            continue
        try:
            spec.check_options(name, d.options)
        except ConfigError as err:
            # "sensors.<name>.driver.options[.<option>]: message" → that key path, that message
            where, _, msg = str(err).partition(": ")
            out.append((("parameters", *where.split(".")), msg))
            continue
        if offline:
            continue
        if kind in DEVICE_KINDS:
            problem = device_problem(d.options.get("device"))
            if problem is not None:
                out.append(((*base, "options", "device"), problem))
        elif kind == "process":
            problem = _program_problem(d.options.get("command"))
            if problem is not None:
                out.append(((*base, "options", "command"), problem))
        elif kind == "replay" and "file" in d.options:
            # the node process opens it as given, from the working directory vind run has
            file = Path(str(d.options["file"]))
            if not file.exists():
                out.append(
                    (
                        (*base, "options", "file"),
                        f"no recording {str(file)!r} on this machine (from {Path.cwd()})",
                    )
                )
    return out


def _program_problem(command: Any) -> str | None:
    import shlex
    import shutil

    if isinstance(command, str):
        words = shlex.split(command)
    elif isinstance(command, list | tuple) and all(isinstance(w, str) for w in command):
        words = list(command)
    else:
        return f"expected a command line (a string or a list of strings), got {command!r}"
    if not words:
        return "expected a command line, got an empty one"
    program = words[0]
    if program == "{python}":
        return None
    if shutil.which(program) is None:
        return f"no program {program!r} on this machine (not found on PATH, not an executable)"
    return None
