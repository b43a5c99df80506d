"""Rate, jitter, loss and bandwidth of a stream: plain objects fed with ``(time, message)``, so
they are tested on synthetic streams. :class:`RateMonitor` (rate, interval min/max/std = jitter,
lost messages from the sequence gaps) and :class:`BandwidthMonitor` (bytes/s, message sizes).
"""

from __future__ import annotations

import collections
import itertools
import math
from dataclasses import dataclass

from vind.transport.framing import META, RawMessage

__all__ = ["BandwidthMonitor", "BandwidthReport", "RateMonitor", "RateReport", "wire_size"]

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
