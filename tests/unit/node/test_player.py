"""vind.node.player: the file's problems are found by the constructor, before any node."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vind.errors import InteropError
from vind.interop.mcap_file import RecordingWriter
from vind.msg import MessageKind, encode, message_class, schema_of, sensor_message
from vind.node.player import Player, PlayOptions

pytest.importorskip("mcap", reason="the 'record' extra (mcap) is not installed")

T0 = 1_700_000_000_000_000_000


def _recording(path: Path) -> Path:
    """Three 2D poses on each of /odom and /mocap."""
    schema = schema_of(message_class("vind.v1.Pose2D"))
    with RecordingWriter(path) as w:
        for topic in ("/odom", "/mocap"):
            ch = w.channel(topic, "vind.v1.Pose2D", schema, "sim", 1)
            for i in range(3):
                msg = sensor_message(
                    MessageKind.POSE2D, T0 + i * 10**8, [float(i), 0.0, 0.0], np.eye(3) * 1e-4
                )
                w.write(ch, encode(msg, i), seq=i, receive_ns=T0 + i * 10**8)
    return path


def test_an_unknown_topic_names_the_recordings_topics(tmp_path: Path) -> None:
    path = _recording(tmp_path / "run.mcap")
    with pytest.raises(
        InteropError,
        match=r"run.mcap: no messages of /nosuch to play; the recording has /mocap, /odom$",
    ):
        Player(path, PlayOptions(topics=("/nosuch",)))
    assert len(Player(path, PlayOptions(topics=("/odom",))).messages) == 3
