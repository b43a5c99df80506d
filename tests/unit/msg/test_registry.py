"""Schemas, the fast protobuf backend, and freshness of the generated code."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vind.errors import MessageError
from vind.msg import (
    MESSAGE_TYPES,
    MessageKind,
    encode,
    message_class,
    parse_with_schema,
    protobuf_backend,
    require_fast_backend,
    schema_of,
    sensor_message,
)

ROOT = Path(__file__).resolve().parents[3]


def test_fast_upb_backend_is_active() -> None:
    assert protobuf_backend() == "upb"
    require_fast_backend()


def test_all_types_registered() -> None:
    for kind in MessageKind:
        assert kind.full_name in MESSAGE_TYPES
    for name in ("vind.v1.Header", "vind.v1.Estimate", "vind.v1.NodeStatus"):
        assert message_class(name).DESCRIPTOR.full_name == name
    with pytest.raises(MessageError, match="unknown message type 'vind.v1.Nope'"):
        message_class("vind.v1.Nope")


@pytest.mark.parametrize("kind", list(MessageKind))
def test_decode_through_schema_without_generated_code(kind: MessageKind) -> None:
    cls = message_class(kind.full_name)
    schema = schema_of(cls)
    values = [1.0, 2.0, 3.0] + ([4.0, 5.0, 6.0] if kind.spec.is_3d else [])
    if kind is MessageKind.POSE3D:
        values = [1.0, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0]
    if kind is MessageKind.RANGE:
        values = [1.0, 2.0, 3.0, 4.0, 5.0]
    m = sensor_message(kind, 42, values, np.eye(kind.spec.dim), source_id="s")
    dyn = parse_with_schema(schema, kind.full_name, encode(m))
    assert dyn.DESCRIPTOR.full_name == kind.full_name
    assert type(dyn) is not cls  # a class of its own pool
    assert dyn.header.stamp_ns == 42  # type: ignore[attr-defined]
    assert dyn.header.source_id == "s"  # type: ignore[attr-defined]


def test_bad_schema_is_a_message_error() -> None:
    with pytest.raises(MessageError, match="not a FileDescriptorSet"):
        parse_with_schema(b"\xff\xff", "vind.v1.Pose2D", b"")
    schema = schema_of(message_class("vind.v1.Header"))
    with pytest.raises(MessageError, match="does not define message type 'vind.v1.Pose2D'"):
        parse_with_schema(schema, "vind.v1.Pose2D", b"")


@pytest.mark.skipif(
    importlib.util.find_spec("grpc_tools") is None, reason="needs the dev extra (grpcio-tools)"
)
def test_committed_generated_code_is_fresh() -> None:
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "gen_proto.py"), "--check"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
