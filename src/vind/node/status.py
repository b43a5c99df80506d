"""``NodeStatus``: what every node says about itself on ``/vind/status``."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from vind.msg import Health, NodeStatus
from vind.transport.stats import StreamStats

__all__ = [
    "HEALTH_DEGRADED",
    "HEALTH_ERROR",
    "HEALTH_OK",
    "HEALTH_STOPPING",
    "HEALTH_UNKNOWN",
    "build_status",
    "health_name",
]

HEALTH_UNKNOWN = Health.HEALTH_UNKNOWN
HEALTH_OK = Health.HEALTH_OK
HEALTH_DEGRADED = Health.HEALTH_DEGRADED
HEALTH_ERROR = Health.HEALTH_ERROR
HEALTH_STOPPING = Health.HEALTH_STOPPING


def health_name(health: int) -> str:
    """``OK``, ``DEGRADED``, ... of a ``Health`` value."""
    return Health.Name(health).removeprefix("HEALTH_")  # type: ignore[arg-type]


def build_status(
    *,
    node: str,
    host: str,
    pid: int,
    health: int,
    uptime_s: float,
    streams: Iterable[StreamStats],
    last_error: str,
    last_error_stamp_ns: int,
    secure: bool,
    stamp_ns: int,
    clock_base: int,
    source_id: str = "",
    rejected_by_reason: Mapping[str, int] | None = None,
) -> NodeStatus:
    """A ``NodeStatus`` message (its ``header.seq`` is stamped by the publisher)."""
    st = NodeStatus(
        node=node,
        host=host,
        pid=pid,
        health=health,  # type: ignore[arg-type]
        uptime_s=uptime_s,
        last_error=last_error,
        last_error_stamp_ns=last_error_stamp_ns,
        secure=secure,
    )
    st.header.stamp_ns = stamp_ns
    st.header.source_id = source_id or node
    st.header.clock = clock_base  # type: ignore[assignment]
    for s in streams:
        s.to_proto(st.streams.add())
    for reason, n in (rejected_by_reason or {}).items():
        st.rejected_by_reason[reason] = n
    return st
