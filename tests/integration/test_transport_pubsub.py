"""Real processes: publisher → subscriber through the directory, a publisher killed and
restarted, a slow subscriber whose memory stays bounded while the publisher floods."""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator

import pytest

from tests.support.procs import Proc, start_directory
from vind.transport import DirectoryClient

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]


@pytest.fixture
def directory() -> Iterator[str]:
    proc, endpoint = start_directory()
    try:
        yield endpoint
    finally:
        proc.close()


def test_publisher_to_subscriber_through_the_directory(directory: str) -> None:
    with (
        Proc(["sub", "--name", "ekf", "--directory", directory]) as sub,
        Proc(["pub", "--name", "cam", "--directory", directory, "--rate", "500"]) as pub,
    ):
        pub.wait_for(lambda ln: ln["event"] == "ready")
        st = sub.stats_where(lambda s: s["received"] >= 300, 10)
        assert st["lost"] == 0 and st["rejected_malformed"] == 0
        assert st["publishers"] == ["cam"]
        with DirectoryClient(directory) as client:
            nodes = {n.name: n for n in client.list_nodes()}
            assert {"cam", "ekf"} <= set(nodes)
            (pose,) = client.lookup("pose", with_schemas=True)
            assert pose.publishers[0].node == "cam" and pose.schema
            assert "pose" in nodes["ekf"].subscriptions
        assert pub.stop() == 0
        assert sub.stop() == 0


def test_publisher_killed_and_restarted_subscribers_reconnect(directory: str) -> None:
    args = ["pub", "--name", "cam", "--directory", directory, "--rate", "300"]
    with Proc(["sub", "--name", "ekf", "--directory", directory]) as sub:
        with Proc(args) as first:
            first_instance = first.wait_for(lambda ln: ln["event"] == "ready")["instance"]
            sub.stats_where(lambda s: s["received"] >= 100)
            first.kill(signal.SIGKILL)
            first.popen.wait(5)
        before = sub.last["received"]
        with Proc(args) as second:
            second_instance = second.wait_for(lambda ln: ln["event"] == "ready")["instance"]
            t0 = time.monotonic()
            st = sub.stats_where(
                lambda s: second_instance in s["instances"] and s["received"] >= before + 100, 8
            )
            reconnect_s = time.monotonic() - t0
            assert first_instance in st["instances"]
            assert st["lost"] == 0  # a new instance is a new sequence, not a gap
            # the old connection was closed, not retried for ever
            st = sub.stats_where(lambda s: s["connected"] == ["cam"], 5)
        assert reconnect_s < 5.0


def test_slow_subscriber_memory_stays_bounded(directory: str) -> None:
    """A 2 ms/message subscriber, a publisher flooding 32 kB messages: HWM 50 both sides."""
    size = 32_000
    common = ["--directory", directory, "--hwm", "50", "--payload-bytes", str(size)]
    with (
        Proc(["sub", "--name", "slow", "--slow-ms", "2", *common]) as sub,
        Proc(["pub", "--name", "flood", "--rate", "0", *common]) as pub,
    ):
        sub.stats_where(lambda s: s["received"] >= 50, 10)
        pub.stats_where(lambda s: s["subscribers"] >= 1)
        sub_start, pub_start = sub.fresh_stats(), pub.fresh_stats()
        time.sleep(2.0)  # let it flood
        sub_end, pub_end = sub.fresh_stats(), pub.fresh_stats()
        start_sub, start_pub = sub_start["rss_kb"], pub_start["rss_kb"]
        sent = pub_end["sent"] - pub_start["sent"]
        received = sub_end["received"] - sub_start["received"]
        growth = (sub_end["rss_kb"] - start_sub, pub_end["rss_kb"] - start_pub)
        print(f"sent {sent}, {sub_end}, rss growth sub/pub {growth} kB")
        # far more was offered than the bound below; what the slow one could not take was
        # dropped at the HWM, and the subscriber sees it as lost
        assert sent * size > 80_000_000, sent
        assert sub_end["lost"] > sub_start["lost"]
        assert received < sent // 2, (received, sent)
        assert growth[0] < 25_000 and growth[1] < 25_000, growth
