"""The library behind ``vind topic``, ``vind node`` and ``vind graph``: look at a running system.

Everything here decodes through the schemas the directory keeps
(:class:`~vind.transport.schemas.SchemaDecoder`): no generated code is needed for the types on
the wire. By job:

- :mod:`.session`: :class:`ToolSession` (one ``zmq.Context``, a directory client, a CURVE
  identity in secure mode) answers the directory questions and opens a :class:`TopicTap`, a
  generic subscription that follows the topic's publishers as they come and go;
- :mod:`.monitors`: :class:`RateMonitor` (rate, jitter, loss from sequence gaps) and
  :class:`BandwidthMonitor`, plain objects fed with ``(time, message)``;
- :mod:`.messages`: field summaries of a schema, decoded messages as data and as text;
- :mod:`.graph`: topic details, node summaries, the system graph as text or Graphviz dot.

Tools do not register at the directory: they only look up, so they never appear in
``vind node list`` and cannot disturb a running system.
"""

from vind.transport.inspection.graph import (
    GraphEdge,
    NodeSummary,
    SystemGraph,
    TopicDetails,
    build_graph,
    graph_dot,
    graph_text,
)
from vind.transport.inspection.messages import (
    FieldSummary,
    format_message,
    message_to_dict,
    schema_fields,
)
from vind.transport.inspection.monitors import (
    BandwidthMonitor,
    BandwidthReport,
    RateMonitor,
    RateReport,
    wire_size,
)
from vind.transport.inspection.session import (
    DIRECTORY_ENV,
    KEYS_DIR_ENV,
    Received,
    ToolSession,
    TopicTap,
    default_directory,
    poll_taps,
    status_owner,
)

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
    "poll_taps",
    "schema_fields",
    "status_owner",
    "wire_size",
]
