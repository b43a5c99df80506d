"""Clocks: wall time live, set time in replay."""

from __future__ import annotations

import time

from vind.msg import ClockBase
from vind.node import Clock, ReplayClock, WallClock


def test_wall_clock() -> None:
    c = WallClock()
    assert isinstance(c, Clock) and c.live and c.clock_base == ClockBase.EPOCH
    assert abs(c.now_ns() - time.time_ns()) < 50_000_000
    a = c.monotonic_ns()
    assert c.monotonic_ns() >= a


def test_replay_clock_set_advance_and_listeners() -> None:
    c = ReplayClock(100)
    assert isinstance(c, Clock) and not c.live and c.clock_base == ClockBase.SIM
    woken: list[int] = []

    def wake() -> None:
        woken.append(c.now_ns())

    c.add_listener(wake)
    c.set_ns(5_000)
    assert c.now_ns() == c.monotonic_ns() == 5_000
    assert c.advance_ns(1_000) == 6_000
    c.remove_listener(wake)
    c.set_ns(1)
    assert woken == [5_000, 6_000]
