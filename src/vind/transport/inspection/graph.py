"""What the directory knows, as tools show it: topic details, node summaries and the system
graph (publishers -> topics -> subscribers) as text or Graphviz dot.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from vind.transport.inspection.messages import (
    FieldSummary,
)
from vind.transport.options import (
    STATUS_TOPIC,
)
from vind.transport.records import NodeEntry, PublisherEntry

__all__ = [
    "GraphEdge",
    "NodeSummary",
    "SystemGraph",
    "TopicDetails",
    "build_graph",
    "graph_dot",
    "graph_text",
]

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
        rejected_by_reason: (reason, count) of every message the node refused, from its status.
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
    rejected_by_reason: tuple[tuple[str, int], ...] = ()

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
            "rejected_by_reason": dict(self.rejected_by_reason),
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
