"""The library behind ``vind topic``, ``vind node`` and ``vind graph``: look at a running system.

Everything here decodes through the schemas the directory keeps (:class:`SchemaDecoder`): no
generated code is needed for the types on the wire. A :class:`ToolSession` owns one
``zmq.Context``, a :class:`DirectoryClient` and (in secure mode) a CURVE identity; it answers
the directory questions (:meth:`ToolSession.topics`, :meth:`ToolSession.topic_info`,
:meth:`ToolSession.nodes`, :meth:`ToolSession.graph`) and opens a :class:`TopicTap`, a generic
subscription that follows the topic's publishers as they come and go. The measurements are plain
objects fed with ``(time, message)`` so they are tested on synthetic streams:
:class:`RateMonitor` (rate, interval min/max/std = jitter, lost messages from the sequence gaps)
and :class:`BandwidthMonitor` (bytes/s, message sizes). Rendering is separate
(:func:`message_to_dict`, :func:`format_message`, :func:`graph_text`, :func:`graph_dot`).

Tools do not register at the directory: they only look up, so they never appear in
``vind node list`` and cannot disturb a running system.
"""

from __future__ import annotations

import base64
import collections
import itertools
import json
import math
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import zmq
from google.protobuf import descriptor_pb2, descriptor_pool
from google.protobuf.descriptor import FieldDescriptor
from google.protobuf.message import Message

from vind.errors import DirectoryError, MessageError
from vind.transport.client import DirectoryClient, DirectoryInfo
from vind.transport.framing import META, RawMessage, check_topic
from vind.transport.options import (
    DEFAULT_DIRECTORY_ENDPOINT,
    STATUS_TOPIC,
    DirectoryOptions,
    SecurityOptions,
    TransportOptions,
)
from vind.transport.records import NodeEntry, PublisherEntry, TopicEntry
from vind.transport.schemas import SchemaDecoder
from vind.transport.security import CurveContext
from vind.transport.subscriber import Subscriber

__all__ = [
    "DIRECTORY_ENV",
    "KEYS_DIR_ENV",
    "BandwidthMonitor",
    "BandwidthReport",
    "FieldSummary",
    "GraphEdge",
    "NodeSummary",
    "RateMonitor",
    "RateReport",
    "Received",
    "SystemGraph",
    "ToolSession",
    "TopicDetails",
    "TopicTap",
    "build_graph",
    "default_directory",
    "format_message",
    "graph_dot",
    "graph_text",
    "message_to_dict",
    "schema_fields",
    "wire_size",
]

#: Environment variable naming the directory (``tcp://host:port``) when no option does.
DIRECTORY_ENV = "VIND_DIRECTORY"
#: Environment variable naming the keys folder of secure mode when no option does.
KEYS_DIR_ENV = "VIND_KEYS_DIR"


def default_directory() -> str:
    """``$VIND_DIRECTORY`` or the default endpoint of :class:`DirectoryOptions`."""
    return (
        os.environ.get(DIRECTORY_ENV) or DirectoryOptions().endpoint or DEFAULT_DIRECTORY_ENDPOINT
    )


# --- schemas ----------------------------------------------------------------------------------

_TYPE_NAMES: dict[int, str] = {
    FieldDescriptor.TYPE_DOUBLE: "double",
    FieldDescriptor.TYPE_FLOAT: "float",
    FieldDescriptor.TYPE_INT64: "int64",
    FieldDescriptor.TYPE_UINT64: "uint64",
    FieldDescriptor.TYPE_INT32: "int32",
    FieldDescriptor.TYPE_FIXED64: "fixed64",
    FieldDescriptor.TYPE_FIXED32: "fixed32",
    FieldDescriptor.TYPE_BOOL: "bool",
    FieldDescriptor.TYPE_STRING: "string",
    FieldDescriptor.TYPE_GROUP: "group",
    FieldDescriptor.TYPE_MESSAGE: "message",
    FieldDescriptor.TYPE_BYTES: "bytes",
    FieldDescriptor.TYPE_UINT32: "uint32",
    FieldDescriptor.TYPE_ENUM: "enum",
    FieldDescriptor.TYPE_SFIXED32: "sfixed32",
    FieldDescriptor.TYPE_SFIXED64: "sfixed64",
    FieldDescriptor.TYPE_SINT32: "sint32",
    FieldDescriptor.TYPE_SINT64: "sint64",
}
_MAX_DEPTH = 6


def _repeated(fd: Any) -> bool:  # a FieldDescriptor of any backend
    flag = getattr(fd, "is_repeated", None)  # protobuf ≥ 6.31; ``label`` is deprecated
    if flag is not None:
        return bool(flag)
    return bool(fd.label == FieldDescriptor.LABEL_REPEATED)


def _is_map(fd: Any) -> bool:
    mt = fd.message_type
    return mt is not None and bool(mt.GetOptions().map_entry)


@dataclass(frozen=True, slots=True)
class FieldSummary:
    """One field of a schema, nested messages flattened to dotted paths.

    Attributes:
        path: ``header.stamp_ns``, ``covariance``...
        type: the protobuf type: ``double``, ``string``, ``vind.v1.Header`` (a message field,
            followed by its own fields), ``enum vind.v1.Health``...
        repeated: a list; optional: proto3 ``optional`` (has presence).
    """

    path: str
    type: str
    repeated: bool = False
    optional: bool = False

    def __str__(self) -> str:
        t = f"{self.type}[]" if self.repeated else self.type
        return f"{self.path}: {t}{' (optional)' if self.optional else ''}"


def _descriptor_of(schema: bytes, type_name: str) -> Any:  # a Descriptor
    fds = descriptor_pb2.FileDescriptorSet()
    try:
        fds.ParseFromString(schema)
    except Exception as err:  # DecodeError of whichever backend
        raise MessageError(f"schema of {type_name}: not a FileDescriptorSet: {err}") from err
    pool = descriptor_pool.DescriptorPool()
    for fdp in fds.file:
        pool.Add(fdp)
    try:
        return pool.FindMessageTypeByName(type_name)
    except KeyError:
        raise MessageError(f"schema does not define message type {type_name!r}") from None


def schema_fields(schema: bytes, type_name: str) -> tuple[FieldSummary, ...]:
    """The fields of ``type_name`` as its schema (a ``FileDescriptorSet``) defines them.

    Nested messages are listed as a line of their own followed by their fields (dotted paths);
    repeated and recursive messages are not expanded. Raises ``MessageError``.
    """
    out: list[FieldSummary] = []

    def walk(desc: Any, prefix: str, seen: tuple[str, ...]) -> None:
        for fd in desc.fields:
            path = f"{prefix}{fd.name}"
            repeated = _repeated(fd)
            optional = bool(fd.has_presence) and fd.message_type is None and not repeated
            if _is_map(fd):
                k, v = (
                    fd.message_type.fields_by_name["key"],
                    fd.message_type.fields_by_name["value"],
                )
                out.append(FieldSummary(path, f"map<{_type_of(k)}, {_type_of(v)}>"))
                continue
            out.append(FieldSummary(path, _type_of(fd), repeated, optional))
            mt = fd.message_type
            if (
                mt is not None
                and not repeated
                and mt.full_name not in seen
                and len(seen) < _MAX_DEPTH
            ):
                walk(mt, path + ".", (*seen, mt.full_name))

    desc = _descriptor_of(schema, type_name)
    walk(desc, "", (desc.full_name,))
    return tuple(out)


def _type_of(fd: Any) -> str:
    if fd.message_type is not None:
        return str(fd.message_type.full_name)
    if fd.enum_type is not None:
        return f"enum {fd.enum_type.full_name}"
    return _TYPE_NAMES.get(fd.type, f"type {fd.type}")


# --- decoded messages as data and text --------------------------------------------------------


def _float(x: float) -> float | str:
    if math.isfinite(x):
        return x
    return "NaN" if math.isnan(x) else ("Infinity" if x > 0 else "-Infinity")


def _scalar(fd: Any, value: Any) -> Any:
    t = fd.type
    if t in (FieldDescriptor.TYPE_DOUBLE, FieldDescriptor.TYPE_FLOAT):
        return _float(float(value))
    if t == FieldDescriptor.TYPE_ENUM:
        ev = fd.enum_type.values_by_number.get(int(value))
        return ev.name if ev is not None else int(value)
    if t == FieldDescriptor.TYPE_BYTES:
        return base64.b64encode(bytes(value)).decode()
    if t == FieldDescriptor.TYPE_MESSAGE:
        return message_to_dict(value)
    return value


def message_to_dict(msg: Message) -> dict[str, Any]:
    """A decoded message as plain data for JSON or text (every field, in schema order).

    Like protobuf's JSON mapping, except that 64-bit integers stay integers (``stamp_ns``),
    enums are their names, bytes are base64, and non-finite floats are the strings ``NaN``,
    ``Infinity``, ``-Infinity``. Fields with presence (sub-messages, ``optional``) appear only
    when set; other scalars always appear, with their default.
    """
    out: dict[str, Any] = {}
    fields: Any = msg.DESCRIPTOR.fields
    for fd in fields:
        value = getattr(msg, fd.name)
        if _is_map(fd):
            vfd = fd.message_type.fields_by_name["value"]
            out[fd.name] = {str(k): _scalar(vfd, v) for k, v in value.items()}
        elif _repeated(fd):
            out[fd.name] = [_scalar(fd, v) for v in value]
        elif fd.has_presence and not msg.HasField(fd.name):
            continue
        else:
            out[fd.name] = _scalar(fd, value)
    return out


def _text_scalar(value: Any) -> str:
    if isinstance(value, str):
        return _quote(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def _quote(s: str) -> str:
    return json.dumps(s, ensure_ascii=False)


def _text_lines(d: dict[str, Any], indent: str, lines: list[str]) -> None:
    for key, value in d.items():
        if isinstance(value, dict):
            if value:
                lines.append(f"{indent}{key}:")
                _text_lines(value, indent + "  ", lines)
            else:
                lines.append(f"{indent}{key}: {{}}")
        elif isinstance(value, list):
            if value and isinstance(value[0], dict):
                lines.append(f"{indent}{key}:")
                for item in value:
                    sub: list[str] = []
                    _text_lines(item, indent + "    ", sub)
                    if sub:
                        sub[0] = f"{indent}  - " + sub[0][len(indent) + 4 :]
                    lines.extend(sub or [f"{indent}  - {{}}"])
            else:
                lines.append(f"{indent}{key}: [{', '.join(map(_text_scalar, value))}]")
        else:
            lines.append(f"{indent}{key}: {_text_scalar(value)}")


def format_message(msg: Message | dict[str, Any]) -> str:
    """A decoded message as indented ``key: value`` text (YAML-like, what ``echo`` prints)."""
    d = message_to_dict(msg) if isinstance(msg, Message) else msg
    lines: list[str] = []
    _text_lines(d, "", lines)
    return "\n".join(lines)


# --- what the directory knows -----------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class TopicDetails:
    """``vind topic info``: a topic's type, publishers (with endpoints and hosts), subscribers
    and the fields of its type (from the directory's schema; empty if it has none)."""

    topic: str
    message_type: str
    publishers: tuple[PublisherEntry, ...]
    subscribers: tuple[str, ...]
    fields: tuple[FieldSummary, ...]

    def as_dict(self) -> dict[str, Any]:
        return {
            "topic": self.topic,
            "type": self.message_type,
            "publishers": [
                {
                    "node": p.node,
                    "host": p.host,
                    "pid": p.pid,
                    "endpoint": p.endpoint,
                    "type": p.message_type,
                    "secure": p.secure,
                }
                for p in self.publishers
            ],
            "subscribers": list(self.subscribers),
            "fields": [
                {"path": f.path, "type": f.type, "repeated": f.repeated, "optional": f.optional}
                for f in self.fields
            ],
        }


@dataclass(frozen=True, slots=True)
class NodeSummary:
    """``vind node list``: a registered node and what its last ``NodeStatus`` said.

    Attributes:
        name, host, pid, instance: from the directory.
        health: ``OK``, ``DEGRADED``, ``ERROR``, ``STOPPING``, ``UNKNOWN``; ``?`` when no status
            arrived while the tool listened (a node publishing none, or too slow).
        publishes, subscribes: topics.
        secure: CURVE on its data sockets.
        last_error: from its status ("" if none or no status).
        uptime_s: from its status (NaN without one).
        streams: per stream (topic, direction "out"/"in", messages, lost, rejected, rate_hz).
    """

    name: str
    host: str
    pid: int
    instance: int
    health: str
    publishes: tuple[str, ...]
    subscribes: tuple[str, ...]
    secure: bool
    last_error: str = ""
    uptime_s: float = math.nan
    streams: tuple[tuple[str, str, int, int, int, float], ...] = ()

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "host": self.host,
            "pid": self.pid,
            "instance": f"{self.instance:016x}",
            "health": self.health,
            "publishes": list(self.publishes),
            "subscribes": list(self.subscribes),
            "secure": self.secure,
            "last_error": self.last_error,
            "uptime_s": None if math.isnan(self.uptime_s) else self.uptime_s,
            "streams": [
                {
                    "topic": t,
                    "direction": d,
                    "messages": m,
                    "lost": lost,
                    "rejected": r,
                    "rate_hz": hz,
                }
                for t, d, m, lost, r, hz in self.streams
            ],
        }


@dataclass(frozen=True, slots=True)
class GraphEdge:
    """A node publishing (``node → topic``) or subscribing (``topic → node``) a topic."""

    node: str
    topic: str
    publishes: bool


@dataclass(frozen=True, slots=True)
class SystemGraph:
    """Nodes, topics (with their types) and who publishes / subscribes what.

    Attributes:
        nodes: node name → host.
        topics: topic → message type ("" if nobody publishes it).
        edges: publications and subscriptions, sorted.
    """

    nodes: dict[str, str]
    topics: dict[str, str]
    edges: tuple[GraphEdge, ...]

    def publishers_of(self, topic: str) -> list[str]:
        return [e.node for e in self.edges if e.topic == topic and e.publishes]

    def subscribers_of(self, topic: str) -> list[str]:
        return [e.node for e in self.edges if e.topic == topic and not e.publishes]


def build_graph(nodes: Iterable[NodeEntry], *, include_status: bool = False) -> SystemGraph:
    """The graph of the registered nodes (``/vind/status`` left out unless asked for)."""
    hosts: dict[str, str] = {}
    topics: dict[str, str] = {}
    edges: set[GraphEdge] = set()
    for n in nodes:
        hosts[n.name] = n.host
        for p in n.publications:
            if p.topic == STATUS_TOPIC and not include_status:
                continue
            if not topics.get(p.topic):
                topics[p.topic] = p.message_type
            edges.add(GraphEdge(n.name, p.topic, True))
        for t in n.subscriptions:
            if t == STATUS_TOPIC and not include_status:
                continue
            topics.setdefault(t, "")
            edges.add(GraphEdge(n.name, t, False))
    order = sorted(edges, key=lambda e: (e.topic, not e.publishes, e.node))
    return SystemGraph(dict(sorted(hosts.items())), dict(sorted(topics.items())), tuple(order))


def graph_text(graph: SystemGraph) -> str:
    """One line per topic ``publishers -> topic [type] -> subscribers``, then lone nodes."""
    lines: list[str] = []
    for topic, mtype in graph.topics.items():
        pubs = ", ".join(graph.publishers_of(topic)) or "(no publisher)"
        subs = ", ".join(graph.subscribers_of(topic)) or "(no subscriber)"
        lines.append(f"{pubs} -> {topic} [{mtype or '?'}] -> {subs}")
    linked = {e.node for e in graph.edges}
    for name, host in graph.nodes.items():
        if name not in linked:
            lines.append(f"{name} ({host}): no topics")
    return "\n".join(lines)


def _dot_id(text: str) -> str:
    """A quoted DOT ID; a newline becomes DOT's ``\\n`` line break."""
    escaped = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'"{escaped}"'


def graph_dot(graph: SystemGraph) -> str:
    """Graphviz DOT: nodes as ellipses (with their host), topics as boxes (with their type)."""
    lines = [
        "digraph vind {",
        "  rankdir=LR;",
        '  node [fontname="Helvetica", fontsize=10];',
    ]
    for name, host in graph.nodes.items():
        label = f"{name}\n{host}" if host else name
        lines.append(f"  {_dot_id('n:' + name)} [label={_dot_id(label)}, shape=ellipse];")
    for topic, mtype in graph.topics.items():
        label = f"{topic}\n{mtype}" if mtype else topic
        lines.append(
            f"  {_dot_id('t:' + topic)} [label={_dot_id(label)}, shape=box, style=rounded];"
        )
    for e in graph.edges:
        a, b = ("n:" + e.node, "t:" + e.topic) if e.publishes else ("t:" + e.topic, "n:" + e.node)
        lines.append(f"  {_dot_id(a)} -> {_dot_id(b)};")
    lines.append("}")
    return "\n".join(lines) + "\n"


# --- rate, jitter, loss and bandwidth ---------------------------------------------------------


def wire_size(raw: RawMessage) -> int:
    """Bytes of the frame of a message (what a subscriber's ``stats.bytes`` counts)."""
    size: int = (
        len(raw.topic.encode())
        + 1
        + len(raw.type_name.encode())
        + 1
        + META.size
        + len(raw.publisher.encode())
        + len(raw.payload)
    )
    return size


@dataclass(frozen=True, slots=True)
class RateReport:
    """What ``vind topic hz`` prints.

    Attributes:
        rate_hz: messages per second over the window (intervals / their span).
        mean_s, min_s, max_s, std_s: of the arrival intervals in the window; the spread (std,
            max - min) is the jitter.
        intervals: how many intervals the window holds.
        received: messages seen since the start.
        lost: messages missing from the publishers' sequence numbers since the start.
        new: messages since the previous report.
    """

    rate_hz: float
    mean_s: float
    min_s: float
    max_s: float
    std_s: float
    intervals: int
    received: int
    lost: int
    new: int

    @property
    def loss_ratio(self) -> float:
        total = self.received + self.lost
        return self.lost / total if total else 0.0

    def as_dict(self) -> dict[str, float]:
        return {
            "rate_hz": self.rate_hz,
            "mean_s": self.mean_s,
            "min_s": self.min_s,
            "max_s": self.max_s,
            "std_s": self.std_s,
            "intervals": self.intervals,
            "received": self.received,
            "lost": self.lost,
            "new": self.new,
        }


class _SeqGaps:
    """Lost messages from the sequence numbers, per publisher instance."""

    __slots__ = ("_last", "lost")

    def __init__(self) -> None:
        self._last: dict[tuple[str, int], int] = {}
        self.lost = 0

    def add(self, seq: int, publisher: str, instance: int) -> int:
        key = (publisher, instance)
        last = self._last.get(key)
        self._last[key] = seq
        if last is not None and seq > last + 1:
            gap = seq - last - 1
            self.lost += gap
            return gap
        return 0  # first of its instance, in order, or a repeat / reordering (not a loss)


class RateMonitor:
    """Rate, interval statistics and losses of a stream, over the last ``window`` intervals.

    Feed it every message with its arrival time (:meth:`add`); :meth:`report` computes.
    Losses are gaps in the sequence numbers of each publisher instance (a restarted publisher
    starts a new sequence, not a gap); what was sent before the first message seen is not
    counted.

    Args:
        window: number of intervals the statistics cover (≥ 1).
    """

    def __init__(self, window: int = 1000) -> None:
        if window < 1:
            raise ValueError(f"window: expected at least 1 interval, got {window}")
        self.window = window
        self._times: collections.deque[int] = collections.deque(maxlen=window + 1)
        self._gaps = _SeqGaps()
        self.received = 0
        self._reported = 0

    @property
    def lost(self) -> int:
        return self._gaps.lost

    def add(self, t_ns: int, seq: int, publisher: str = "", instance: int = 0) -> int:
        """One message arrived at ``t_ns`` (monotonic ns); returns how many it shows lost."""
        self._times.append(t_ns)
        self.received += 1
        return self._gaps.add(seq, publisher, instance)

    def add_raw(self, t_ns: int, raw: RawMessage) -> int:
        return self.add(t_ns, raw.seq, raw.publisher, raw.instance)

    def report(self) -> RateReport | None:
        """The statistics now (None until two messages arrived)."""
        times = self._times
        new = self.received - self._reported
        self._reported = self.received
        if len(times) < 2:
            return None
        t = list(times)
        dts = [(b - a) / 1e9 for a, b in itertools.pairwise(t)]
        n = len(dts)
        span = (t[-1] - t[0]) / 1e9
        mean = span / n
        var = sum((d - mean) ** 2 for d in dts) / n
        return RateReport(
            rate_hz=n / span if span > 0 else math.inf,
            mean_s=mean,
            min_s=min(dts),
            max_s=max(dts),
            std_s=math.sqrt(var),
            intervals=n,
            received=self.received,
            lost=self.lost,
            new=new,
        )


@dataclass(frozen=True, slots=True)
class BandwidthReport:
    """What ``vind topic bw`` prints: bytes/s over the window and the message sizes [bytes]
    (the whole frame: topic, type, metadata, payload)."""

    bytes_per_s: float
    mean_bytes: float
    min_bytes: int
    max_bytes: int
    messages: int
    new: int

    def as_dict(self) -> dict[str, float]:
        return {
            "bytes_per_s": self.bytes_per_s,
            "mean_bytes": self.mean_bytes,
            "min_bytes": self.min_bytes,
            "max_bytes": self.max_bytes,
            "messages": self.messages,
            "new": self.new,
        }


class BandwidthMonitor:
    """Bytes per second and message sizes over the last ``window`` messages."""

    def __init__(self, window: int = 1000) -> None:
        if window < 1:
            raise ValueError(f"window: expected at least 1 message, got {window}")
        self.window = window
        self._samples: collections.deque[tuple[int, int]] = collections.deque(maxlen=window + 1)
        self.received = 0
        self._reported = 0

    def add(self, t_ns: int, size_bytes: int) -> None:
        self._samples.append((t_ns, size_bytes))
        self.received += 1

    def report(self) -> BandwidthReport | None:
        """The figures now (None until two messages arrived)."""
        s = self._samples
        new = self.received - self._reported
        self._reported = self.received
        if len(s) < 2:
            return None
        span = (s[-1][0] - s[0][0]) / 1e9
        sizes = [b for _, b in s]
        carried = sum(sizes[1:])  # bytes that arrived during the span
        return BandwidthReport(
            bytes_per_s=carried / span if span > 0 else math.inf,
            mean_bytes=sum(sizes) / len(sizes),
            min_bytes=min(sizes),
            max_bytes=max(sizes),
            messages=len(sizes),
            new=new,
        )


# --- the session and the tap ------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Received:
    """A message a tap read, with its arrival time (``time.monotonic_ns()``)."""

    message: RawMessage
    received_ns: int

    @property
    def size_bytes(self) -> int:
        return wire_size(self.message)


class ToolSession:
    """What every tool needs: a ``zmq.Context``, a directory client, schemas, a CURVE identity.

    Args:
        directory: the directory's endpoint (None: :func:`default_directory`).
        timeout_s: how long a directory request may wait for its answer in all (two attempts).
        security: CURVE options (None or disabled: plain mode). The tool authenticates as
            ``security.key_name or name``; publishers must admit that name to be read.
        name: the tool's identity in secure mode.
        transport: heartbeats and reconnect intervals of the tool's sockets.

    Raises:
        SecurityError: secure mode and the tool's keys are missing.
    """

    def __init__(
        self,
        directory: str | None = None,
        *,
        timeout_s: float = 2.0,
        security: SecurityOptions | None = None,
        name: str = "vind-tool",
        transport: TransportOptions | None = None,
    ) -> None:
        if not timeout_s > 0:
            raise ValueError(f"timeout_s: expected a positive number of seconds, got {timeout_s}")
        self.endpoint = directory or default_directory()
        self.timeout_s = float(timeout_s)
        self.transport = transport or TransportOptions()
        self.security = security if security is not None and security.enabled else None
        self.name = name
        self.context: zmq.Context[zmq.Socket[bytes]] = zmq.Context()
        self._curve: CurveContext | None = None
        self._taps: list[TopicTap] = []
        options = DirectoryOptions(
            endpoint=self.endpoint, request_timeout_s=self.timeout_s / 2, retries=1
        )
        try:
            self.client = DirectoryClient(
                options,
                context=self.context,
                transport=self.transport,
                security=self.security,
                name=name,
            )
            if self.security is not None:
                self._curve = CurveContext(self.security, name, self.context)
        except BaseException:
            self.context.destroy(linger=0)
            raise
        self.decoder = SchemaDecoder(self.client)

    @property
    def secure(self) -> bool:
        return self.security is not None

    def _no_answer(self, err: DirectoryError) -> DirectoryError:
        if "no reply to" in str(err):
            return DirectoryError(
                f"directory {self.endpoint}: no answer within {self.timeout_s:g} s"
            )
        return err

    def ping(self) -> DirectoryInfo:
        """Epoch, uptime and TTL of the directory (``DirectoryError`` if it does not answer)."""
        try:
            return self.client.ping()
        except DirectoryError as err:
            raise self._no_answer(err) from err

    def topics(self) -> list[TopicEntry]:
        """Every topic published or subscribed, with type, publishers and subscribers."""
        try:
            return self.client.list_topics(with_schemas=False)
        except DirectoryError as err:
            raise self._no_answer(err) from err

    def lookup(self, topic: str, *, with_schemas: bool = False) -> TopicEntry | None:
        """One topic (None if the directory does not know it)."""
        check_topic(topic)
        try:
            entries = self.client.lookup(topic, with_schemas=with_schemas)
        except DirectoryError as err:
            raise self._no_answer(err) from err
        for e in entries:
            if e.topic == topic and (e.publishers or e.subscribers):
                if with_schemas and e.schema and e.message_type:
                    self.decoder.add(e.message_type, e.schema)
                return e
        return None

    def topic_info(self, topic: str) -> TopicDetails:
        """Type, publishers, subscribers and fields of a topic (``DirectoryError`` if unknown)."""
        entry = self.lookup(topic, with_schemas=True)
        if entry is None:
            raise DirectoryError(f"topic {topic!r}: unknown to the directory {self.endpoint}")
        fields: tuple[FieldSummary, ...] = ()
        if entry.schema and entry.message_type:
            fields = schema_fields(entry.schema, entry.message_type)
        return TopicDetails(
            entry.topic, entry.message_type, entry.publishers, entry.subscribers, fields
        )

    def node_entries(self) -> list[NodeEntry]:
        try:
            return self.client.list_nodes()
        except DirectoryError as err:
            raise self._no_answer(err) from err

    def graph(self, *, include_status: bool = False) -> SystemGraph:
        """Nodes and topics of the system (``/vind/status`` left out unless asked for)."""
        return build_graph(self.node_entries(), include_status=include_status)

    def decode(self, raw: RawMessage) -> Message:
        """Decode through the directory's schema of the message's type (``MessageError``)."""
        return self.decoder.decode(raw)

    def nodes(
        self, *, status_wait_s: float = 1.5, include_status_topic: bool = False
    ) -> list[NodeSummary]:
        """Every registered node with the health its ``NodeStatus`` reports.

        Listens to ``/vind/status`` until every node that publishes it has reported once, or
        for ``status_wait_s`` (a node's status period is 1 s by default).
        """
        entries = self.node_entries()
        expected = {n.name for n in entries if any(p.topic == STATUS_TOPIC for p in n.publications)}
        statuses: dict[str, Message] = {}
        if expected and status_wait_s > 0:
            with self.tap(STATUS_TOPIC) as tap:
                deadline = time.monotonic() + status_wait_s
                while not expected <= statuses.keys():
                    left = deadline - time.monotonic()
                    if left <= 0:
                        break
                    for r in tap.poll(min(left, 0.1)):
                        try:
                            msg = self.decode(r.message)
                        except MessageError:
                            continue
                        statuses[str(getattr(msg, "node", "")) or r.message.publisher] = msg
        out = []
        for n in sorted(entries, key=lambda e: e.name):
            pubs = tuple(
                p.topic for p in n.publications if include_status_topic or p.topic != STATUS_TOPIC
            )
            subs = tuple(t for t in n.subscriptions if include_status_topic or t != STATUS_TOPIC)
            st = statuses.get(n.name)
            if st is None:
                out.append(
                    NodeSummary(n.name, n.host, n.pid, n.instance, "?", pubs, subs, n.secure)
                )
                continue
            d = message_to_dict(st)
            health = str(d.get("health", "HEALTH_UNKNOWN")).removeprefix("HEALTH_")
            streams = tuple(
                (
                    str(s.get("topic", "")),
                    "out" if s.get("outgoing") else "in",
                    int(s.get("messages", 0)),
                    int(s.get("lost", 0)),
                    int(s.get("rejected", 0)),
                    float(s.get("rate_hz", 0.0)),
                )
                for s in d.get("streams", [])
            )
            out.append(
                NodeSummary(
                    n.name,
                    n.host,
                    n.pid,
                    n.instance,
                    health,
                    pubs,
                    subs,
                    n.secure,
                    str(d.get("last_error", "")),
                    float(d.get("uptime_s", math.nan)),
                    streams,
                )
            )
        return out

    def tap(self, topic: str, *, refresh_s: float = 1.0, hwm: int | None = None) -> TopicTap:
        """A generic subscription to ``topic`` that follows its publishers."""
        tap = TopicTap(self, topic, refresh_s=refresh_s, hwm=hwm)
        self._taps.append(tap)
        return tap

    def close(self) -> None:
        for tap in list(self._taps):
            tap.close()
        self.client.close()
        if self._curve is not None:
            self._curve.close()
            self._curve = None
        if not self.context.closed:
            self.context.destroy(linger=0)

    def __enter__(self) -> ToolSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class TopicTap:
    """A tool's generic subscription to one topic: any type, as :class:`RawMessage`.

    It connects to the publishers the directory lists and looks them up again every
    ``refresh_s``, so publishers that start, restart or stop later are followed. A directory
    that stops answering meanwhile keeps the connections made (data does not go through it).
    Use :meth:`ToolSession.tap`.
    """

    def __init__(
        self, session: ToolSession, topic: str, *, refresh_s: float = 1.0, hwm: int | None = None
    ) -> None:
        self.session = session
        self.topic = check_topic(topic)
        self.refresh_s = refresh_s
        self.subscriber = Subscriber(
            session.context,
            topic,
            None,
            options=session.transport,
            hwm=hwm,
            security=session._curve,
        )
        self._poller = zmq.Poller()
        self._polled: list[zmq.Socket[bytes]] = []
        self._next_lookup = 0.0
        self.directory_error = ""
        self.message_type = ""

    @property
    def publishers(self) -> list[str]:
        """Names of the publishers connected now."""
        return sorted({c.publisher for c in self.subscriber.connections})

    def refresh(self) -> int:
        """Look the topic's publishers up and follow them; returns how many are connected."""
        self._next_lookup = time.monotonic() + self.refresh_s
        try:
            entry = self.session.lookup(self.topic, with_schemas=not self.message_type)
        except DirectoryError as err:
            # each failed lookup blocks for the session's timeout: ask less often meanwhile
            self._next_lookup = time.monotonic() + max(self.refresh_s, 5.0)
            self.directory_error = str(err)
            return len(self.subscriber.connections)
        self.directory_error = ""
        publishers: Sequence[PublisherEntry] = entry.publishers if entry else ()
        if entry is not None and entry.message_type:
            self.message_type = entry.message_type
        self.subscriber.update_publishers(publishers, prune=True)
        return len(self.subscriber.connections)

    def poll(self, timeout_s: float) -> list[Received]:
        """Messages that arrive within ``timeout_s`` (returns as soon as some did)."""
        if time.monotonic() >= self._next_lookup:
            self.refresh()
        socks = self.subscriber.sockets
        if socks != self._polled:
            self._poller = zmq.Poller()
            for s in socks:
                self._poller.register(s, zmq.POLLIN)
            self._polled = socks
        wait = max(0.0, min(timeout_s, self._next_lookup - time.monotonic()))
        out: list[Received] = []
        if not socks:
            time.sleep(wait)
            return out

        def sink(value: object) -> None:
            assert isinstance(value, RawMessage)
            out.append(Received(value, time.monotonic_ns()))

        for sock, _ in self._poller.poll(round(wait * 1000)):
            self.subscriber.drain(sock, sink, limit=10_000)
        return out

    def close(self) -> None:
        self.subscriber.close()
        if self in self.session._taps:
            self.session._taps.remove(self)

    def __enter__(self) -> TopicTap:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
