"""``vind top``: a live view of a running system, attached through its directory.

A :class:`TopMonitor` is a tool, not a node: it looks the system up at the directory and taps
every topic (it never registers, so it cannot disturb what it watches). From what arrives it
keeps, per node, the health and last error of its ``NodeStatus``; per topic, the arrival rate,
jitter (standard deviation and largest of the arrival intervals), delay (arrival wall time minus
the message's stamp, for stamps on the wall clock) and losses (gaps in the publishers' sequence
numbers); per filter, its latest estimate with 1σ, its status by name and the NIS of each
sensor from its diagnostics. :func:`render` draws a :class:`TopSnapshot` with rich;
:func:`run_top` refreshes it live until ``q`` or Ctrl-C.
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vind.errors import DirectoryError, MessageError
from vind.msg import EstimateData, EstimateFlag, decode_estimate
from vind.transport.framing import RawMessage
from vind.transport.inspection import (
    RateMonitor,
    ToolSession,
    TopicTap,
    message_to_dict,
    poll_taps,
    status_owner,
)

__all__ = [
    "FilterRow",
    "NodeRow",
    "TopMonitor",
    "TopSnapshot",
    "TopicRow",
    "filter_status_name",
    "render",
    "run_top",
]

_ESTIMATE_TYPE = "vind.v1.Estimate"
_DIAGNOSTICS_TYPE = "vind.v1.FilterDiagnostics"
_STATUS_TYPE = "vind.v1.NodeStatus"
# the header's clock base whose stamps can be compared with this host's wall clock
_CLOCK_EPOCH = "CLOCK_BASE_EPOCH"


def filter_status_name(flags: int, node_health: str = "") -> str:
    """The status of a filter in words, from its estimate's ``EstimateFlag`` bits.

    The worst condition wins: ``diverged``, ``initialising`` (nothing fused yet),
    ``unobservable``, ``sensor missing``, ``degraded`` (its node reports DEGRADED or ERROR
    although the estimate's flags are clean), else ``OK``.
    """
    f = EstimateFlag(flags)
    if f & EstimateFlag.DIVERGED:
        return "diverged"
    if not f & EstimateFlag.INITIALISED:
        return "initialising"
    if f & EstimateFlag.UNOBSERVABLE:
        return "unobservable"
    if f & EstimateFlag.SENSOR_MISSING:
        return "sensor missing"
    if node_health in ("DEGRADED", "ERROR"):
        return "degraded"
    return "OK"


def _flag_names(flags: int) -> str:
    names = [m.name for m in EstimateFlag if m.value and flags & m.value and m.name]
    return "|".join(n for n in names if n) or "NONE"


@dataclass(frozen=True, slots=True)
class NodeRow:
    """One node: who, where, its health and the last error its status reports."""

    name: str
    host: str
    pid: int
    health: str  # "?" until its first NodeStatus
    uptime_s: float
    last_error: str
    rejected: int  # messages its subscriptions rejected (malformed or not allowed)


@dataclass(frozen=True, slots=True)
class TopicRow:
    """One topic as the monitor receives it."""

    topic: str
    message_type: str
    publishers: tuple[str, ...]
    rate_hz: float  # NaN until two messages arrived
    jitter_ms: float  # std of the arrival intervals
    max_gap_ms: float  # largest arrival interval in the window
    delay_ms: float  # mean (arrival wall time - stamp) over the last messages; NaN: not on wall
    received: int
    lost: int


@dataclass(frozen=True, slots=True)
class FilterRow:
    """One filter's latest estimate and diagnostics."""

    name: str
    topic: str
    status: str  # filter_status_name
    flags: str  # the EstimateFlag names
    stamp_ns: int
    position: tuple[float, ...]
    sigma: tuple[float, ...]  # 1σ of the position components
    yaw_deg: float
    yaw_sigma_deg: float
    missing: tuple[str, ...]
    fused: int
    rejected: int
    nis: tuple[tuple[str, float, float], ...]  # (stream, last NIS, mean NIS)


@dataclass(frozen=True, slots=True)
class TopSnapshot:
    """What :func:`render` draws."""

    directory: str
    nodes: tuple[NodeRow, ...]
    topics: tuple[TopicRow, ...]
    filters: tuple[FilterRow, ...]
    problems: tuple[str, ...]  # malformed messages and directory errors, the latest first


@dataclass
class _TopicState:
    tap: TopicTap
    rate: RateMonitor = field(default_factory=lambda: RateMonitor(window=200))
    delays_s: list[float] = field(default_factory=list)


class TopMonitor:
    """Taps every topic of the system and keeps what :func:`render` shows.

    Args:
        session: an open :class:`ToolSession` (the caller closes it).
        lookup_s: how often the directory is asked for new nodes and topics [s].
    """

    def __init__(self, session: ToolSession, *, lookup_s: float = 1.0) -> None:
        self.session = session
        self.lookup_s = lookup_s
        self._topics: dict[str, _TopicState] = {}
        self._status: dict[str, dict[str, Any]] = {}
        self._estimates: dict[str, tuple[str, EstimateData]] = {}
        self._diagnostics: dict[str, dict[str, Any]] = {}
        self._problems: list[str] = []
        self._next_lookup = 0.0
        self._entries: list[Any] = []

    def close(self) -> None:
        for st in self._topics.values():
            st.tap.close()
        self._topics.clear()

    def __enter__(self) -> TopMonitor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _problem(self, text: str) -> None:
        self._problems.insert(0, text)
        del self._problems[8:]

    def _lookup(self) -> None:
        self._next_lookup = time.monotonic() + self.lookup_s
        try:
            topics = self.session.topics()
            self._entries = self.session.node_entries()
        except DirectoryError as err:  # the directory stopped answering: keep the taps
            self._problem(f"directory: {err}")
            return
        for t in topics:
            if t.publishers and t.topic not in self._topics:
                tap = self.session.tap(t.topic, refresh_s=self.lookup_s)
                tap.refresh()
                self._topics[t.topic] = _TopicState(tap)

    def poll(self, timeout_s: float) -> int:
        """Receive for up to ``timeout_s``; returns how many messages arrived."""
        deadline = time.monotonic() + timeout_s
        n = 0
        while True:
            if time.monotonic() >= self._next_lookup:
                self._lookup()
            left = deadline - time.monotonic()
            if left <= 0:
                return n
            states = {id(st.tap): st for st in self._topics.values()}
            got = poll_taps([st.tap for st in self._topics.values()], left)
            # arrival times are monotonic; the delay compares them with wall-clock stamps
            wall_offset_ns = time.time_ns() - time.monotonic_ns()
            for tap, r in got:
                st = states[id(tap)]
                n += 1
                st.rate.add_raw(r.received_ns, r.message)
                self._take(st, r.message, r.received_ns + wall_offset_ns)

    def _take(self, st: _TopicState, raw: RawMessage, wall_ns: int) -> None:
        try:
            msg = message_to_dict(self.session.decode(raw))
            if raw.type_name == _ESTIMATE_TYPE:
                est = decode_estimate(raw.payload)
                self._estimates[est.filter or raw.topic] = (raw.topic, est)
        except MessageError as err:
            self._problem(f"{raw.topic} from {raw.publisher}: {err}")
            return
        header = msg.get("header", {})
        if isinstance(header, dict) and "stamp_ns" in header:
            self._delay(st, int(header["stamp_ns"]), str(header.get("clock", "")), wall_ns)
        if raw.type_name == _STATUS_TYPE:
            owner = status_owner(raw, str(msg.get("node", "")))
            if owner is None:
                self._problem(
                    f"{raw.topic}: {raw.publisher} sent a status naming {msg.get('node')}"
                )
            else:
                self._status[owner] = msg
                self._status_taken(owner, msg, raw, wall_ns)
        elif raw.type_name == _DIAGNOSTICS_TYPE:
            self._diagnostics[str(msg.get("filter", raw.publisher))] = msg

    def _status_taken(self, owner: str, msg: dict[str, Any], raw: RawMessage, wall_ns: int) -> None:
        """Called with each status accepted as ``owner``'s (its publisher's own): a hook for
        tools that keep more of a node's history than its last status."""

    @staticmethod
    def _delay(st: _TopicState, stamp_ns: int, clock: str, wall_ns: int) -> None:
        if clock != _CLOCK_EPOCH:
            return  # a boot or simulation clock: no comparison with this host's wall clock
        st.delays_s.append((wall_ns - stamp_ns) * 1e-9)
        del st.delays_s[:-50]

    def snapshot(self) -> TopSnapshot:
        """What the monitor knows now."""
        nodes = []
        for e in sorted(self._entries, key=lambda e: e.name):
            st = self._status.get(e.name)
            if st is None:
                nodes.append(NodeRow(e.name, e.host, e.pid, "?", math.nan, "", 0))
                continue
            rejected = sum(
                int(s.get("rejected", 0)) for s in st.get("streams", []) if not s.get("outgoing")
            )
            nodes.append(
                NodeRow(
                    e.name,
                    e.host,
                    e.pid,
                    str(st.get("health", "HEALTH_UNKNOWN")).removeprefix("HEALTH_"),
                    float(st.get("uptime_s", math.nan)),
                    str(st.get("last_error", "")),
                    rejected,
                )
            )
        topics = []
        for name in sorted(self._topics):
            ts = self._topics[name]
            rep = ts.rate.report()
            topics.append(
                TopicRow(
                    name,
                    ts.tap.message_type,
                    tuple(ts.tap.publishers),
                    rep.rate_hz if rep else math.nan,
                    rep.std_s * 1e3 if rep else math.nan,
                    rep.max_s * 1e3 if rep else math.nan,
                    float(np.mean(ts.delays_s)) * 1e3 if ts.delays_s else math.nan,
                    ts.rate.received,
                    ts.rate.lost,
                )
            )
        health = {n.name: n.health for n in nodes}
        publisher_of = {t.topic: t.publishers for t in topics}
        filters = []
        for fname in sorted(self._estimates):
            topic, est = self._estimates[fname]
            node_health = next((health.get(p, "") for p in publisher_of.get(topic, ())), "")
            filters.append(_filter_row(fname, topic, est, node_health, self._diagnostics))
        return TopSnapshot(
            self.session.endpoint,
            tuple(nodes),
            tuple(topics),
            tuple(filters),
            tuple(self._problems),
        )


def _filter_row(
    name: str, topic: str, est: EstimateData, node_health: str, diagnostics: dict[str, Any]
) -> FilterRow:
    names = est.covariance_names
    var = np.diag(est.covariance)

    def sigma_of(component: str) -> float:
        if component not in names:
            return math.nan
        return float(math.sqrt(max(var[names.index(component)], 0.0)))

    comps = [c for c in ("x", "y", "z") if c in est.state_names]
    position = tuple(float(est.state[est.state_names.index(c)]) for c in comps)
    yaw = math.nan
    if "yaw" in est.state_names:
        yaw = math.degrees(float(est.state[est.state_names.index("yaw")]))
    elif est.pose is not None:
        w, x, y, z = (float(v) for v in est.pose.values[3:7])
        yaw = math.degrees(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    yaw_sigma = sigma_of("yaw")
    if math.isnan(yaw_sigma) and "rz" in names:
        yaw_sigma = sigma_of("rz")
    diag = diagnostics.get(name, {})
    nis = tuple(
        (str(s.get("stream", "")), _num(s.get("last_nis")), _num(s.get("mean_nis")))
        for s in diag.get("sensors", [])
        if s.get("role") == "measurement"
    )
    return FilterRow(
        name,
        topic,
        filter_status_name(int(est.status), node_health),
        _flag_names(int(est.status)),
        est.stamp_ns,
        position,
        tuple(sigma_of(c) for c in comps),
        yaw,
        math.degrees(yaw_sigma),
        est.missing_sensors,
        est.measurements_fused,
        est.measurements_rejected,
        nis,
    )


def _num(value: object) -> float:
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan


def _fmt(value: float, spec: str = ".1f") -> str:
    return "-" if not math.isfinite(value) else format(value, spec)


_STATUS_STYLE = {
    "OK": "green",
    "degraded": "yellow",
    "sensor missing": "yellow",
    "initialising": "cyan",
    "unobservable": "red",
    "diverged": "bold red",
}
_HEALTH_STYLE = {"OK": "green", "DEGRADED": "yellow", "ERROR": "red", "STOPPING": "cyan"}


def render(snap: TopSnapshot, *, clock_s: float | None = None) -> Any:
    """The rich renderable of a snapshot: nodes, topics, filters and the latest problems."""
    from rich.console import Group
    from rich.table import Table
    from rich.text import Text

    now = time.strftime("%H:%M:%S", time.localtime(clock_s))
    head = Text(f"vind top · directory {snap.directory} · {now} · q quits", style="bold")
    nodes = Table(title="nodes", expand=True, title_justify="left")
    for col in ("node", "host", "pid", "health", "uptime s", "rejected", "last error"):
        nodes.add_column(col, overflow="fold" if col == "last error" else "ellipsis")
    for n in snap.nodes:
        nodes.add_row(
            n.name,
            n.host,
            str(n.pid),
            Text(n.health, style=_HEALTH_STYLE.get(n.health, "")),
            _fmt(n.uptime_s, ".0f"),
            str(n.rejected),
            n.last_error or "-",
        )
    topics = Table(title="topics", expand=True, title_justify="left")
    for col in ("topic", "type", "rate Hz", "jitter ms", "max gap ms", "delay ms", "recv", "lost"):
        topics.add_column(col, justify="left" if col in ("topic", "type") else "right")
    for t in snap.topics:
        topics.add_row(
            t.topic,
            t.message_type.removeprefix("vind.v1."),
            _fmt(t.rate_hz),
            _fmt(t.jitter_ms, ".2f"),
            _fmt(t.max_gap_ms),
            _fmt(t.delay_ms),
            str(t.received),
            Text(str(t.lost), style="red" if t.lost else ""),
        )
    filters = Table(title="filters", expand=True, title_justify="left")
    for col in ("filter", "status", "position ± 1σ [m]", "yaw ± 1σ [°]", "fused/rej", "NIS"):
        filters.add_column(col)
    for f in snap.filters:
        pos = "  ".join(
            f"{c}={v:.3f}±{s:.3f}" for c, v, s in zip("xyz", f.position, f.sigma, strict=False)
        )
        status = Text(f.status, style=_STATUS_STYLE.get(f.status, ""))
        if f.missing:
            status.append(f" ({', '.join(f.missing)})")
        nis = ", ".join(f"{s} {_fmt(last, '.2f')}/{_fmt(mean, '.2f')}" for s, last, mean in f.nis)
        filters.add_row(
            f.name,
            status,
            pos or "-",
            f"{_fmt(f.yaw_deg)}±{_fmt(f.yaw_sigma_deg, '.2f')}",
            f"{f.fused}/{f.rejected}",
            nis or "-",
        )
    parts: list[Any] = [head, nodes, topics, filters]
    if snap.problems:
        parts.append(Text("problems: " + " | ".join(snap.problems[:3]), style="red"))
    return Group(*parts)


@contextlib.contextmanager
def _keys() -> Iterator[Any]:
    """Single key presses from a terminal (None when stdin is not one)."""
    if not sys.stdin.isatty():
        yield None
        return
    import termios
    import tty

    fd = sys.stdin.fileno()
    old = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        yield fd
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, old)


def _pressed_q(fd: int | None) -> bool:
    if fd is None:
        return False
    while select.select([fd], [], [], 0)[0]:
        ch = os.read(fd, 1)
        if ch in (b"q", b"Q") or not ch:
            return True
    return False


def run_top(
    session: ToolSession,
    *,
    once: bool = False,
    interval_s: float = 1.0,
    duration_s: float | None = None,
    console: Any = None,
) -> int:
    """Show the system live until ``q``, Ctrl-C or ``duration_s``; exit code 0.

    ``once`` listens for ``interval_s`` (at least two status periods are advisable) and prints
    one snapshot, for scripts and logs.
    """
    from rich.console import Console
    from rich.live import Live

    console = console or Console()
    end = time.monotonic() + duration_s if duration_s is not None else math.inf
    with TopMonitor(session) as mon:
        if once:
            t_end = time.monotonic() + interval_s
            while time.monotonic() < t_end:
                mon.poll(t_end - time.monotonic())
            console.print(render(mon.snapshot()))
            return 0
        if not console.is_terminal:
            # a pipe or a file: a live redraw would print only when it ends (never, if the
            # tool is killed); print a snapshot every interval instead, as top -b does
            try:
                next_draw = time.monotonic() + interval_s
                while time.monotonic() < end:
                    mon.poll(max(0.0, min(next_draw, end) - time.monotonic()))
                    if time.monotonic() >= next_draw:
                        console.print(render(mon.snapshot()))
                        console.file.flush()
                        next_draw = time.monotonic() + interval_s
            except KeyboardInterrupt:
                pass
            return 0
        try:
            with (
                _keys() as fd,
                Live(
                    render(mon.snapshot()), console=console, screen=False, auto_refresh=False
                ) as live,
            ):
                next_draw = time.monotonic()
                while time.monotonic() < end:
                    mon.poll(0.1)
                    if _pressed_q(fd):
                        break
                    if time.monotonic() >= next_draw:
                        live.update(render(mon.snapshot()), refresh=True)
                        next_draw = time.monotonic() + interval_s
        except KeyboardInterrupt:
            pass
    return 0
