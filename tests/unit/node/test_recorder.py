"""The recorder against a live in-process system (a real directory and publishers over tcp):
named topics that no publisher serves are reported once after the wait, and in the summary and
the file's metadata unless a publisher turned up later."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support.procs import LiveSystem
from vind.msg import MessageKind
from vind.node import Node, NodeOptions
from vind.transport import DirectoryOptions

pytest.importorskip("mcap", reason="the 'record' extra (mcap) is not installed")


@pytest.fixture(scope="module")
def live() -> Iterator[LiveSystem]:
    with LiveSystem(rate_hz=200.0) as system:
        yield system


def test_named_topics_without_a_publisher_are_reported(live: LiveSystem, tmp_path: Path) -> None:
    from vind.interop.mcap_file import recording_info
    from vind.node.recorder import Recorder, RecordOptions

    opts = NodeOptions(directory=DirectoryOptions(endpoint=live.endpoint), status_period_s=0)
    out = tmp_path / "rec.mcap"
    options = RecordOptions(
        topics=("pose", "nosuchtopic", "late", "imu0"), duration_s=2.0, publisher_wait_s=0.4
    )
    recorder = Recorder(out, options, opts)
    said: list[tuple[str, float]] = []
    start = time.monotonic()
    late: list[Node] = []

    def late_publisher() -> None:
        # "late" gets its publisher after the warning: it is not in the final account
        node = Node("late-cam", opts)
        late.append(node)
        node.publisher("late", MessageKind.POSE2D)
        node.start()

    timer = threading.Timer(1.0, late_publisher)
    timer.start()
    try:
        summary = recorder.run(on_no_publisher=lambda t: said.append((t, time.monotonic() - start)))
    finally:
        timer.join()
        for node in late:
            node.close()
    # said once each, after the wait and not before; imu0 has a subscriber but no publisher
    assert [t for t, _ in said] == ["nosuchtopic", "late", "imu0"]
    assert all(0.4 <= at < 1.0 for _, at in said), said
    assert summary.no_publisher == ["nosuchtopic", "imu0"]
    assert summary.written["pose"] > 0 and set(summary.written) == {"pose"}
    assert recording_info(out).recorder["no_publisher"] == ["nosuchtopic", "imu0"]


def test_a_recording_shorter_than_the_wait_says_nothing_early(
    live: LiveSystem, tmp_path: Path
) -> None:
    from vind.node.recorder import Recorder, RecordOptions

    opts = NodeOptions(directory=DirectoryOptions(endpoint=live.endpoint), status_period_s=0)
    options = RecordOptions(topics=("pose", "nosuchtopic"), duration_s=0.5, publisher_wait_s=5)
    said: list[str] = []
    summary = Recorder(tmp_path / "short.mcap", options, opts).run(on_no_publisher=said.append)
    # the caller learns it from the summary (vind record then says it once, at the end)
    assert said == [] and summary.no_publisher == ["nosuchtopic"]
    assert summary.written["pose"] > 0


def test_what_arrives_past_the_message_limit_is_not_counted_dropped(
    live: LiveSystem, tmp_path: Path
) -> None:
    import numpy as np

    from vind.msg import sensor_message
    from vind.node.recorder import Recorder, RecordOptions

    opts = NodeOptions(directory=DirectoryOptions(endpoint=live.endpoint), status_period_s=0)
    options = RecordOptions(topics=("burst",), duration_s=10.0, max_messages=3)
    recorder = Recorder(tmp_path / "limit.mcap", options, opts)
    node = Node("burster", opts)
    pub = node.publisher("burst", MessageKind.POSE2D)
    node.start()
    result: list[object] = []
    thread = threading.Thread(target=lambda: result.append(recorder.run()))
    thread.start()
    try:
        deadline = time.monotonic() + 10
        while pub.subscriber_count() == 0:
            assert time.monotonic() < deadline, "the recorder never subscribed"
            time.sleep(0.01)
        # fifty at once: most are queued together, and only three are to be written
        for i in range(50):
            pub.publish(sensor_message(MessageKind.POSE2D, i + 1, [float(i), 0, 0], np.eye(3)))
        thread.join(15)
    finally:
        node.close()
    (summary,) = result
    assert summary.messages == 3  # type: ignore[attr-defined]
    assert summary.dropped == {}  # type: ignore[attr-defined]
