"""Per-stream counters: what a publisher sent, what a subscriber received, lost and rejected.

The hot path only increments integers; rates are computed when someone asks.
"""

from __future__ import annotations

import time

from vind.msg import StreamCounters

__all__ = ["StreamStats"]

_RATE_WINDOW_S = 0.5


class StreamStats:
    """Counters of one stream (one topic of one node, in one direction).

    Attributes:
        topic, message_type, outgoing: which stream.
        messages: messages sent (publisher) or accepted (subscriber).
        bytes: bytes of every frame sent or received (rejected messages included).
        lost: gaps in the publishers' sequence numbers (dropped on the way, e.g. over a HWM).
        rejected_malformed: wrong frame count, topic, type, publisher frame or payload.
        rejected_unauthorised: sent by a node the policy does not allow on this topic.
        dropped: accepted but not handed on: superseded in latest-only mode, or a full queue.
        last_stamp_ns: header stamp of the last sensor message (0 if unknown).
        last_error: the last rejection's reason.
    """

    __slots__ = (
        "_rate_count",
        "_rate_hz",
        "_rate_t",
        "bytes",
        "dropped",
        "last_error",
        "last_stamp_ns",
        "lost",
        "message_type",
        "messages",
        "outgoing",
        "rejected_malformed",
        "rejected_unauthorised",
        "topic",
    )

    def __init__(self, topic: str, message_type: str, *, outgoing: bool) -> None:
        self.topic = topic
        self.message_type = message_type
        self.outgoing = outgoing
        self.messages = 0
        self.bytes = 0
        self.lost = 0
        self.rejected_malformed = 0
        self.rejected_unauthorised = 0
        self.dropped = 0
        self.last_stamp_ns = 0
        self.last_error = ""
        self._rate_t = time.monotonic()
        self._rate_count = 0
        self._rate_hz = 0.0

    @property
    def rejected(self) -> int:
        return self.rejected_malformed + self.rejected_unauthorised

    def rate_hz(self, now_s: float | None = None) -> float:
        """Recent message rate: messages over the last window of at least 0.5 s."""
        now = time.monotonic() if now_s is None else now_s
        dt = now - self._rate_t
        if dt >= _RATE_WINDOW_S:
            self._rate_hz = (self.messages - self._rate_count) / dt
            self._rate_t = now
            self._rate_count = self.messages
        return self._rate_hz

    def to_proto(self, pb: StreamCounters | None = None) -> StreamCounters:
        """Fill a ``StreamCounters`` (rejected = malformed + unauthorised)."""
        out = StreamCounters() if pb is None else pb
        out.topic = self.topic
        out.outgoing = self.outgoing
        out.message_type = self.message_type
        out.messages = self.messages
        out.bytes = self.bytes
        out.lost = self.lost
        out.rejected = self.rejected
        out.rate_hz = self.rate_hz()
        out.last_stamp_ns = self.last_stamp_ns
        return out

    def as_dict(self) -> dict[str, object]:
        return {
            "topic": self.topic,
            "message_type": self.message_type,
            "outgoing": self.outgoing,
            "messages": self.messages,
            "bytes": self.bytes,
            "lost": self.lost,
            "rejected_malformed": self.rejected_malformed,
            "rejected_unauthorised": self.rejected_unauthorised,
            "dropped": self.dropped,
            "rate_hz": self.rate_hz(),
            "last_stamp_ns": self.last_stamp_ns,
            "last_error": self.last_error,
        }

    def __repr__(self) -> str:
        d = "out" if self.outgoing else "in"
        return (
            f"StreamStats({self.topic!r} {d}, messages={self.messages}, lost={self.lost}, "
            f"rejected={self.rejected_malformed}+{self.rejected_unauthorised}, "
            f"dropped={self.dropped})"
        )
