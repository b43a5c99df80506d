"""Three hosts as network namespaces on a bridge: the sensor host's link is cut for 2 s.

Hosts: ``dir`` runs ``vind directory``, ``sensor`` a publisher at 100 Hz whose messages carry
their send time (CLOCK_MONOTONIC, one clock for the whole machine), ``sub`` a subscriber that
reports its arrival gaps, the latency of what it receives and the connection events of its
sockets. The sensor's bridge port goes down for 2 s and comes back; the subscriber must notice
(heartbeat disconnect within ~1.5 s), receive again within ~2 s of the link's return, count the
messages lost in the outage, and get no stale burst (what arrives after the outage is fresh).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest

from tests.integration import _netns

pytestmark = [
    pytest.mark.integration,
    pytest.mark.netns,
    pytest.mark.timeout(60),
    pytest.mark.xdist_group("netns"),
]

RATE_HZ = 100.0
OUTAGE_S = 2.0
PORT = 5550


@pytest.fixture
def net() -> Iterator[_netns.Lan]:
    reason = _netns.netns_unavailable()
    if reason is not None:
        pytest.skip(reason)
    with _netns.lan(["dir", "sensor", "sub"]) as lan:
        yield lan


def _since(t_ns: int, ref_ns: int) -> float:
    return (t_ns - ref_ns) / 1e9


def test_link_cut_detected_recovered_loss_counted_no_stale_burst(net: _netns.Lan) -> None:
    directory = f"tcp://{net.addrs['dir']}:{PORT}"
    timing = ["--ttl-s", "3", "--refresh-s", "0.5"]
    d = net.proc("dir", ["directory", "--endpoint", directory, "--ttl-s", "3"], module="vind")
    d.wait_for(lambda ln: ln.get("text", "").startswith("vind directory:"), 15)
    sub = net.proc(
        "sub",
        ["sub", "--name", "ekf", "--directory", directory, "--track", "--report-s", "0.05",
         "--bind-host", net.addrs["sub"], *timing],
    )  # fmt: skip
    pub = net.proc(
        "sensor",
        ["pub", "--name", "cam", "--directory", directory, "--rate", str(RATE_HZ),
         "--stamp-now", "--bind-host", net.addrs["sensor"], *timing],
    )  # fmt: skip
    pub.wait_for(lambda ln: ln["event"] == "ready", 15)
    before = sub.stats_where(lambda s: s["received"] >= 100 and s["connected"] == ["cam"], 15)
    assert before["lost"] == 0 and before["stale"] == 0, before
    assert not before["gaps"], before["gaps"]

    sent_before, t_before = pub.fresh_stats()["sent"], time.monotonic()
    t_cut = time.monotonic_ns()
    net.cut("sensor")
    time.sleep(OUTAGE_S)
    net.restore("sensor")
    t_restore = time.monotonic_ns()

    # data again, and one more second of it after the outage
    after = sub.stats_where(
        lambda s: bool(s["gaps"]) and _since(s["now_ns"], s["gaps"][-1]["end_ns"]) > 1.0, 10
    )
    sent_after, t_after = pub.fresh_stats()["sent"], time.monotonic()
    # the publisher's own rate (its timer skips periods it misses on a loaded machine)
    rate_hz = (sent_after - sent_before) / (t_after - t_before)
    (gap,) = after["gaps"]
    events: list[list[Any]] = after["conn_events"]
    disconnects = [_since(t, t_cut) for t, what in events if what == "disconnected" and t > t_cut]
    reconnects = [_since(t, t_cut) for t, what in events if what == "connected" and t > t_cut]
    detection_s = disconnects[0] if disconnects else float("inf")
    silence_from_s = _since(gap["start_ns"], t_cut)  # last message before the outage
    recovery_s = _since(gap["end_ns"], t_restore)  # first message after it
    lost_in_gap = gap["seq_after"] - gap["seq_before"] - 1
    expected_lost = rate_hz * _since(gap["end_ns"], gap["start_ns"])
    print(
        f"detection {detection_s:.3f} s after the cut (heartbeat disconnect), last message "
        f"{silence_from_s:+.3f} s, first message {recovery_s:.3f} s after the restore, "
        f"reconnects at {[round(r, 3) for r in reconnects]} s; lost {after['lost']} "
        f"(seq gap {lost_in_gap}, expected ≈ {expected_lost:.0f} at {rate_hz:.1f} Hz); first "
        f"latency {gap['first_latency_ms']:.1f} ms, max latency in the second after "
        f"{gap['after_max_latency_ms']:.1f} ms over {gap['after_count']} messages; "
        f"stale {after['stale']}"
    )
    # the outage is seen: silence from the cut on, and the heartbeat closes the connection
    assert -0.1 < silence_from_s < 0.1, silence_from_s
    assert detection_s < 1.5, events
    # data resumes within ~2 s of the link's return
    assert 0 <= recovery_s < 2.0, recovery_s
    # the loss is counted: the seq gap, as many as were sent while nothing arrived
    assert after["lost"] - before["lost"] == lost_in_gap, (after["lost"], lost_in_gap)
    assert abs(lost_in_gap - expected_lost) <= 0.1 * expected_lost + 5, (
        lost_in_gap,
        expected_lost,
    )
    assert lost_in_gap >= rate_hz * OUTAGE_S * 0.9
    # no stale burst: what arrives after the outage was sent after it
    assert after["stale"] == 0, after["stale"]
    assert gap["first_latency_ms"] < 100.0, gap
    assert gap["after_max_latency_ms"] < 100.0, gap
    assert gap["after_count"] >= 0.8 * rate_hz, gap
    assert after["rejected_malformed"] == 0 and after["rejected_unauthorised"] == 0
