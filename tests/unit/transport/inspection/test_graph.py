"""The system graph from node entries, as text and dot."""

from __future__ import annotations

from vind.transport import STATUS_TOPIC
from vind.transport.inspection import (
    build_graph,
    graph_dot,
    graph_text,
)
from vind.transport.records import NodeEntry, PublicationEntry


def test_graph_from_node_entries() -> None:
    def node(name: str, pubs: list[tuple[str, str]], subs: list[str]) -> NodeEntry:
        publications = tuple(PublicationEntry(t, ty, "tcp://h:1") for t, ty in pubs)
        return NodeEntry(name, f"host-{name}", 1, 1, publications, tuple(subs), False, "", 0, 0, "")

    status = (STATUS_TOPIC, "vind.v1.NodeStatus")
    g = build_graph(
        [
            node("cam", [("pose", "vind.v1.Pose2D"), status], []),
            node("ekf", [("estimate", "vind.v1.Estimate"), status], ["pose", "imu0"]),
            node("idle", [], []),
        ]
    )
    assert STATUS_TOPIC not in g.topics
    assert g.topics == {"estimate": "vind.v1.Estimate", "imu0": "", "pose": "vind.v1.Pose2D"}
    assert graph_text(g).splitlines() == [
        "ekf -> estimate [vind.v1.Estimate] -> (no subscriber)",
        "(no publisher) -> imu0 [?] -> ekf",
        "cam -> pose [vind.v1.Pose2D] -> ekf",
        "idle (host-idle): no topics",
    ]
    dot = graph_dot(g)
    assert dot.startswith("digraph vind {") and dot.rstrip().endswith("}")
    assert '"n:cam" -> "t:pose";' in dot and '"t:pose" -> "n:ekf";' in dot
    assert '"t:pose" [label="pose\\nvind.v1.Pose2D", shape=box' in dot
    assert '"n:ekf" [label="ekf\\nhost-ekf", shape=ellipse];' in dot
    assert STATUS_TOPIC in build_graph([node("cam", [status], [])], include_status=True).topics
