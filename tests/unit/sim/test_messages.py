"""The batch message builder applies the data layer's rules."""

from __future__ import annotations

import numpy as np
import pytest

from vind.errors import MessageError
from vind.msg import ClockBase, MessageKind, SensorMessage, sensor_message
from vind.sim._messages import build_messages, interleave


def _build(
    kind: MessageKind,
    values: np.ndarray,
    cov: np.ndarray,
    mask: int,
    stamps: np.ndarray | None = None,
) -> list[SensorMessage]:
    if stamps is None:
        stamps = np.arange(len(values), dtype=np.int64) * 10
    return build_messages(
        kind, stamps, values, cov, mask=mask, frame_id="f", source_id="s", clock=ClockBase.SIM
    )


def test_equal_to_sensor_message() -> None:
    rng = np.random.default_rng(0)
    q = rng.normal(size=(5, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    values = np.hstack([rng.normal(size=(5, 3)), q])
    cov = np.diag([1.0, 2, 3, 4, 5, 6])
    msgs = _build(MessageKind.POSE3D, values, cov, 0b111111)
    for i, m in enumerate(msgs):
        ref = sensor_message(
            MessageKind.POSE3D,
            10 * i,
            values[i],
            cov,
            frame_id="f",
            source_id="s",
            seq=i,
            clock=ClockBase.SIM,
        )
        assert m.equals(ref)
        assert not m.values.flags.writeable and not m.covariance.flags.writeable


def test_rejections_name_the_message() -> None:
    cov = np.eye(3)
    bad = np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]])
    with pytest.raises(MessageError, match=r"Pose2D\[1\]\.x: expected a finite value"):
        _build(MessageKind.POSE2D, bad, cov, 0b111)
    _build(MessageKind.POSE2D, bad, cov, 0b110)  # NaN masked out is fine
    with pytest.raises(MessageError, match=r"Pose2D\[1\]\.header\.stamp_ns: expected a time ≥ 0"):
        _build(MessageKind.POSE2D, np.zeros((2, 3)), cov, 0b111, stamps=np.array([0, -5]))
    covs = np.stack([np.eye(3), np.diag([1.0, -1.0, 1.0])])
    with pytest.raises(MessageError, match=r"Pose2D\[1\]\.covariance"):
        _build(MessageKind.POSE2D, np.zeros((2, 3)), covs, 0b111)
    q_bad = np.array([[0, 0, 0, 1, 0, 0, 0], [0, 0, 0, 2, 0, 0, 0]], dtype=float)
    with pytest.raises(MessageError, match=r"Pose3D\[1\]\.orientation"):
        _build(MessageKind.POSE3D, q_bad, np.eye(6), 0b111111)


def test_interleave_and_empty() -> None:
    a = _build(MessageKind.POSE2D, np.zeros((2, 3)), np.eye(3), 0b111)
    b = _build(MessageKind.TWIST2D, np.zeros((2, 3)), np.eye(3), 0b111)
    assert [m.kind for m in interleave(a, b)] == [MessageKind.POSE2D, MessageKind.TWIST2D] * 2
    assert _build(MessageKind.POSE2D, np.zeros((0, 3)), np.eye(3), 0b111) == []
