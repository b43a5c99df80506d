"""Rate, jitter, loss and bandwidth on synthetic streams."""

from __future__ import annotations

import numpy as np
import pytest

from vind.transport import RawMessage
from vind.transport.framing import message_frame
from vind.transport.inspection import (
    BandwidthMonitor,
    RateMonitor,
    wire_size,
)

MS = 1_000_000  # ns


# --- rate, jitter, loss -----------------------------------------------------------------------


def test_rate_jitter_and_loss_of_a_synthetic_stream_with_a_known_gap() -> None:
    """100 Hz with ±1 ms jitter (odd seq late, even seq early); seq 100..104 never arrive."""
    seqs = [s for s in range(200) if not 100 <= s < 105]
    times = [10 * MS * (s + 1) + (MS if s % 2 else -MS) for s in seqs]
    mon = RateMonitor(window=10_000)
    for seq, t in zip(seqs, times, strict=True):
        mon.add(t, seq, "cam", 7)
    rep = mon.report()
    assert rep is not None
    assert (rep.received, rep.lost, rep.intervals, rep.new) == (195, 5, 194, 195)
    assert rep.loss_ratio == pytest.approx(5 / 200)
    assert rep.max_s == pytest.approx(0.060)  # the hole: seq 99 -> 105
    assert rep.min_s == pytest.approx(0.008)  # late -> early
    dts = np.diff(times) / 1e9
    assert rep.rate_hz == pytest.approx(194 / ((times[-1] - times[0]) / 1e9))
    assert rep.mean_s == pytest.approx(float(dts.mean()))
    assert rep.std_s == pytest.approx(float(dts.std()))
    again = mon.report()
    assert again is not None and again.new == 0


def test_rate_window_covers_the_last_intervals_only() -> None:
    mon = RateMonitor(window=10)
    for i in range(50):  # 50 ms period, then 10 ms
        mon.add(i * 50 * MS, i)
    t0 = 49 * 50 * MS
    for i in range(1, 21):
        mon.add(t0 + i * 10 * MS, 49 + i)
    rep = mon.report()
    assert rep is not None
    assert rep.intervals == 10
    assert rep.rate_hz == pytest.approx(100.0)
    assert rep.std_s == pytest.approx(0.0, abs=1e-12)
    assert rep.lost == 0 and rep.received == 70


def test_loss_is_counted_per_publisher_instance() -> None:
    mon = RateMonitor()
    for seq in range(10):  # two publishers interleaved, each in order
        mon.add(seq * 2 * MS, seq, "a", 1)
        mon.add(seq * 2 * MS + MS, seq * 2, "b", 1)  # b sends only every other seq: 9 lost
    assert mon.lost == 9
    # a restarted publisher (new instance) starts a new sequence: not a gap
    assert mon.add(100 * MS, 0, "a", 2) == 0
    # a repeat or a reordering is not a loss either
    assert mon.add(101 * MS, 5, "a", 1) == 0
    assert mon.add(102 * MS, 12, "a", 1) == 6
    assert mon.lost == 15


def test_rate_needs_two_messages_and_a_positive_window() -> None:
    mon = RateMonitor()
    assert mon.report() is None
    mon.add(0, 0)
    assert mon.report() is None
    with pytest.raises(ValueError, match="window"):
        RateMonitor(0)
    with pytest.raises(ValueError, match="window"):
        BandwidthMonitor(0)


def test_bandwidth_of_a_synthetic_stream() -> None:
    bw = BandwidthMonitor(window=100)
    assert bw.report() is None
    for i in range(11):  # 10 Hz, sizes 100 and 300 alternating
        bw.add(i * 100 * MS, 100 if i % 2 == 0 else 300)
    rep = bw.report()
    assert rep is not None
    # one second of span carries the 10 messages after the first: 5×300 + 5×100
    assert rep.bytes_per_s == pytest.approx(2000.0)
    assert rep.mean_bytes == pytest.approx((6 * 100 + 5 * 300) / 11)
    assert (rep.min_bytes, rep.max_bytes, rep.messages, rep.new) == (100, 300, 11, 11)


def test_wire_size_counts_the_whole_frame() -> None:
    raw = RawMessage("pose", "vind.v1.Pose2D", b"x" * 40, 3, "cam", 9)
    frame = message_frame("pose", "vind.v1.Pose2D", b"x" * 40, 3, 9, "cam")
    assert wire_size(raw) == len(frame) == len(b"pose\0vind.v1.Pose2D\0") + 17 + 3 + 40


# --- schemas and rendering --------------------------------------------------------------------
