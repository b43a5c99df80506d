"""The one validator: verdicts and reasons over rows, and every path that uses it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vind.errors import MessageError
from vind.msg import (
    MessageBatch,
    MessageKind,
    decode,
    decode_rows,
    encode,
    from_proto,
    new_message,
    proto_class,
    sensor_message,
    to_proto,
    validate_rows,
)
from vind.msg.validation import _RULES, _row_reason

NAN = math.nan


def rng_values(
    range_m: float = 4.0, beacon_id: float = 7, beacon: tuple[float, ...] = (NAN, NAN, NAN)
) -> list[float]:
    return [range_m, beacon_id, *beacon]


@pytest.mark.parametrize(
    ("values", "variance", "match"),
    [
        (rng_values(range_m=NAN), 0.01, r"Range\.range_m: expected a finite value, got nan"),
        (rng_values(range_m=math.inf), 0.01, r"Range\.range_m: expected a finite value"),
        (rng_values(range_m=-0.5), 0.01, r"Range\.range_m: expected ≥ 0, got -0\.5"),
        (rng_values(), -1.0, r"Range\.covariance\[0\] \(variance of component 0\): expected ≥ 0"),
        (rng_values(), math.inf, r"Range\.covariance\[0\] \(row 0, col 0\): expected a finite"),
        (rng_values(beacon_id=2.5), 0.01, r"Range\.beacon_id: expected an integer in 0\.\."),
        (rng_values(beacon_id=-1), 0.01, r"Range\.beacon_id: expected ≥ 0, got -1"),
        (rng_values(beacon_id=2.0**32), 0.01, r"Range\.beacon_id: expected an integer in 0\.\."),
        (
            rng_values(beacon=(1.0, NAN, 2.0)),
            0.01,
            r"Range\.beacon_position: expected 3 finite values or none \(NaN\)",
        ),
        (
            rng_values(beacon=(1.0, math.inf, 2.0)),
            0.01,
            r"Range\.beacon_position: expected 3 finite values or none \(NaN\), got \(1\.0, inf",
        ),
    ],
)
def test_bad_ranges_are_rejected_with_their_reason(
    values: list[float], variance: float, match: str
) -> None:
    with pytest.raises(MessageError, match=match):
        sensor_message(MessageKind.RANGE, 5, values, [[variance]])
    # the same reason from the row validator, and row-prefixed from a batch
    verdict = validate_rows(MessageKind.RANGE, [5], [values], [[[variance]]], [1])
    assert not verdict.accepted[0]
    with pytest.raises(MessageError, match=match.replace(r"Range\.", r"Range\[0\]\.")):
        MessageBatch.build(MessageKind.RANGE, [5], [values], [[variance]])


def test_a_range_without_variance_or_beacon_is_valid() -> None:
    m = sensor_message(MessageKind.RANGE, 5, rng_values(), [[NAN]], source_id="uwb")
    assert m.range_m == 4.0 and m.beacon_id == 7 and m.beacon_world_m is None
    assert math.isnan(m.covariance[0, 0])
    with_beacon = sensor_message(MessageKind.RANGE, 5, rng_values(beacon=(1, 2, 3)), [[0.04]])
    assert with_beacon.beacon_world_m is not None
    assert with_beacon.beacon_world_m.tolist() == [1, 2, 3]
    with pytest.raises(MessageError, match="beacon_id exists only on Range, not on Pose2D"):
        _ = sensor_message(MessageKind.POSE2D, 0, [0, 0, 0], np.eye(3)).beacon_id


@pytest.mark.parametrize("beacon", [(NAN, NAN, NAN), (1.0, -2.0, 3.5)])
@pytest.mark.parametrize("variance", [0.01, NAN])
def test_range_round_trips_every_path(beacon: tuple[float, ...], variance: float) -> None:
    m = sensor_message(
        MessageKind.RANGE, 123, rng_values(beacon=beacon), [[variance]], frame_id="radio", seq=4
    )
    assert decode(MessageKind.RANGE, encode(m)).equals(m)
    pb = to_proto(m)
    assert pb.HasField("beacon_position") is (not math.isnan(beacon[0]))  # type: ignore[arg-type]
    assert from_proto(pb).equals(m)
    assert decode(MessageKind.RANGE, pb.SerializeToString()).equals(m)
    rows = decode_rows(MessageKind.RANGE, [encode(m)] * 10)
    assert rows.errors == [None] * 10
    np.testing.assert_array_equal(rows.values[3], m.values)
    batch = MessageBatch.from_messages([m, m.with_seq(5)])
    assert batch.message(1).equals(m.with_seq(5))


def test_a_range_batch_has_the_columns_fusion_reads() -> None:
    b = MessageBatch.build(
        MessageKind.RANGE,
        [30, 10, 20],
        [rng_values(3.0, 1), rng_values(1.0, 2), rng_values(2.0, 1)],
        np.array([[[0.1]], [[NAN]], [[0.3]]]),
    )
    assert b.stamps_ns.tolist() == [10, 20, 30]
    assert b.range_m.tolist() == [1.0, 2.0, 3.0]
    assert b.beacon_id.tolist() == [2, 1, 1] and b.beacon_id.dtype == np.int64
    assert math.isnan(b.variance_m2[0]) and b.variance_m2[1:].tolist() == [0.3, 0.1]
    assert np.isnan(b.beacon_world_m).all()
    with pytest.raises(MessageError, match="range_m exists only on Range batches"):
        _ = MessageBatch.build(MessageKind.POSE2D, [0], [[0, 0, 0]], np.eye(3)).range_m


def test_the_range_protobuf_message() -> None:
    cls = proto_class(MessageKind.RANGE)
    fields = cls.DESCRIPTOR.fields_by_name
    assert [f.name for f in cls.DESCRIPTOR.fields] == [
        "header",
        "beacon_id",
        "range_m",
        "beacon_position",
        "covariance",
        "mask",
    ]
    vector = fields["beacon_position"].message_type
    assert vector is not None and vector.full_name == "vind.v1.Vector3"


def test_verdict_per_row_with_reasons() -> None:
    values = np.array([[1.0, 2.0, 3.0], [NAN, 2.0, 3.0], [1.0, 2.0, 3.0], [0.0, math.inf, 0.0]])
    cov = np.broadcast_to(np.eye(3), (4, 3, 3)).copy()
    cov[2, 0, 1] = 0.5
    verdict = validate_rows(MessageKind.POSE2D, [1, 2, -3, 4], values, cov, [7, 6, 7, 7])
    assert verdict.accepted.tolist() == [True, True, False, False]
    assert verdict.reasons[:2] == [None, None]
    assert verdict.reasons[2] == "header.stamp_ns: expected a time ≥ 0 ns, got -3"
    assert verdict.reasons[3] == "y: expected a finite value (or NaN if masked out), got inf"
    with pytest.raises(MessageError, match=r"Pose2D\[2\]\.header\.stamp_ns"):
        verdict.raise_first(MessageKind.POSE2D)


def test_wrong_shapes_are_named() -> None:
    with pytest.raises(MessageError, match=r"Pose3D: expected rows of stamps \(N,\), values"):
        validate_rows(MessageKind.POSE3D, [0], [[0.0] * 6], [np.eye(6)], [0])


def test_new_message_and_shifted() -> None:
    m = sensor_message(MessageKind.TWIST2D, 100, [1, 2, 3], np.eye(3), source_id="odom")
    trusted = new_message(m.kind, 100, m.values, m.covariance, m.mask, "", "odom")
    assert trusted.equals(m)
    later = m.shifted(50)
    assert later.stamp_ns == 150 and later.values is m.values
    assert m.shifted(-200).stamp_ns == -100  # before the reference clock's epoch: allowed
    with pytest.raises(MessageError, match=r"Twist2D\.header\.stamp_ns: shifting 100 by"):
        m.shifted(2**63)


_entry = st.one_of(
    st.floats(-10, 10),
    st.sampled_from([NAN, math.inf, -math.inf, 0.0, 1.0, -1.0, 1e308]),
)


@pytest.mark.parametrize("kind", list(MessageKind))
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_the_verdict_and_its_explanation_agree(kind: MessageKind, data: st.DataObject) -> None:
    # random rows, most of them invalid: a row is accepted exactly when its reason is None, and
    # the per-message constructor says the same (with the same reason)
    r = _RULES[kind]
    spec = kind.spec
    n = data.draw(st.integers(1, 6))
    values = np.array(
        data.draw(
            st.lists(
                st.lists(_entry, min_size=spec.value_size, max_size=spec.value_size),
                min_size=n,
                max_size=n,
            )
        )
    )
    if kind is MessageKind.POSE3D and data.draw(st.booleans()):
        values[:, 3:] = [1.0, 0.0, 0.0, 0.0]
    a = np.array(data.draw(st.lists(_entry, min_size=spec.dim**2, max_size=spec.dim**2)))
    cov = np.broadcast_to(a.reshape(spec.dim, spec.dim), (n, spec.dim, spec.dim))
    if data.draw(st.booleans()):
        cov = np.broadcast_to(np.eye(spec.dim), (n, spec.dim, spec.dim))
    masks = np.array(
        data.draw(st.lists(st.integers(-1, spec.full_mask + 1), min_size=n, max_size=n))
    )
    stamps = np.array(data.draw(st.lists(st.integers(-2, 5), min_size=n, max_size=n)))
    verdict = validate_rows(kind, stamps, values, cov, masks)
    for i in range(n):
        why = _row_reason(
            r, int(stamps[i]), values[i].tolist(), cov[i].reshape(-1).tolist(), int(masks[i])
        )
        assert (why is None) == bool(verdict.accepted[i]), (why, values[i], masks[i])
        assert verdict.reasons[i] == why
        try:
            m = sensor_message(
                kind, int(stamps[i]), values[i], cov[i], mask=int(masks[i]), mask_nan=False
            )
        except MessageError as err:
            assert why is not None and str(err) == f"{kind.value}.{why}"
        else:
            assert why is None
            np.testing.assert_array_equal(m.values, verdict.values[i])


def test_time_bases_and_estimate_flags_equal_the_proto_enums() -> None:
    """The message types carry the proto enums' numbers themselves (to import without
    protobuf); they must stay those of header.proto and estimate.proto."""
    from vind.msg import ClockBase, EstimateFlag
    from vind.v1 import estimate_pb2, header_pb2

    assert (ClockBase.EPOCH, ClockBase.BOOT, ClockBase.SIM) == (
        header_pb2.CLOCK_BASE_EPOCH,
        header_pb2.CLOCK_BASE_BOOT,
        header_pb2.CLOCK_BASE_SIM,
    )
    for flag in EstimateFlag:
        assert flag.value == getattr(estimate_pb2, f"ESTIMATE_FLAG_{flag.name}"), flag
