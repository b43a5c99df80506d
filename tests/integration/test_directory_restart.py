"""Real processes: the directory SIGKILLed and restarted mid-stream loses nothing; the
standalone directory stops cleanly on SIGINT/SIGTERM."""

from __future__ import annotations

import signal
import time

import pytest

from tests.support.procs import Proc, start_directory
from vind.errors import DirectoryError
from vind.transport import DirectoryClient, DirectoryOptions

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]

REFRESH_S = 0.5


def _client(endpoint: str) -> DirectoryClient:
    return DirectoryClient(DirectoryOptions(endpoint=endpoint, request_timeout_s=0.2, retries=0))


def test_directory_killed_and_restarted_mid_stream() -> None:
    first, endpoint = start_directory(ttl_s=1.5)
    second = None
    node_args = ["--directory", endpoint, "--refresh-s", str(REFRESH_S), "--ttl-s", "1.5"]
    try:
        with (
            Proc(["sub", "--name", "ekf", *node_args]) as sub,
            Proc(["pub", "--name", "cam", "--rate", "200", *node_args]) as pub,
        ):
            pub.wait_for(lambda ln: ln["event"] == "ready")
            before = sub.stats_where(lambda s: s["received"] >= 100)
            epoch = before["epoch"]
            first.kill(signal.SIGKILL)
            first.popen.wait(5)
            # the directory is down: data keeps flowing peer to peer
            down = sub.fresh_stats()
            during = sub.stats_where(lambda s: s["received"] >= down["received"] + 150, 5)
            assert during["lost"] == 0
            second, again = start_directory(endpoint, ttl_s=1.5)
            assert again == endpoint
            with _client(endpoint) as client:
                deadline = time.monotonic() + 5
                while True:  # wait until the new directory answers
                    try:
                        new_epoch = client.ping().epoch
                        break
                    except DirectoryError:
                        assert time.monotonic() < deadline
                t0 = time.monotonic()
                while {n.name for n in client.list_nodes()} != {"cam", "ekf"}:
                    assert time.monotonic() - t0 < 5, "nodes did not register again"
                    time.sleep(0.01)
                elapsed = time.monotonic() - t0
                (pose,) = client.lookup("pose")
                assert [p.node for p in pose.publishers] == ["cam"]
            assert new_epoch != epoch
            assert elapsed <= 2 * REFRESH_S, f"re-registered after {elapsed:.2f} s"
            after = sub.stats_where(
                lambda s: s["epoch"] == new_epoch and s["received"] >= during["received"] + 100
            )
            assert after["lost"] == 0 and after["rejected_malformed"] == 0
            assert after["connected"] == ["cam"]
            assert pub.stop() == 0 and sub.stop() == 0
    finally:
        first.close()
        if second is not None:
            second.close()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_standalone_directory_stops_cleanly(sig: signal.Signals) -> None:
    proc, endpoint = start_directory(ttl_s=2.0)
    with proc:
        with _client(endpoint) as client:
            assert client.ping().ttl_s == 2.0
        proc.kill(sig)
        assert proc.popen.wait(5) == 0
        deadline = time.monotonic() + 2
        while not any("stopped" in line for line in proc.stderr):
            assert time.monotonic() < deadline, proc.stderr
            time.sleep(0.01)
