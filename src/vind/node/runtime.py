"""Live nodes from a configuration: filter nodes, sensor drivers, and a node process.

* :func:`node_options` maps the configuration's transport, directory and security sections
  onto the middleware's options.
* :class:`FilterNode` runs one configured filter on a :class:`~vind.node.Node`: it subscribes to
  the sensors the configuration names, routes each by role into a
  :class:`~vind.fusion.FusionCore` (the same core ``vind replay`` uses), publishes
  ``Estimate`` at the output rate (optionally predicted to now), per-sensor
  ``FilterDiagnostics`` every second, and listens for set-pose (``<topic>/set_pose``, Pose3D)
  and reset (``<topic>/reset``, a Header).
* Drivers publish a sensor's data: ``sim`` (a :mod:`vind.sim` scenario's sensor, paced on the
  wall clock) and ``replay`` (a recorded stream, at ``rate`` × real time). Other kinds plug in
  with :func:`register_driver`.
* :func:`run_node_process` is what each process of ``vind run`` executes.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from vind.config import Sensor, VindConfig
from vind.errors import ConfigError, VindError
from vind.fusion import FusionCore, Outcome
from vind.fusion.plan import FusionPlan, build_fusion
from vind.geometry import euler_zyx_from_quat
from vind.msg import (
    Estimate,
    FilterDiagnostics,
    Header,
    MessageBatch,
    MessageKind,
    SensorMessage,
    kind_from_name,
)

__all__ = [
    "DRIVERS",
    "Driver",
    "FilterNode",
    "ReplayDriver",
    "SimDriver",
    "attach_drivers",
    "make_driver",
    "node_options",
    "register_driver",
    "run_node_process",
]

log = logging.getLogger(__name__)


def node_options(
    config: VindConfig,
    *,
    directory_endpoint: str | None = None,
    host: str | None = None,
    status_period_s: float = 1.0,
) -> Any:
    """The middleware's ``NodeOptions`` for a node of ``config``."""
    from vind.node.node import NodeOptions
    from vind.transport.options import DirectoryOptions, SecurityOptions, TransportOptions

    t = config.transport
    bind = "127.0.0.1"
    if host is not None and host in config.host_names and host != "localhost":
        bind = config.host_address(host)
    transport = TransportOptions(
        kind=t.kind,
        bind_host=bind,
        hwm=t.send_hwm,
        heartbeat_ivl_s=t.heartbeat_ivl_s,
        heartbeat_timeout_s=t.heartbeat_timeout_s,
        heartbeat_ttl_s=t.heartbeat_ttl_s,
        reconnect_ivl_s=t.reconnect_ivl_s,
        reconnect_ivl_max_s=t.reconnect_ivl_max_s,
        linger_s=t.linger_s,
        ipc_dir=Path(t.ipc_dir) if t.ipc_dir else None,
    )
    d = config.directory
    directory = DirectoryOptions(
        endpoint=directory_endpoint or d.endpoint,
        ttl_s=d.ttl_s,
        refresh_s=d.refresh_s,
        request_timeout_s=d.request_timeout_s,
        retries=d.retries,
    )
    s = config.security
    security = SecurityOptions(
        enabled=s.enabled,
        keys_dir=Path(s.keys_dir),
        topic_publishers=dict(s.allow),
    )
    return NodeOptions(
        transport=transport,
        directory=directory,
        security=security,
        status_period_s=status_period_s,
        host=host,
    )


# --- the filter node ----------------------------------------------------------------------------


@dataclass
class _StreamWatch:
    """Receive-side figures of one stream (rate and delay over a recent window)."""

    arrivals: deque[int] = field(default_factory=lambda: deque(maxlen=200))
    delays_s: deque[float] = field(default_factory=lambda: deque(maxlen=200))

    def rate_hz(self) -> float:
        a = self.arrivals
        if len(a) < 2 or a[-1] == a[0]:
            return 0.0
        return (len(a) - 1) / ((a[-1] - a[0]) * 1e-9)

    def mean_delay_s(self) -> float:
        return float(np.mean(self.delays_s)) if self.delays_s else math.nan


class FilterNode:
    """One configured filter running live on a node.

    Args:
        node: the :class:`~vind.node.Node` to run on (its loop runs the callbacks).
        config: the configuration.
        filter_name: which filter.
        plan: a prebuilt plan (default: built from the configuration).
    """

    def __init__(
        self,
        node: Any,
        config: VindConfig,
        filter_name: str,
        plan: FusionPlan | None = None,
    ) -> None:
        self.node = node
        self.plan = plan or build_fusion(config, filter_name)
        if self.plan.range_bindings:
            raise ConfigError(
                f"filters.{filter_name}: Range sensors "
                f"({', '.join(b.sensor for b in self.plan.range_bindings)}) are fused by "
                "vind replay only: ranges have no wire message; live, give the sensor a "
                "trilateration producer so that it publishes positions"
            )
        self.core: FusionCore = self.plan.core
        self.name = filter_name
        self.core.warm_up()  # compile the kernels before the node starts taking messages
        self._x0 = self.core.belief.x.copy()
        self._P0 = self.core.belief.P.copy()
        self._watch: dict[str, _StreamWatch] = {}
        self.outcomes: dict[str, dict[Outcome, int]] = {}
        self.estimates_published = 0
        self.last_estimate: Any = None
        for b in self.plan.bindings:
            self._watch[b.stream] = _StreamWatch()
            self.outcomes[b.stream] = {}
            node.subscribe(b.topic, self._make_callback(b.stream), b.kind)
        self._est_pub = node.publisher(self.plan.topic, Estimate)
        self._diag_pub = node.publisher(f"{self.plan.topic}/diagnostics", FilterDiagnostics)
        node.subscribe(f"{self.plan.topic}/set_pose", self._on_set_pose, MessageKind.POSE3D)
        node.subscribe(f"{self.plan.topic}/reset", self._on_reset, Header)
        node.timer(1.0 / self.plan.output_rate_hz, self.publish_estimate)
        node.timer(1.0, self.publish_diagnostics)

    def _make_callback(self, stream: str) -> Callable[[SensorMessage], None]:
        watch = self._watch[stream]
        counts = self.outcomes[stream]
        push = self.core.push
        clock = self.node.clock

        def on_message(msg: SensorMessage) -> None:
            now = clock.now_ns()
            watch.arrivals.append(now)
            watch.delays_s.append((now - msg.stamp_ns) * 1e-9)
            outcome = push(stream, msg)
            counts[outcome] = counts.get(outcome, 0) + 1

        return on_message

    def publish_estimate(self) -> None:
        """Publish the current estimate (predicted to now if configured)."""
        if self.core.stamp_ns is None:
            return
        now = self.node.clock.now_ns() if self.plan.predict_to_now else None
        est = self.core.estimate(
            now, frame_id=self.plan.world_frame, child_frame_id=self.plan.body_frame,
            filter=self.name,
        )  # fmt: skip
        self._est_pub.publish(est)
        self.last_estimate = est
        self.estimates_published += 1

    def diagnostics(self) -> Any:
        """The filter's ``FilterDiagnostics`` message now."""
        pb = FilterDiagnostics()
        now = self.node.clock.now_ns()
        pb.header.stamp_ns = now
        pb.header.source_id = self.name
        pb.filter = self.name
        missing = set(self.core.missing_sensors(now))
        for b in self.plan.bindings:
            st = self.core.stats[b.stream]
            d = pb.sensors.add()
            d.sensor = b.sensor
            d.stream = b.stream
            d.role = b.role
            d.received = st.received
            d.fused = st.applied
            d.rejected = st.gated
            d.late = st.late
            d.dropped = st.waiting + st.unusable + st.duplicate
            w = self._watch[b.stream]
            d.rate_hz = w.rate_hz()
            d.mean_delay_s = w.mean_delay_s()
            d.last_nis = st.last_nis
            d.mean_nis = st.mean_nis
            d.missing = b.sensor in missing
        return pb

    def publish_diagnostics(self) -> None:
        self._diag_pub.publish_raw(self.diagnostics())

    def _on_set_pose(self, msg: SensorMessage) -> None:
        """Set the pose part of the state (position, orientation) from a Pose3D."""
        mm = self.core.motion_model
        x = self.core.belief.x.copy()
        P = self.core.belief.P.copy()
        names = mm.state_names
        cov = msg.covariance
        pos = ("x", "y", "z") if "x" in names else ("px", "py", "pz")
        for i, n in enumerate(pos):
            if n in names and msg.mask >> i & 1:
                k = names.index(n)
                x[k] = msg.values[i]
                e = mm.error_names.index(n)
                P[e, :] = 0.0
                P[:, e] = 0.0
                P[e, e] = max(cov[i, i], 1e-12)
        if msg.mask & 0b111000 and np.all(np.isfinite(msg.values[3:])):
            if "qw" in names:
                k = names.index("qw")
                x[k : k + 4] = msg.values[3:]
            else:
                yaw, pitch, roll = (float(v) for v in euler_zyx_from_quat(msg.values[3:]))
                for i, (n, v) in enumerate((("roll", roll), ("pitch", pitch), ("yaw", yaw))):
                    if n in names and msg.mask >> (3 + i) & 1:
                        x[names.index(n)] = v
                        e = mm.error_names.index(n)
                        P[e, :] = 0.0
                        P[:, e] = 0.0
                        P[e, e] = max(cov[3 + i, 3 + i], 1e-12)
        self.core.set_state(x, P)
        log.info("%s: pose set by %s", self.name, msg.source_id or "set_pose")

    def _on_reset(self, _header: Any) -> None:
        self.core.reset(self._x0, self._P0)
        log.info("%s: reset to its initial state", self.name)


# --- drivers ------------------------------------------------------------------------------------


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
DRIVERS: dict[str, DriverFactory] = {}


def register_driver(kind: str, factory: DriverFactory) -> None:
    """Plug in a driver kind (``parameters.sensors.<name>.driver.kind``)."""
    DRIVERS[kind] = factory


class _PacedDriver:
    """Publishes time-ordered (topic, message) pairs when the wall clock reaches their stamp."""

    def __init__(self, node: Any, sensor: Sensor, items: list[tuple[str, SensorMessage]]) -> None:
        self.node = node
        self.sensor = sensor
        self._pubs = {}
        for stream in sensor.streams:
            self._pubs[stream.topic] = node.publisher(stream.topic, kind_from_name(stream.message))
        self._items = items
        self._i = 0
        self.published = 0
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


def _shifted(msg: SensorMessage, offset_ns: int) -> SensorMessage:
    return SensorMessage(
        msg.kind,
        msg.stamp_ns + offset_ns,
        msg.values,
        msg.covariance,
        msg.mask,
        msg.frame_id,
        msg.source_id,
        msg.seq,
        msg.clock,
    )


def _stream_topic(sensor: Sensor, kind: MessageKind) -> str | None:
    for s in sensor.streams:
        if kind_from_name(s.message) is kind:
            return s.topic
    return None


class SimDriver(_PacedDriver):
    """A simulated sensor of a :mod:`vind.sim` scenario, published in real time.

    Options: ``scenario`` (``pioneer_paper``), ``sensor`` (the scenario's sensor name; default
    the configured sensor's name), ``seed`` (0), ``duration_s`` (120). Every process simulates
    the same seeded run, so sensors in different processes see one trajectory; sim time 0 is
    ``start_ns`` on the wall clock (given by the launcher).
    """

    def __init__(
        self, node: Any, sensor: Sensor, options: Mapping[str, Any], start_ns: int
    ) -> None:
        from vind.sim import scenarios
        from vind.sim.recording import simulate

        name = str(options.get("scenario", "pioneer_paper"))
        factory = getattr(scenarios, f"{name}_scenario", None) or getattr(scenarios, name, None)
        if factory is None:
            raise ConfigError(
                f"sensors.{sensor.name}.driver.options.scenario: unknown scenario {name!r}"
            )
        duration = float(options.get("duration_s", 120.0))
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
        sim = simulate(
            dataclasses.replace(scenario, sensors=only), seed=int(options.get("seed", 0))
        )
        items: list[tuple[str, SensorMessage]] = []
        for m in sim.streams[source]:
            topic = _stream_topic(sensor, m.kind)
            if topic is None:
                continue
            if sensor.message != "imu" and kind_from_name(sensor.message) is not m.kind:
                continue
            items.append((topic, _shifted(m, start_ns)))
        if not items:
            raise ConfigError(
                f"sensors.{sensor.name}: the simulated {source!r} publishes none of "
                f"{', '.join(s.message for s in sensor.streams)}"
            )
        super().__init__(node, sensor, items)


class ReplayDriver(_PacedDriver):
    """A recorded stream published at ``rate`` × real time (options: ``file``, ``topic``,
    ``part``, ``rate`` (1.0)); the recording's first stamp is mapped to ``start_ns``."""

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
                items.append((stream.topic, _shifted(m, stamp - m.stamp_ns)))
        items.sort(key=lambda tm: tm[1].stamp_ns)
        super().__init__(node, sensor, items)


register_driver("sim", lambda node, _cfg, s, opts, start: SimDriver(node, s, opts, start))
register_driver("replay", lambda node, _cfg, s, opts, start: ReplayDriver(node, s, opts, start))


def make_driver(node: Any, config: VindConfig, sensor: Sensor, start_ns: int) -> Driver:
    """The driver of a configured sensor."""
    if sensor.message == "Range":
        raise ConfigError(
            f"sensors.{sensor.name}: a Range sensor has no live driver (ranges have no wire "
            "message); give it a trilateration producer to publish positions instead"
        )
    kind = sensor.params.driver.kind
    factory = DRIVERS.get(kind)
    if factory is None:
        raise ConfigError(
            f"sensors.{sensor.name}.driver.kind: no driver {kind!r} on this machine; known: "
            + ", ".join(sorted(DRIVERS))
        )
    return factory(node, config, sensor, sensor.params.driver.options, start_ns)


def attach_drivers(node: Any, drivers: list[Driver], period_s: float = 0.002) -> None:
    """Poll ``drivers`` on ``node``'s loop every ``period_s`` (they publish what is due)."""
    if not drivers:
        return

    def pump() -> None:
        now = node.clock.now_ns()
        for d in drivers:
            d.poll(now)

    node.timer(period_s, pump)


# --- one node process ---------------------------------------------------------------------------


def run_node_process(
    config: VindConfig,
    node_name: str,
    *,
    directory_endpoint: str | None = None,
    start_ns: int | None = None,
    duration_s: float | None = None,
) -> int:
    """Run the drivers and filters the configuration places in ``node_name`` until SIGINT or
    SIGTERM (or ``duration_s``); returns the exit code."""
    from vind.node.node import Node

    nodes = config.nodes()
    if node_name not in nodes:
        raise ConfigError(
            f"no node {node_name!r} in the configuration; it has {', '.join(sorted(nodes))}"
        )
    spec = nodes[node_name]
    opts = node_options(config, directory_endpoint=directory_endpoint, host=spec.host)
    node = Node(node_name, opts)
    start = start_ns if start_ns is not None else time.time_ns()
    try:
        drivers = [make_driver(node, config, config.sensor(s), start) for s in spec.sensors]
        filters = [FilterNode(node, config, f) for f in spec.filters]
        attach_drivers(node, drivers)
        log.info("node %s: %d driver(s), %d filter(s)", node_name, len(drivers), len(filters))
        if duration_s is not None:
            node.timer(duration_s, node.stop, oneshot=True)
        node.run_until_signal()
    except VindError:
        raise
    finally:
        node.close()
    return 0
