"""Columnar batches: validation, NaN masking, conversion to and from messages, merging."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vind.errors import MessageError
from vind.msg import MessageBatch, MessageKind, decode, encode, merge_batches, sensor_message


def _pose3d_batch(n: int, seed: int = 0) -> MessageBatch:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    values = np.hstack([rng.normal(size=(n, 3)), q])
    a = rng.normal(size=(n, 6, 6))
    cov = a @ a.transpose(0, 2, 1)
    return MessageBatch.build(
        MessageKind.POSE3D, np.arange(n) * 10_000_000, values, cov, source_id="mocap"
    )


def test_batch_messages_round_trip_exactly() -> None:
    b = _pose3d_batch(50)
    msgs = list(b)
    assert len(msgs) == 50
    for i, m in enumerate(msgs):
        assert decode(m.kind, encode(m)).equals(m)
        assert np.array_equal(m.values, b.values[i])
    back = MessageBatch.from_messages(msgs)
    assert np.array_equal(back.stamps_ns, b.stamps_ns)
    assert np.array_equal(back.values, b.values)
    assert np.array_equal(back.covariance, b.covariance)
    assert back.source_id == "mocap"


def test_batch_agrees_with_single_message_validation() -> None:
    b = MessageBatch.build(MessageKind.TWIST2D, [5], [[1.0, math.nan, 2.0]], np.eye(3))
    single = sensor_message(MessageKind.TWIST2D, 5, [1.0, math.nan, 2.0], np.eye(3))
    assert b.message(0).equals(single)
    assert int(b.mask[0]) == 0b101


def test_nan_quaternion_masks_orientation() -> None:
    b = MessageBatch.build(MessageKind.POSE3D, [1], [[1, 2, 3, *[math.nan] * 4]], np.eye(6))
    assert int(b.mask[0]) == 0b000111


def test_sorted_by_stamp() -> None:
    b = MessageBatch.build(
        MessageKind.POSE2D, [30, 10, 20], [[3, 0, 0], [1, 0, 0], [2, 0, 0]], np.eye(3)
    )
    assert b.stamps_ns.tolist() == [10, 20, 30]
    assert b.values[:, 0].tolist() == [1, 2, 3]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"stamps_ns": [0.5]}, r"Pose2D\.stamps_ns: expected a 1-D array of integer nanoseconds"),
        ({"stamps_ns": [-1]}, r"Pose2D\[0\]\.header\.stamp_ns: expected a time ≥ 0 ns, got -1"),
        ({"values": [[1, 2]]}, r"Pose2D\.values: expected shape \(1, 3\)"),
        ({"covariance": np.eye(2)}, r"Pose2D\.covariance: expected shape \(1, 3, 3\)"),
        (
            {"covariance": np.diag([1, -2, 1])},
            r"Pose2D\[0\]\.covariance\[4\] \(variance of component 1\)",
        ),
        ({"covariance": [[1, 1, 0], [0, 1, 0], [0, 0, 1]]}, r"expected a symmetric matrix"),
        (
            {"covariance": np.diag([1, np.inf, 1])},
            r"Pose2D\[0\]\.covariance\[4\] \(row 1, col 1\): expected a finite",
        ),
        ({"values": [[np.inf, 0, 0]]}, r"Pose2D\[0\]\.x: expected a finite value"),
        ({"mask": 9}, r"Pose2D\[0\]\.mask: expected a bitfield of 3 components \(0\.\.7\), got 9"),
    ],
)
def test_invalid_batches_name_field_and_row(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {
        "stamps_ns": [0],
        "values": [[1.0, 2.0, 3.0]],
        "covariance": np.eye(3),
        "mask": None,
    }
    args.update(kwargs)
    with pytest.raises(MessageError, match=match):
        MessageBatch.build(MessageKind.POSE2D, **args)  # type: ignore[arg-type]


def test_non_unit_quaternion_rejected() -> None:
    with pytest.raises(MessageError, match=r"Pose3D\[0\]\.orientation: expected a unit quaternion"):
        MessageBatch.build(MessageKind.POSE3D, [0], [[0, 0, 0, 2, 0, 0, 0]], np.eye(6))


def test_from_messages_rejects_mixed_kinds() -> None:
    a = sensor_message(MessageKind.POSE2D, 0, [0, 0, 0], np.eye(3))
    b = sensor_message(MessageKind.TWIST2D, 0, [0, 0, 0], np.eye(3))
    with pytest.raises(MessageError, match="batch of Pose2D: message 1 is a Twist2D"):
        MessageBatch.from_messages([a, b])


def test_merge_is_time_ordered_and_stable() -> None:
    a = MessageBatch.build(MessageKind.POSE2D, [0, 20, 40], np.zeros((3, 3)), np.eye(3))
    b = MessageBatch.build(MessageKind.TWIST2D, [10, 20, 30], np.zeros((3, 3)), np.eye(3))
    order = list(merge_batches([("a", a), ("b", b)]))
    assert order == [("a", 0), ("b", 0), ("a", 1), ("b", 1), ("b", 2), ("a", 2)]


def test_shift_and_slice() -> None:
    b = _pose3d_batch(10)
    s = b.shifted(-5).slice(2, 4)
    assert s.stamps_ns.tolist() == [19_999_995, 29_999_995]
    assert len(s) == 2
