"""Clocks: wall time when live, recorded or simulated time in replay.

A node stamps its status and drives its timers with its clock. ``now_ns`` is the time messages
are stamped in (integer nanoseconds); ``monotonic_ns`` is what timers run on: it never jumps
with the wall clock (NTP) when live, and it is the replayed time in replay.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Protocol, runtime_checkable

from vind.msg import ClockBase

__all__ = ["Clock", "ReplayClock", "WallClock"]


@runtime_checkable
class Clock(Protocol):
    """What a node needs of a clock."""

    @property
    def live(self) -> bool:
        """True for wall time; False when time advances only as a replay sets it."""
        ...

    @property
    def clock_base(self) -> int:
        """``ClockBase`` of the stamps (EPOCH when live, SIM in replay)."""
        ...

    def now_ns(self) -> int:
        """Current time [ns] in the clock base."""
        ...

    def monotonic_ns(self) -> int:
        """Non-decreasing time [ns] for timers."""
        ...


class WallClock:
    """Wall time (``time.time_ns``) for stamps, ``time.monotonic_ns`` for timers."""

    live = True
    clock_base = ClockBase.EPOCH

    def now_ns(self) -> int:
        return time.time_ns()

    def monotonic_ns(self) -> int:
        return time.monotonic_ns()

    def __repr__(self) -> str:
        return "WallClock()"


class ReplayClock:
    """Time that advances only when the replay (or simulator) sets it.

    Thread-safe: a replay thread may set it while nodes read it. Setting it back in time is
    allowed (a replay that starts again); timers then re-arm from the new time.

    Args:
        start_ns: the initial time [ns].
        clock_base: ``ClockBase`` of the stamps (SIM by default; EPOCH for a recording of wall
            time).
    """

    live = False

    def __init__(self, start_ns: int = 0, *, clock_base: int = ClockBase.SIM) -> None:
        self._now = int(start_ns)
        self.clock_base = clock_base
        self._listeners: list[Callable[[], None]] = []
        self._lock = threading.Lock()

    def now_ns(self) -> int:
        return self._now

    def monotonic_ns(self) -> int:
        return self._now

    def set_ns(self, stamp_ns: int) -> None:
        """Move the time to ``stamp_ns`` and wake the nodes that use this clock."""
        self._now = int(stamp_ns)
        for wake in self._listeners:
            wake()

    def advance_ns(self, dt_ns: int) -> int:
        """Move the time forward by ``dt_ns``; returns the new time."""
        with self._lock:
            self._now += int(dt_ns)
            now = self._now
        for wake in self._listeners:
            wake()
        return now

    def add_listener(self, wake: Callable[[], None]) -> None:
        """Call ``wake()`` whenever the time is set (nodes use it to run due timers)."""
        with self._lock:
            self._listeners = [*self._listeners, wake]

    def remove_listener(self, wake: Callable[[], None]) -> None:
        with self._lock:
            self._listeners = [w for w in self._listeners if w is not wake]

    def __repr__(self) -> str:
        return f"ReplayClock({self._now})"
