"""Schemas flattened to fields; decoded messages as data and as text."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vind.msg import Health, MessageKind, NodeStatus, encode, schema_of, sensor_message
from vind.transport.inspection import (
    format_message,
    message_to_dict,
    schema_fields,
)
from vind.v1 import sensor_pb2


def test_schema_fields_flatten_nested_messages() -> None:
    fields = {f.path: f for f in schema_fields(schema_of(sensor_pb2.Pose3D), "vind.v1.Pose3D")}
    assert list(fields)[:2] == ["header", "header.stamp_ns"]
    assert fields["header"].type == "vind.v1.Header"
    assert fields["header.stamp_ns"].type == "int64"
    assert fields["header.clock"].type == "enum vind.v1.ClockBase"
    assert fields["orientation.w"].type == "double"
    assert fields["covariance"].repeated and str(fields["covariance"]) == "covariance: double[]"
    assert fields["mask"].optional and str(fields["mask"]) == "mask: uint32 (optional)"
    status = [f.path for f in schema_fields(schema_of(NodeStatus), "vind.v1.NodeStatus")]
    assert "streams" in status and "streams.topic" not in status  # repeated: not expanded
    with pytest.raises(Exception, match="does not define"):
        schema_fields(schema_of(NodeStatus), "vind.v1.Nope")


def test_message_to_dict_and_text() -> None:
    m = sensor_message(
        MessageKind.POSE2D, 12, [1.0, float("nan"), 0.5], np.eye(3), frame_id="odom", seq=4
    )
    pb = sensor_pb2.Pose2D()
    pb.ParseFromString(encode(m))
    d = message_to_dict(pb)
    assert d["header"] == {
        "stamp_ns": 12,
        "frame_id": "odom",
        "source_id": "",
        "seq": 4,
        "clock": "CLOCK_BASE_EPOCH",
    }
    assert d["y"] == "NaN" and d["mask"] == 0b101
    json.dumps(d, allow_nan=False)  # valid JSON
    text = format_message(pb)
    assert text.splitlines()[:3] == ["header:", "  stamp_ns: 12", '  frame_id: "odom"']
    assert "y: 'NaN'" in text or 'y: "NaN"' in text
    assert "covariance: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]" in text
    # presence: an unset optional field is left out
    full = sensor_message(MessageKind.POSE2D, 1, [1.0, 2.0, 0.5], np.eye(3))
    pb2 = sensor_pb2.Pose2D()
    pb2.ParseFromString(encode(full))
    assert "mask" not in message_to_dict(pb2)
    # repeated messages as a list of items, enums by name
    st = NodeStatus(node="a", health=Health.HEALTH_DEGRADED)
    st.streams.add(topic="pose", messages=3)
    st.streams.add(topic="imu", outgoing=True)
    d = message_to_dict(st)
    assert d["health"] == "HEALTH_DEGRADED" and [s["topic"] for s in d["streams"]] == [
        "pose",
        "imu",
    ]
    lines = format_message(st).splitlines()
    i = lines.index("streams:")
    assert lines[i + 1] == '  - topic: "pose"' and "    messages: 3" in lines
