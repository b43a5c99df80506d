"""Sensor messages: numpy → protobuf → bytes → protobuf → numpy round trips and validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vind.errors import MessageError
from vind.msg import (
    KIND_SPECS,
    ClockBase,
    MessageKind,
    SensorMessage,
    decode,
    encode,
    from_proto,
    proto_class,
    sensor_message,
    to_proto,
    validate_proto,
)

finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e9, max_value=1e9)
names = st.text(st.characters(codec="utf-8"), max_size=12)


@st.composite
def messages(draw: st.DrawFn, kind: MessageKind) -> SensorMessage:
    spec = KIND_SPECS[kind]
    if kind is MessageKind.POSE3D:
        q = np.array(draw(st.lists(finite, min_size=4, max_size=4)))
        if np.linalg.norm(q) < 1e-6 or not np.isfinite(np.linalg.norm(q)):
            q = np.array([1.0, 0.0, 0.0, 0.0])
        q = q / np.linalg.norm(q)
        values = np.concatenate([draw(st.lists(finite, min_size=3, max_size=3)), q])
    elif kind is MessageKind.RANGE:
        beacon = draw(st.one_of(st.none(), st.lists(finite, min_size=3, max_size=3)))
        values = np.array(
            [
                draw(st.floats(0.0, 1e6)),
                draw(st.integers(0, 2**32 - 1)),
                *([math.nan] * 3 if beacon is None else beacon),
            ]
        )
    else:
        values = np.array(draw(st.lists(finite, min_size=spec.dim, max_size=spec.dim)))
    a = np.array(draw(st.lists(finite, min_size=spec.dim**2, max_size=spec.dim**2)))
    a = a.reshape(spec.dim, spec.dim) * 1e-5
    cov = a @ a.T  # symmetric positive semi-definite
    cov = (cov + cov.T) / 2
    return sensor_message(
        kind,
        draw(st.integers(0, 2**63 - 1)),
        values,
        cov,
        mask=draw(st.integers(0, spec.full_mask)),
        frame_id=draw(names),
        source_id=draw(names),
        seq=draw(st.integers(0, 2**64 - 1)),
        clock=draw(st.sampled_from([ClockBase.EPOCH, ClockBase.BOOT, ClockBase.SIM])),
        mask_nan=False,
    )


@pytest.mark.parametrize("kind", list(MessageKind))
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_round_trip_is_exact(kind: MessageKind, data: st.DataObject) -> None:
    m = data.draw(messages(kind))
    payload = encode(m)
    back = decode(kind, payload)
    assert back.equals(m)
    # and through the protobuf object
    assert from_proto(to_proto(m)).equals(m)
    # the bytes themselves are stable
    assert encode(back) == payload


@pytest.mark.parametrize("kind", list(MessageKind))
def test_absent_mask_means_all_components(kind: MessageKind) -> None:
    pb = proto_class(kind)()
    spec = KIND_SPECS[kind]
    pb.covariance.extend([0.0] * spec.dim**2)
    if kind is MessageKind.POSE3D:
        pb.orientation.w = 1.0  # type: ignore[union-attr]
    m = from_proto(pb)
    assert m.mask == spec.full_mask
    assert m.used.all()
    assert not to_proto(m).HasField("mask")


def test_values_are_read_only() -> None:
    m = sensor_message(MessageKind.POSE2D, 1, [1, 2, 3], np.eye(3))
    with pytest.raises(ValueError, match="read-only"):
        m.values[0] = 5.0
    with pytest.raises(ValueError, match="read-only"):
        m.covariance[0, 0] = 5.0


def test_nan_component_is_masked_out_on_construction() -> None:
    m = sensor_message(MessageKind.TWIST2D, 10, [1.0, math.nan, 0.1], np.eye(3))
    assert m.mask == 0b101
    assert decode(MessageKind.TWIST2D, encode(m)).equals(m)


def test_nan_orientation_masks_all_rotation_components() -> None:
    m = sensor_message(MessageKind.POSE3D, 10, [1, 2, 3, *[math.nan] * 4], np.eye(6))
    assert m.mask == 0b000111


def test_quaternion_close_to_unit_is_normalised() -> None:
    m = sensor_message(MessageKind.POSE3D, 0, [0, 0, 0, 1.0002, 0, 0, 0], np.eye(6))
    assert m.q_wxyz.tolist() == [1.0, 0.0, 0.0, 0.0]


def test_pose3d_accessors_and_kind_check() -> None:
    m = sensor_message(MessageKind.POSE3D, 0, [1, 2, 3, 0, 1, 0, 0], np.eye(6))
    assert m.position_m.tolist() == [1, 2, 3]
    assert m.q_wxyz.tolist() == [0, 1, 0, 0]
    m2 = sensor_message(MessageKind.POSE2D, 0, [1, 2, 3], np.eye(3))
    with pytest.raises(MessageError, match="q_wxyz exists only on Pose3D, not on Pose2D"):
        _ = m2.q_wxyz


INVALID = [
    # (kind, values, covariance, kwargs, expected message)
    (MessageKind.POSE2D, [1, 2], np.eye(3), {}, r"Pose2D\.values: expected 3 values"),
    (MessageKind.POSE2D, [1, 2, 3], np.eye(2), {}, r"Pose2D\.covariance: expected shape \(3, 3\)"),
    (
        MessageKind.POSE2D,
        [1, 2, 3],
        [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]],
        {},
        r"Pose2D\.covariance: expected a symmetric matrix, got \[0,1\] = 0\.5 but \[1,0\] = 0\.0",
    ),
    (
        MessageKind.TWIST2D,
        [1, 2, 3],
        np.diag([1, -1, 1]),
        {},
        r"Twist2D\.covariance\[4\] \(variance of component 1\): expected ≥ 0, got -1",
    ),
    (
        MessageKind.ACCEL2D,
        [1, 2, 3],
        np.diag([1, math.inf, 1]),
        {},
        r"Accel2D\.covariance\[4\] \(row 1, col 1\): expected a finite value, got inf",
    ),
    (
        MessageKind.TWIST3D,
        [1, 2, 3, 4, math.inf, 6],
        np.eye(6),
        {},
        r"Twist3D\.angular\.y: expected a finite value \(or NaN if masked out\), got inf",
    ),
    (
        MessageKind.ACCEL3D,
        [1, math.nan, 3, 4, 5, 6],
        np.eye(6),
        {"mask_nan": False},
        r"Accel3D\.linear\.y: expected a finite value, got nan",
    ),
    (
        MessageKind.POSE3D,
        [0, 0, 0, 0.5, 0, 0, 0],
        np.eye(6),
        {},
        r"Pose3D\.orientation: expected a unit quaternion \(\|q\| = 1 ± 0\.001\), got \|q\| = 0\.5",
    ),
    (
        MessageKind.POSE3D,
        [math.inf, 0, 0, 1, 0, 0, 0],
        np.eye(6),
        {},
        r"Pose3D\.position\.x: expected a finite value",
    ),
    (MessageKind.POSE2D, [1, 2, 3], np.eye(3), {"mask": 8}, r"Pose2D\.mask: .*0\.\.7\), got 8"),
    (MessageKind.POSE3D, [0] * 3 + [1, 0, 0, 0], np.eye(6), {"mask": 64}, r"Pose3D\.mask"),
    (MessageKind.POSE2D, [1, 2, 3], np.eye(3), {"mask": -1}, r"Pose2D\.mask: .* got -1"),
]


@pytest.mark.parametrize(("kind", "values", "cov", "kwargs", "match"), INVALID)
def test_invalid_values_name_the_field(
    kind: MessageKind, values: list[float], cov: object, kwargs: dict[str, object], match: str
) -> None:
    with pytest.raises(MessageError, match=match):
        sensor_message(kind, 0, values, cov, **kwargs)  # type: ignore[arg-type]


def test_negative_or_float_stamp_rejected() -> None:
    with pytest.raises(MessageError, match=r"Pose2D\.header\.stamp_ns: expected a time ≥ 0"):
        sensor_message(MessageKind.POSE2D, -5, [0, 0, 0], np.eye(3))
    with pytest.raises(MessageError, match="expected integer nanoseconds, got 1.5"):
        sensor_message(MessageKind.POSE2D, 1.5, [0, 0, 0], np.eye(3))  # type: ignore[arg-type]


def test_received_garbage_is_a_message_error() -> None:
    with pytest.raises(MessageError, match=r"Pose3D: cannot parse 5 bytes"):
        decode(MessageKind.POSE3D, b"\xff\xff\xff\xff\xff")


def test_received_invalid_proto_is_rejected_with_field() -> None:
    pb = proto_class(MessageKind.POSE2D)()
    pb.covariance.extend([1.0] * 4)
    with pytest.raises(MessageError, match=r"Pose2D\.covariance: expected 9 values .* got 4"):
        validate_proto(pb)
    with pytest.raises(MessageError, match=r"Pose2D\.covariance: expected 9 values"):
        decode(MessageKind.POSE2D, pb.SerializeToString())


def test_masked_out_nan_is_accepted_on_the_wire() -> None:
    pb = proto_class(MessageKind.TWIST2D)()
    pb.covariance.extend(np.eye(3).reshape(-1).tolist())
    pb.vy = math.nan  # type: ignore[union-attr]
    pb.mask = 0b101
    m = from_proto(pb)
    assert m.mask == 0b101 and math.isnan(m.values[1])
    pb.mask = 0b111
    with pytest.raises(MessageError, match=r"Twist2D\.vy: expected a finite value, got nan"):
        from_proto(pb)


def test_with_seq_copies() -> None:
    m = sensor_message(MessageKind.POSE2D, 5, [1, 2, 3], np.eye(3), seq=1)
    assert m.with_seq(9).seq == 9 and m.seq == 1
