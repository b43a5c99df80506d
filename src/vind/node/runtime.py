"""Live nodes from a configuration: filter nodes and a node process.

* :func:`node_options` maps the configuration's transport, directory and security sections
  onto the middleware's options.
* :class:`FilterNode` runs one configured filter on a :class:`~vind.node.Node`: it subscribes to
  the sensors the configuration names, routes each by role into a
  :class:`~vind.fusion.FusionCore` (the same core ``vind replay`` uses), publishes
  ``Estimate`` at the output rate (optionally predicted to now), per-sensor
  ``FilterDiagnostics`` every second, and listens for set-pose (``<topic>/set_pose``: Pose2D for
  a planar model, Pose3D otherwise) and reset (``<topic>/reset``, a Header).
* :func:`run_node_process` is what each process of ``vind run`` executes: the drivers
  (:mod:`vind.node.drivers`) and filter nodes the configuration places in one node.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vind.config import VindConfig
from vind.errors import ConfigError, VindError
from vind.fusion import FusionCore, Outcome
from vind.fusion.plan import FusionPlan, build_fusion
from vind.geometry import euler_zyx_from_quat
from vind.msg import (
    Estimate,
    FilterDiagnostics,
    Header,
    MessageKind,
    SensorMessage,
)
from vind.node.drivers import attach_drivers, make_driver

__all__ = ["FilterNode", "node_options", "run_node_process"]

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
        names = set(self.core.motion_model.state_names)
        #: what ``<topic>/set_pose`` takes: the filter's natural pose (planar: no height state)
        self.set_pose_kind = MessageKind.POSE3D if names & {"z", "pz"} else MessageKind.POSE2D
        node.subscribe(f"{self.plan.topic}/set_pose", self._on_set_pose, self.set_pose_kind)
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
        """Set the pose part of the state from the filter's natural pose message (Pose2D: x, y,
        yaw; Pose3D: position and orientation): each component the message's mask uses
        replaces its state, with the message's variance and no correlation."""
        mm = self.core.motion_model
        x = self.core.belief.x.copy()
        P = self.core.belief.P.copy()
        names = mm.state_names
        cov = msg.covariance
        pos = ("x", "y", "z") if "x" in names else ("px", "py", "pz")
        values: list[tuple[str, float, float]] = []  # (state, value, variance)
        if msg.kind is MessageKind.POSE2D:
            for i, n in enumerate((pos[0], pos[1], "yaw")):
                if msg.mask >> i & 1:
                    values.append((n, float(msg.values[i]), float(cov[i, i])))
        else:
            for i, n in enumerate(pos):
                if msg.mask >> i & 1:
                    values.append((n, float(msg.values[i]), float(cov[i, i])))
            if msg.mask & 0b111000 and np.all(np.isfinite(msg.values[3:])):
                if "qw" in names:
                    k = names.index("qw")
                    x[k : k + 4] = msg.values[3:]
                else:
                    yaw, pitch, roll = (float(v) for v in euler_zyx_from_quat(msg.values[3:]))
                    for i, (n, v) in enumerate((("roll", roll), ("pitch", pitch), ("yaw", yaw))):
                        if msg.mask >> (3 + i) & 1:
                            values.append((n, v, float(cov[3 + i, 3 + i])))
        for n, v, var in values:
            if n not in names:
                continue
            x[names.index(n)] = v
            e = mm.error_names.index(n)
            P[e, :] = 0.0
            P[:, e] = 0.0
            P[e, e] = max(var, 1e-12)
        self.core.set_state(x, P)
        log.info("%s: pose set by %s", self.name, msg.source_id or "set_pose")

    def _on_reset(self, _header: Any) -> None:
        self.core.reset(self._x0, self._P0)
        log.info("%s: reset to its initial state", self.name)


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
    drivers: list[Any] = []
    try:
        for s in spec.sensors:
            drivers.append(make_driver(node, config, config.sensor(s), start))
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
        # drivers holding a device or a child program (process) let it go
        for d in drivers:
            close = getattr(d, "close", None)
            if close is not None:
                close()
    return 0
