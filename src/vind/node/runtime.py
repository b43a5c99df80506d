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

import dataclasses
import logging
import math
import time
import zipfile
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from vind.config import VindConfig
from vind.config.schema import ValueLimits
from vind.errors import ConfigError, VindError
from vind.geometry import euler_zyx_from_quat
from vind.layouts import MESSAGE_LAYOUTS
from vind.msg import (
    Estimate,
    EstimateFlag,
    FilterDiagnostics,
    Header,
    MessageKind,
    SensorMessage,
)
from vind.msg.validation import indefinite
from vind.node.drivers import attach_drivers, make_driver
from vind.node.policy import security_options

if TYPE_CHECKING:
    # imported when a filter node is built: a sensor node never loads the fusion core (numba)
    from vind.fusion import FusionCore, Outcome
    from vind.fusion.plan import FusionPlan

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
    from vind.transport.options import DirectoryOptions, TransportOptions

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
    return NodeOptions(
        transport=transport,
        directory=directory,
        security=security_options(config),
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


def value_bounds(limits: ValueLimits) -> dict[MessageKind, np.ndarray]:
    """Per message kind, the largest plausible |value| of each of its values (by unit;
    unitless values such as a quaternion or a beacon id: unbounded)."""
    by_unit = {
        "m": limits.position_m,
        "rad": limits.angle_rad,
        "m/s": limits.velocity_m_s,
        "rad/s": limits.angular_rate_rad_s,
        "m/s²": limits.accel_m_s2,
        "rad/s²": limits.angular_accel_rad_s2,
    }
    return {
        kind: np.array([by_unit.get(u, math.inf) for u in lay.value_units], dtype=np.float64)
        for kind, lay in MESSAGE_LAYOUTS.items()
    }


def belief_healthy(x: np.ndarray, P: np.ndarray) -> bool:
    """A belief a filter may go on from: finite, and P symmetric positive semi-definite (the
    messages' test, :func:`vind.msg.validation.indefinite`: a state the filter holds fixed may
    have no variance)."""
    if not (np.isfinite(x).all() and np.isfinite(P).all()):
        return False
    scale = max(float(np.abs(np.diag(P)).max(initial=0.0)), 1e-300)
    # np.allclose(P, P.T, rtol=1e-6, atol=1e-9 * scale) on finite values, without its overhead
    # (a filter publishing on every update checks its belief a thousand times a second)
    if (np.abs(P - P.T) > 1e-9 * scale + 1e-6 * np.abs(P.T)).any():
        return False
    return not bool(indefinite((0.5 * (P + P.T))[None])[0][0])


#: How long after a self re-initialisation the filter's estimates carry the DIVERGED flag [s].
DIVERGED_FLAG_S = 1.0
#: How often a filter under ``vind run`` leaves its belief for a restarted process [s]: a
#: SIGKILL loses at most this much of it.
STATE_SAVE_PERIOD_S = 0.1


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
        *,
        state_path: Path | None = None,
    ) -> None:
        self.node = node
        from vind.fusion.plan import build_fusion

        self.plan = plan or build_fusion(config, filter_name)
        self.core: FusionCore = self.plan.core
        self.name = filter_name
        self.core.warm_up()  # compile the kernels before the node starts taking messages
        self._x0 = self.core.belief.x.copy()
        self._P0 = self.core.belief.P.copy()
        params = config.filter(filter_name).params
        self.state_path = state_path
        self._next_save_s = 0.0
        #: the estimate this filter resumed from at start (x, stamp_ns), None if it did not
        self.resumed_from: tuple[np.ndarray, int] | None = None
        if state_path is not None and params.resume_max_age_s > 0 and node.clock.live:
            self._resume(state_path, int(params.resume_max_age_s * 1e9))
        self._ahead_ns = int(params.stamp_ahead_s * 1e9)
        self._max_age_ns = int(params.stamp_max_age_s * 1e9)
        self._bounds = value_bounds(params.limits)
        self._max_variance = params.limits.variance
        #: the last belief that passed :func:`belief_healthy` at a publication (x, P)
        self.last_good: tuple[np.ndarray, np.ndarray] | None = None
        #: self re-initialisations after a non-finite or indefinite belief
        self.recoveries = 0
        self._diverged_until = -math.inf
        #: per stream, messages refused before the filter, by reason
        self.refused: dict[str, dict[str, int]] = {}
        #: per stream, how far ahead of the node's clock its last refused "future" stamp was [s]
        self.clock_ahead_s: dict[str, float] = {}
        self._watch: dict[str, _StreamWatch] = {}
        self.outcomes: dict[str, dict[Outcome, int]] = {}
        self.estimates_published = 0
        self.last_estimate: Any = None
        self._period_s = 1.0 / self.plan.output_rate_hz
        self._published_stamp: int | None = None
        self._published_mono = -math.inf
        self._publish_pending = False
        for b in self.plan.bindings:
            self._watch[b.stream] = _StreamWatch()
            self.outcomes[b.stream] = {}
            self.refused[b.stream] = {}
            node.subscribe(b.topic, self._make_callback(b.stream), b.kind)
        self._est_pub = node.publisher(self.plan.topic, Estimate)
        self._diag_pub = node.publisher(f"{self.plan.topic}/diagnostics", FilterDiagnostics)
        names = set(self.core.motion_model.state_names)
        #: what ``<topic>/set_pose`` takes: the filter's natural pose (planar: no height state)
        self.set_pose_kind = MessageKind.POSE3D if names & {"z", "pz"} else MessageKind.POSE2D
        node.subscribe(f"{self.plan.topic}/set_pose", self._on_set_pose, self.set_pose_kind)
        node.subscribe(f"{self.plan.topic}/reset", self._on_reset, Header)
        node.timer(self._period_s, self._on_timer)
        node.timer(1.0, self.publish_diagnostics)

    def _resume(self, path: Path, max_age_ns: int) -> None:
        """Start from the last estimate a previous process of this filter left (if recent and
        of this model). Its covariance gets the initial covariance added: the robot moved while
        the filter was down, and a belief as tight as the last one would gate the measurements
        that tell where it went."""
        if not path.is_file():
            return
        try:
            loaded = np.load(path, allow_pickle=False)
            if not isinstance(loaded, np.lib.npyio.NpzFile):
                raise ValueError("not an .npz archive")
            with loaded as f:
                x, P = f["x"].astype(np.float64), f["P"].astype(np.float64)
                stamp_ns = int(f["stamp_ns"])
                names = tuple(str(n) for n in f["names"])
        except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as err:
            log.warning("%s: last estimate %s unreadable (%s): initial state", self.name, path, err)
            return
        age_ns = self.node.clock.now_ns() - stamp_ns
        if names != tuple(self.core.motion_model.state_names):
            log.warning("%s: last estimate %s is of another model: initial state", self.name, path)
            return
        if x.shape != self._x0.shape or P.shape != self._P0.shape or not belief_healthy(x, P):
            log.warning(
                "%s: last estimate %s is not a valid belief: initial state", self.name, path
            )
            return
        if not 0 <= age_ns <= max_age_ns:
            log.info("%s: last estimate %.1f s old: initial state", self.name, age_ns * 1e-9)
            return
        self.core.reset(x, P + self._P0)
        self.resumed_from = (x.copy(), stamp_ns)
        log.warning(
            "%s: resumed from its last estimate (%.2f s old) at %s",
            self.name,
            age_ns * 1e-9,
            np.array2string(x[: min(3, len(x))], precision=3),
        )

    def _save(self, stamp_ns: int) -> None:
        """Leave the belief for a restarted process (atomically: a kill mid-write leaves the
        previous file)."""
        path = self.state_path
        assert path is not None
        b = self.core.belief
        tmp = path.with_name(path.name + ".tmp")
        try:
            with tmp.open("wb") as out:
                np.savez(
                    out,
                    x=b.x,
                    P=b.P,
                    stamp_ns=np.int64(stamp_ns),
                    names=np.array(self.core.motion_model.state_names),
                )
            tmp.replace(path)
        except OSError as err:
            self.node.set_error(f"{self.name}: cannot save its last estimate to {path}: {err}")

    def _refuse(self, stream: str, reason: str, detail: str) -> None:
        """Count a message refused before the filter and say why in the node's status."""
        counts = self.refused[stream]
        counts[reason] = counts.get(reason, 0) + 1
        note = getattr(self.node, "note_rejection", None)
        if note is not None:
            note(reason)
        self.node.set_error(f"{self.name}: {stream}: {reason}: {detail}")

    def _implausible(self, msg: SensorMessage) -> str | None:
        """Why a message's values or variances are beyond the filter's plausibility bounds
        (None if they are within)."""
        v = np.abs(msg.values)
        bound = self._bounds[msg.kind]
        over = v > bound  # NaN (a masked-out value) compares False
        if over.any():
            i = int(np.flatnonzero(over)[0])
            name = MESSAGE_LAYOUTS[msg.kind].value_names[i]
            return f"{name} = {msg.values[i]:.6g}, beyond ±{bound[i]:.6g}"
        var = np.diag(msg.covariance)
        if (var > self._max_variance).any():
            return f"a variance of {float(var.max()):.6g}, beyond {self._max_variance:.6g}"
        return None

    def _make_callback(self, stream: str) -> Callable[[SensorMessage], None]:
        watch = self._watch[stream]
        counts = self.outcomes[stream]
        push = self.core.push
        clock = self.node.clock
        offset_ns = self.core.time_offset_ns(stream)
        ahead_ns = self._ahead_ns
        # a replay clock runs ahead of a paced replay's backlog by design: age is judged on a
        # live clock only (a stamp ahead of a replay clock is still refused)
        max_age_ns = self._max_age_ns if clock.live else 2**63
        on_update = self.plan.publish_on_update

        def on_message(msg: SensorMessage) -> None:
            now = clock.now_ns()
            # stamps are checked against this node's clock (the replay clock in a replay)
            # before the core sees them: one stamp far ahead would make every real message
            # late, and a prediction across it would hold the loop
            stamp = msg.stamp_ns + offset_ns
            if stamp - now > ahead_ns:
                ahead = (stamp - now) * 1e-9
                self.clock_ahead_s[stream] = ahead
                self._refuse(
                    stream, "future", f"stamp {ahead:.3f} s ahead of this node's clock "
                    f"(tolerance {ahead_ns * 1e-9:g} s): the sensor's clock is off",
                )  # fmt: skip
                return
            if now - stamp > max_age_ns:
                self._refuse(
                    stream, "stale", f"stamp {(now - stamp) * 1e-9:.3f} s old at arrival "
                    f"(limit {max_age_ns * 1e-9:g} s)",
                )  # fmt: skip
                return
            why = self._implausible(msg)
            if why is not None:
                self._refuse(stream, "implausible", why)
                return
            watch.arrivals.append(now)
            watch.delays_s.append((now - msg.stamp_ns) * 1e-9)
            outcome = push(stream, msg)
            counts[outcome] = counts.get(outcome, 0) + 1
            if on_update and not self._publish_pending:
                # once the loop has taken what is queued: one estimate per message while the
                # node keeps up, one per batch when it falls behind (an estimate per message
                # costs five pushes, and would keep it behind for good)
                self._publish_pending = True
                self.node.call_soon(self._publish_update)

        return on_message

    def check_belief(self) -> bool:
        """Detect a belief that went non-finite or indefinite and re-initialise the filter from
        its last good belief (or its initial state if it never had one): returns True if it
        had to. The estimates of the next :data:`DIVERGED_FLAG_S` carry the DIVERGED flag."""
        b = self.core.belief
        if belief_healthy(b.x, b.P):
            return False
        self.recoveries += 1
        self._diverged_until = time.monotonic() + DIVERGED_FLAG_S
        note = getattr(self.node, "note_rejection", None)
        if note is not None:
            note("diverged")
        if self.last_good is not None:
            self.core.set_state(*self.last_good)
            source = "its last good belief"
        else:
            self.core.reset(self._x0, self._P0)
            source = "its initial state"
        self.node.set_error(f"{self.name}: belief diverged; re-initialised from {source}")
        log.warning("%s: belief diverged; re-initialised from %s", self.name, source)
        return True

    def _publish_update(self) -> None:
        self._publish_pending = False
        if self.core.stamp_ns != self._published_stamp:
            self.publish_estimate(predict=False)  # the belief is at the newest message

    def _on_timer(self) -> None:
        # publishing on update, the timer only fills the gaps between messages
        if self.plan.publish_on_update and time.monotonic() - self._published_mono < self._period_s:
            return
        self.publish_estimate()

    def publish_estimate(self, predict: bool = True) -> None:
        """Publish the current estimate (predicted to now if configured and ``predict``)."""
        if self.core.stamp_ns is None:
            return
        self.check_belief()
        clock_ns = self.node.clock.now_ns()
        now = clock_ns if predict and self.plan.predict_to_now else None
        try:
            est = self.core.estimate(
                now, now_ns=clock_ns, frame_id=self.plan.world_frame,
                child_frame_id=self.plan.body_frame, filter=self.name,
            )  # fmt: skip
        except VindError as err:  # a prediction to now that failed numerically
            self.node.set_error(f"{self.name}: estimate: {err}")
            return
        # without a prediction the estimate is the belief check_belief has just passed: a
        # second eigen-decomposition per publication would cost a fifth of it
        if now is not None and not belief_healthy(est.state, est.covariance):
            est = self.core.estimate(
                None, now_ns=clock_ns, frame_id=self.plan.world_frame,
                child_frame_id=self.plan.body_frame, filter=self.name,
            )  # fmt: skip
        b = self.core.belief
        self.last_good = (b.x.copy(), b.P.copy())
        if time.monotonic() < self._diverged_until:
            est = dataclasses.replace(est, status=est.status | EstimateFlag.DIVERGED)
        self._est_pub.publish(est)
        self.last_estimate = est
        self.estimates_published += 1
        self._published_stamp = self.core.stamp_ns
        self._published_mono = time.monotonic()
        if self.state_path is not None:
            mono = time.monotonic()
            if mono >= self._next_save_s:
                self._next_save_s = mono + STATE_SAVE_PERIOD_S
                self._save(self.core.stamp_ns or est.stamp_ns)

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
            for reason, n in self.refused[b.stream].items():
                d.refused[reason] = n
            d.clock_ahead_s = self.clock_ahead_s.get(b.stream, 0.0)
        return pb

    def publish_diagnostics(self) -> None:
        pb = self.diagnostics()
        missing = sorted({d.sensor for d in pb.sensors if d.missing})
        # DEGRADED while it lasts, OK again when they are back; vind top and vind doctor show
        # why (its estimates carry SENSOR_MISSING)
        self.node.set_condition(
            f"{self.name}: missing",
            f"{self.name}: no data from {', '.join(missing)} for longer than its timeout_s"
            if missing and self.core.fed
            else None,
        )
        self._diag_pub.publish_raw(pb)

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
    state_dir: Path | None = None,
) -> int:
    """Run the drivers and filters the configuration places in ``node_name`` until SIGINT or
    SIGTERM (or ``duration_s``); returns the exit code. ``state_dir`` (``vind run``: the run's
    log folder) is where each filter keeps its last estimate, ``<filter>.estimate.npz``, for a
    restarted process to resume from."""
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
        filters = [
            FilterNode(
                node,
                config,
                f,
                state_path=state_dir / f"{f}.estimate.npz" if state_dir is not None else None,
            )
            for f in spec.filters
        ]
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
