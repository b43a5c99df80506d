"""``vind doctor`` on a running system: the usual mistakes, each named with its fix.

:class:`LiveDoctor` attaches through the directory as ``vind top`` does (a tool: it looks up
and taps every topic, it never registers) and keeps, for the time it watches, the nodes'
``NodeStatus``, the filters' ``FilterDiagnostics`` and every sensor message. :func:`check_live`
then names:

============  ===================================================================================
``directory`` nothing answers at the directory's endpoint: nothing listens there, or another
              process holds the port (named from ``/proc``) (:func:`no_directory`)
``curve``     a node's CURVE handshake refused peers: unknown keys, or names its allow list leaves
              out
``clock``     stamps in the future or far behind: sensor messages against their arrival, the
              nodes' status stamps against their arrival, a filter's "future"/"stale" refusals
              and its sensors' mean delay
``lost``      gaps in the sequence numbers, seen by the tap and counted by the subscribing nodes
``health``    a node whose health is not OK (with its last error), that restarted while watched,
              or whose status never arrived
``rate``      with the configuration, a sensor whose rate differs from its ``rate_hz``, or
              that is registered and silent
``missing``   a filter that has had no data from one of its sensors for longer than its timeout
============  ===================================================================================

and, on the sensor messages tapped live, the recording checks
(:func:`vind.apps.doctor.check_stream`): ``stamps``, ``covariance``, ``gravity`` (not the gyro
bias: that needs the robot at rest, which a running system seldom is while watched).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vind.apps.doctor import FUTURE_TOLERANCE_S, LAG_TOLERANCE_S, Finding, check_stream
from vind.apps.top import TopMonitor
from vind.errors import MessageError
from vind.msg import ClockBase, MessageKind, kind_from_name
from vind.transport.framing import RawMessage
from vind.transport.inspection import ToolSession
from vind.transport.options import STATUS_TOPIC

__all__ = ["LiveDoctor", "check_live", "no_directory", "watch"]

_STATUS_TYPE = "vind.v1.NodeStatus"
_DIAGNOSTICS_TYPE = "vind.v1.FilterDiagnostics"
#: Messages kept per topic for the stream checks (a few seconds of a fast IMU).
MAX_MESSAGES = 20_000

_FIX_CLOCK = (
    "synchronise the hosts' clocks (chrony/PTP), or stamp with the receiving host's clock "
    "(clock: boot) and set the sensor's time_offset_s"
)


@dataclass
class _Stream:
    kind: MessageKind
    payloads: list[bytes] = field(default_factory=list)
    received_ns: list[int] = field(default_factory=list)  # wall clock


@dataclass
class _NodeSeen:
    last: dict[str, Any]
    instances: set[int] = field(default_factory=set)
    # arrival wall time minus the status stamp [s], for stamps on the wall clock
    delays_s: list[float] = field(default_factory=list)


class LiveDoctor(TopMonitor):
    """What ``vind doctor`` keeps while it watches a running system.

    Args:
        session: an open :class:`ToolSession` (the caller closes it).
        lookup_s: how often the directory is asked for new nodes and topics [s].
    """

    def __init__(self, session: ToolSession, *, lookup_s: float = 0.5) -> None:
        super().__init__(session, lookup_s=lookup_s)
        self.streams: dict[str, _Stream] = {}
        self.nodes_seen: dict[str, _NodeSeen] = {}
        self.watched_s = 0.0

    def watch(self, duration_s: float) -> None:
        """Receive for ``duration_s``."""
        start = time.monotonic()
        end = start + duration_s
        while (left := end - time.monotonic()) > 0:
            self.poll(left)
        self.watched_s += time.monotonic() - start

    @property
    def diagnostics(self) -> dict[str, dict[str, Any]]:
        """Each filter's latest diagnostics (the monitor's)."""
        return self._diagnostics

    def _status_taken(self, owner: str, msg: dict[str, Any], raw: RawMessage, wall_ns: int) -> None:
        # only statuses the monitor accepted as their publisher's own: one naming another
        # node is refused there (a problem), and never counted as that node's here
        seen = self.nodes_seen.setdefault(owner, _NodeSeen(msg))
        seen.last = msg
        seen.instances.add(raw.instance)
        header = msg.get("header", {})
        if header.get("clock", "CLOCK_BASE_EPOCH") == "CLOCK_BASE_EPOCH":
            seen.delays_s.append((wall_ns - int(header.get("stamp_ns", 0))) * 1e-9)

    def _take(self, st: Any, raw: RawMessage, wall_ns: int) -> None:
        super()._take(st, raw, wall_ns)
        if raw.type_name in (_STATUS_TYPE, _DIAGNOSTICS_TYPE):
            return
        try:
            kind = kind_from_name(raw.type_name)
        except ValueError:
            return  # estimates and other types are no sensor stream
        s = self.streams.setdefault(raw.topic, _Stream(kind))
        if s.kind is kind and len(s.payloads) < MAX_MESSAGES:
            s.payloads.append(raw.payload)
            s.received_ns.append(wall_ns)


def watch(session: ToolSession, duration_s: float, config: Any = None) -> list[Finding]:
    """Watch the system for ``duration_s`` and return what :func:`check_live` finds."""
    doc = LiveDoctor(session)
    try:
        doc.watch(duration_s)
        return check_live(doc, config)
    finally:
        doc.close()


def check_live(doc: LiveDoctor, config: Any = None) -> list[Finding]:
    """Every finding in what ``doc`` saw; with the configuration also the sensors' rates."""
    out: list[Finding] = []
    out += _nodes(doc)
    out += _filters(doc)
    out += _streams(doc, _bound_sensors(config))
    return out


def _bound_sensors(config: Any) -> dict[str, Any]:
    """Live topic -> the configured sensor bound to it."""
    bound: dict[str, Any] = {}
    if config is None:
        return bound
    from vind.fusion.plan import stream_sources

    for sensor, live, _rec_topic, _part in stream_sources(config):
        bound.setdefault(live, sensor)
    return bound


def _nodes(doc: LiveDoctor) -> list[Finding]:
    out: list[Finding] = []
    status_publishers = {
        e.name for e in doc._entries if any(p.topic == STATUS_TOPIC for p in e.publications)
    }
    for name in sorted(status_publishers - doc.nodes_seen.keys()):
        out.append(
            Finding(
                "health",
                name,
                f"registered, but no NodeStatus arrived in {doc.watched_s:.1f} s",
                "the node is hung, or its status period is longer than what was watched "
                "(--duration-s); look at its log"
                + (
                    "; or it refuses this tool's key (--key-name): copy that key's NAME.key "
                    "into its keys folder"
                    if doc.session.secure
                    else ""
                ),
            )
        )
    for name in sorted(doc.nodes_seen):
        seen = doc.nodes_seen[name]
        st = seen.last
        health = str(st.get("health", "HEALTH_UNKNOWN")).removeprefix("HEALTH_")
        error = str(st.get("last_error", ""))
        losing = any(int(s.get("lost", 0)) and not s.get("outgoing") for s in st.get("streams", []))
        # a node degrades itself while it loses messages: the "lost" finding names that
        if health == "ERROR" or (health == "DEGRADED" and (error or not losing)):
            out.append(
                Finding(
                    "health",
                    name,
                    f"health {health}" + (f"; last error: {error}" if error else ""),
                    "read the node's log (vind run names it) and fix what its last error says; "
                    "vind node info shows its streams and refusals",
                )
            )
        if len(seen.instances) > 1:
            out.append(
                Finding(
                    "health",
                    name,
                    f"restarted {_n(len(seen.instances) - 1, 'time')} in {doc.watched_s:.1f} s",
                    "a node that keeps restarting crashes: read its log (vind run names it)",
                )
            )
        out += _refusals(name, st.get("rejected_by_reason", {}))
        out += _status_clock(name, seen.delays_s)
        for s in st.get("streams", []):
            lost = int(s.get("lost", 0))
            if lost and not s.get("outgoing"):
                n = int(s.get("messages", 0))
                out.append(
                    Finding(
                        "lost",
                        f"{name} <- {s.get('topic', '')}",
                        f"{lost} messages lost since it started "
                        f"({100 * lost / (lost + n):.1f} %: gaps in the sequence numbers)",
                        "raise the subscriber's high-water mark (transport.recv_hwm), lower "
                        "the rate, or look for a slow consumer or a lossy link",
                    )
                )
    return out


def _refusals(node: str, by_reason: dict[str, Any]) -> list[Finding]:
    out = []
    unknown = int(by_reason.get("curve: unknown key", 0))
    if unknown:
        out.append(
            Finding(
                "curve",
                node,
                f"node {node} refused {_n(unknown, 'connection')} from unknown keys",
                "copy the peer's public key (NAME.key, from vind keys generate NAME on its "
                "host) into this node's keys folder; a tool needs its key there too",
            )
        )
    left_out = int(by_reason.get("curve: not in allow list", 0))
    if left_out:
        out.append(
            Finding(
                "curve",
                node,
                f"node {node} refused {_n(left_out, 'connection')} from nodes its allow list "
                "leaves out",
                "add the peer's name to the node's allowed subscribers (SecurityOptions "
                "subscribers / topic_subscribers), or connect with a key it allows (--key-name)",
            )
        )
    other = sum(
        int(n)
        for r, n in by_reason.items()
        if r.startswith("curve: ") and r not in ("curve: unknown key", "curve: not in allow list")
    )
    if other:
        out.append(
            Finding(
                "curve",
                node,
                f"node {node} refused {_n(other, 'connection')} that did not speak CURVE",
                "every peer of a secure system needs CURVE: give it the keys folder "
                "(--keys-dir or $VIND_KEYS_DIR)",
            )
        )
    future = int(by_reason.get("future", 0))
    stale = int(by_reason.get("stale", 0))
    if future or stale:
        out.append(
            Finding(
                "clock",
                node,
                f"refused {future} messages stamped in the future and {stale} absurdly old "
                "ones: a sender's clock is off",
                _FIX_CLOCK,
            )
        )
    return out


def _n(count: int, noun: str) -> str:
    return f"{count} {noun}{'' if count == 1 else 's'}"


def _status_clock(node: str, delays_s: list[float]) -> list[Finding]:
    if not delays_s:
        return []
    ahead = -min(delays_s)
    if ahead > FUTURE_TOLERANCE_S:
        return [
            Finding(
                "clock",
                node,
                f"its status is stamped up to {ahead * 1e3:.0f} ms after it arrived: the "
                "node's host clock runs ahead of this one",
                _FIX_CLOCK,
            )
        ]
    lag = float(np.median(delays_s))
    if lag > LAG_TOLERANCE_S:
        return [
            Finding(
                "clock",
                node,
                f"its status arrives {lag:.2f} s after its stamps (median): the node's host "
                "clock is behind this one, or messages queue up",
                _FIX_CLOCK,
            )
        ]
    return []


def _filters(doc: LiveDoctor) -> list[Finding]:
    out: list[Finding] = []
    for name in sorted(doc.diagnostics):
        for s in doc.diagnostics[name].get("sensors", []):
            where = f"{name} <- {s.get('stream', '') or s.get('sensor', '')}"
            refused = s.get("refused", {})
            future = int(refused.get("future", 0))
            stale = int(refused.get("stale", 0))
            if future or stale:
                ahead = _num(s.get("clock_ahead_s"))
                by = f", the last {ahead:.2f} s ahead" if math.isfinite(ahead) and ahead else ""
                out.append(
                    Finding(
                        "clock",
                        where,
                        f"the filter refused {future} messages stamped in the future{by} and "
                        f"{stale} absurdly old ones",
                        _FIX_CLOCK,
                    )
                )
            if s.get("missing"):
                out.append(
                    Finding(
                        "missing",
                        where,
                        f"the filter has had no data from {s.get('sensor', '')} for longer "
                        "than its timeout_s: its estimate goes on without it",
                        "look at the sensor's node (vind node info, its last error, its log): a "
                        "driver whose data ended, an unplugged device, a crashed process",
                    )
                )
            delay = _num(s.get("mean_delay_s"))
            if math.isfinite(delay) and delay > LAG_TOLERANCE_S:
                out.append(
                    Finding(
                        "clock",
                        where,
                        f"received {delay:.2f} s after their stamps (mean): the sender's clock "
                        "is behind the filter's, or messages queue up",
                        "synchronise the hosts' clocks; if the delay is real, set the sensor's "
                        "time_offset_s and the filter's lag window above it",
                    )
                )
    return out


def _streams(doc: LiveDoctor, bound: dict[str, Any]) -> list[Finding]:
    from vind.interop.mcap_file import batch_of_payloads

    out: list[Finding] = []
    published = {p.topic for e in doc._entries for p in e.publications}
    for topic in sorted(published & bound.keys()):
        sensor = bound[topic]
        seen = len(doc.streams[topic].payloads) if topic in doc.streams else 0
        want = float(sensor.params.rate_hz)
        # silent: fewer than two messages where the configured rate gives at least five
        if seen < 2 and want * doc.watched_s >= 5:
            out.append(
                Finding(
                    "rate",
                    topic,
                    f"{_n(seen, 'message')} in {doc.watched_s:.1f} s, but "
                    f"sensors.{sensor.name}.rate_hz is {want:g}: the sensor is silent",
                    "look at its node's last error (vind node info, vind top): a driver whose "
                    "data ended, an unplugged device, a crashed program",
                )
            )
    for topic in sorted(doc.streams):
        s = doc.streams[topic]
        if len(s.payloads) < 2:
            continue
        try:
            batch, recv = batch_of_payloads(s.kind, s.payloads, s.received_ns)
        except MessageError:
            continue  # malformed messages: the subscribing nodes refuse and count them
        # a running robot is seldom at rest for the seconds watched: no gyro bias judged
        out += check_stream(
            topic,
            batch,
            recv,
            bound.get(topic),
            compare_clocks=batch.clock == ClockBase.EPOCH,
            gyro_bias=False,
        )
    return out


def _num(value: object) -> float:
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan


def no_directory(endpoint: str, *, secure: bool) -> Finding:
    """What holds (or does not hold) the port of a directory that does not answer."""
    from vind.node.launcher import port_holder

    head, _, port_text = endpoint.rpartition(":")
    port = int(port_text) if head.startswith("tcp://") and port_text.isdigit() else None
    holder = port_holder(port)
    if holder is None:
        return Finding(
            "directory",
            endpoint,
            "no directory answers here"
            + (f", and nothing on this host listens on port {port}" if port is not None else ""),
            "start the system (vind run CONFIG) or its directory (vind directory), or point "
            "--directory / $VIND_DIRECTORY at the running one",
        )
    holder = " ".join(holder.split())  # a command line may hold newlines
    if not secure and any(w in holder for w in ("vind directory", "vind run", "-m vind")):
        return Finding(
            "directory",
            endpoint,
            f"{holder} holds port {port} but does not answer a plain request: a secure directory?",
            "give the keys folder (--keys-dir or $VIND_KEYS_DIR) with a key the directory knows "
            "(--key-name)",
        )
    return Finding(
        "directory",
        endpoint,
        f"port {port} is held by {holder}, which does not answer as a Vind directory: "
        "another program (or another system) holds the port",
        "stop that process, or give this system its own port (vind run --directory "
        "tcp://HOST:PORT or directory.endpoint in its configuration) and point --directory at it",
    )
