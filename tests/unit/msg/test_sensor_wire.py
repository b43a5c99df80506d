"""The direct wire paths of sensor messages: ``encode`` writes what protobuf would, ``decode``'s
fast path accepts and rejects exactly what the general path (protobuf parse + ``from_proto``)
does, with the same errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from google.protobuf.message import DecodeError
from hypothesis import given, settings
from hypothesis import strategies as st

from vind.errors import MessageError
from vind.msg import (
    KIND_SPECS,
    ClockBase,
    MessageKind,
    SensorEncoder,
    SensorMessage,
    decode,
    decode_rows,
    encode,
    from_proto,
    proto_class,
    sensor_message,
    to_proto,
)
from vind.msg import wire as sensor_mod
from vind.v1 import sensor_pb2

# the same messages as test_sensor.py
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


def general_decode(kind: MessageKind, payload: bytes) -> SensorMessage:
    """The general path: protobuf parses every field, ``from_proto`` validates."""
    pb = proto_class(kind)()
    try:
        pb.ParseFromString(payload)
    except DecodeError as err:
        raise MessageError(f"{kind.value}: cannot parse {len(payload)} bytes: {err}") from err
    return from_proto(pb)


def outcome(fn: object, kind: MessageKind, payload: bytes) -> tuple[str, object]:
    assert callable(fn)
    try:
        return "ok", fn(kind, payload)
    except MessageError as err:
        return "error", str(err)


def assert_same(kind: MessageKind, payload: bytes) -> None:
    fast, general = outcome(decode, kind, payload), outcome(general_decode, kind, payload)
    assert fast[0] == general[0], (fast, general)
    if fast[0] == "ok":
        a, b = fast[1], general[1]
        assert isinstance(a, SensorMessage) and isinstance(b, SensorMessage)
        assert a.equals(b)
        assert a.values.dtype == b.values.dtype == np.float64
        assert a.covariance.shape == b.covariance.shape
    else:
        assert fast[1] == general[1]


def pose3d(**kw: object) -> SensorMessage:
    return sensor_message(
        MessageKind.POSE3D,
        5,
        [1.0, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0],
        np.eye(6) * 0.1,
        frame_id="map",
        source_id="s",
        **kw,  # type: ignore[arg-type]
    )


@pytest.mark.parametrize("kind", list(MessageKind))
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_encode_writes_the_bytes_protobuf_writes(kind: MessageKind, data: st.DataObject) -> None:
    m = data.draw(messages(kind))
    assert encode(m) == to_proto(m).SerializeToString()
    seq = data.draw(st.integers(0, 2**64 - 1))
    pb = to_proto(m)
    pb.header.seq = seq
    assert encode(m, seq) == pb.SerializeToString()


@pytest.mark.parametrize("kind", list(MessageKind))
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_fast_decode_equals_the_general_path(kind: MessageKind, data: st.DataObject) -> None:
    m = data.draw(messages(kind))
    payload = encode(m)
    fast = sensor_mod._decode_fast(sensor_mod._WIRE[kind], payload)
    assert fast is not None  # what encode writes takes the fast path
    assert fast.equals(general_decode(kind, payload))
    assert fast.equals(m)


@pytest.mark.parametrize("kind", list(MessageKind))
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_corrupted_payloads_get_the_same_outcome(kind: MessageKind, data: st.DataObject) -> None:
    payload = bytearray(encode(data.draw(messages(kind))))
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(payload) - 1))
        payload[i] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, 3))
    assert_same(kind, bytes(payload[: len(payload) - cut]))


def _covariance_with(kind: MessageKind, i: int, value: float) -> bytes:
    spec = KIND_SPECS[kind]
    values = [0.0] * spec.value_size
    if kind is MessageKind.POSE3D:
        values[3] = 1.0
    m = sensor_message(kind, 1, values, np.eye(spec.dim))
    pb = to_proto(m)
    pb.covariance[i] = value
    return pb.SerializeToString()


@pytest.mark.parametrize("kind", [k for k in MessageKind if k.spec.dim > 1])
@pytest.mark.parametrize(
    ("index", "value", "match"),
    [
        (0, math.nan, r"covariance\[0\] \(row 0, col 0\): expected a finite value"),
        (1, math.inf, r"covariance\[1\] \(row 0, col 1\): expected a finite value"),
        (0, -1.0, r"covariance\[0\] \(variance of component 0\): expected ≥ 0"),
        (1, 0.5, r"expected a symmetric matrix, got \[0,1\] = 0.5 but \[1,0\] = 0.0"),
        (1, 1e308, r"expected a symmetric matrix"),
    ],
)
def test_bad_covariance_is_rejected_with_the_general_paths_error(
    kind: MessageKind, index: int, value: float, match: str
) -> None:
    payload = _covariance_with(kind, index, value)
    assert sensor_mod._split(sensor_mod._WIRE[kind], payload)[0] >= 0  # the fast path's layout
    with pytest.raises(MessageError, match=match):
        decode(kind, payload)
    assert_same(kind, payload)


def test_overflowing_sum_of_a_valid_covariance_is_accepted() -> None:
    # the fast check (a finite sum) fails, the detailed checks find nothing wrong
    cov = np.eye(6) * 1.5e308
    m = sensor_message(MessageKind.POSE3D, 1, [0, 0, 0, 1, 0, 0, 0], cov)
    assert decode(MessageKind.POSE3D, encode(m)).equals(m)


def test_symmetric_within_tolerance_is_accepted_by_both_paths() -> None:
    pb = to_proto(pose3d())
    pb.covariance[1] = 1e-12
    payload = pb.SerializeToString()
    assert decode(MessageKind.POSE3D, payload).covariance[0, 1] == 1e-12
    assert_same(MessageKind.POSE3D, payload)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda pb: setattr(pb, "mask", 64), r"Pose3D.mask: expected a bitfield of 6"),
        (lambda pb: setattr(pb, "mask", 300), r"Pose3D.mask: expected a bitfield of 6"),
        (lambda pb: setattr(pb.header, "stamp_ns", -1), r"stamp_ns: expected a time ≥ 0 ns"),
        (lambda pb: setattr(pb.position, "x", math.nan), r"position.x: expected a finite value"),
        (lambda pb: setattr(pb.orientation, "w", 2.0), r"orientation: expected a unit quat"),
        (lambda pb: pb.covariance.append(1.0), r"covariance: expected 36 values"),
        (lambda pb: pb.ClearField("covariance"), r"covariance: expected 36 values"),
    ],
)
def test_bad_fields_are_rejected_with_the_general_paths_error(edit: object, match: str) -> None:
    pb = to_proto(pose3d())
    assert callable(edit)
    edit(pb)
    payload = pb.SerializeToString()
    with pytest.raises(MessageError, match=match):
        decode(MessageKind.POSE3D, payload)
    assert_same(MessageKind.POSE3D, payload)


def test_other_layouts_take_the_general_path() -> None:
    m = pose3d(mask=0b000111)
    payload = encode(m)
    wire = sensor_mod._WIRE[MessageKind.POSE3D]
    at, mask = sensor_mod._split(wire, payload)
    assert mask == 0b000111
    head, cov_field, mask_field = payload[:at], payload[at:-2], payload[-2:]
    unpacked = b"".join(b"\x21" + v.tobytes() for v in m.covariance.reshape(-1))
    reordered = [
        mask_field + head + cov_field,  # mask first
        cov_field + head + mask_field,  # covariance first
        head + cov_field + cov_field + mask_field,  # covariance twice: 72 values
        head + unpacked + mask_field,  # unpacked covariance
        head + cov_field[:3] + bytes(288) + mask_field + b"\x28\x3f",  # two masks
        head + cov_field + b"\x28\x07",  # mask 7 instead of 63 (any bitfield < 64 is valid)
        head[:-1] + cov_field + mask_field,  # truncated head
    ]
    for payload in reordered:
        assert_same(MessageKind.POSE3D, payload)
    assert decode(MessageKind.POSE3D, mask_field + head + cov_field).equals(m)
    assert sensor_mod._decode_fast(wire, mask_field + head + cov_field) is None
    assert sensor_mod._decode_fast(wire, cov_field + head + mask_field) is None
    with pytest.raises(MessageError, match="covariance: expected 36 values"):
        decode(MessageKind.POSE3D, head + cov_field + cov_field)


def test_decode_accepts_other_buffers() -> None:
    m = pose3d()
    payload = encode(m)
    assert decode(MessageKind.POSE3D, bytearray(payload)).equals(m)  # type: ignore[arg-type]
    assert decode(MessageKind.POSE3D, memoryview(payload)).equals(m)  # type: ignore[arg-type]


def test_decoded_arrays_are_read_only_for_good() -> None:
    m = decode(MessageKind.POSE3D, encode(pose3d()))
    for a in (m.values, m.covariance):
        assert not a.flags.writeable
        with pytest.raises(ValueError):
            a.flags.writeable = True
    assert m.covariance.shape == (6, 6)
    assert m.values.shape == (7,)


def test_encode_of_a_non_float64_covariance_falls_back_to_protobuf() -> None:
    base = pose3d(mask=0b111)
    m = SensorMessage(
        base.kind,
        base.stamp_ns,
        base.values,
        base.covariance.astype(np.float32),
        base.mask,
        base.frame_id,
        base.source_id,
    )
    assert encode(m) == to_proto(m).SerializeToString()
    got = decode(MessageKind.POSE3D, encode(m))
    assert np.array_equal(got.covariance, m.covariance.astype(np.float64))
    assert got.covariance.dtype == np.float64


@pytest.mark.parametrize("kind", list(MessageKind))
@settings(max_examples=25, deadline=None)
@given(data=st.data())
def test_encoder_writes_what_encode_writes(kind: MessageKind, data: st.DataObject) -> None:
    encoder = SensorEncoder(kind)
    for seq in range(data.draw(st.integers(1, 5))):  # one template, changing fields and ids
        m = data.draw(messages(kind))
        assert encoder.encode(m, seq) == encode(m, seq)
        assert decode(kind, encoder.encode(m, seq)).equals(m.with_seq(seq))


def test_encoder_rejects_another_kind_and_falls_back_for_odd_arrays() -> None:
    encoder = SensorEncoder(MessageKind.POSE3D)
    m2 = sensor_message(MessageKind.POSE2D, 1, [0, 0, 0], np.eye(3))
    with pytest.raises(MessageError, match="encoder of Pose3D got a Pose2D"):
        encoder.encode(m2, 0)
    base = pose3d()
    odd = SensorMessage(base.kind, 1, base.values, base.covariance.astype(np.float32), 63)
    assert encoder.encode(odd, 4) == encode(odd, 4)
    zeros = SensorMessage(base.kind, 0, np.zeros(7), np.zeros((6, 6)), 0b000111)
    assert encoder.encode(zeros, 0) == to_proto(zeros).SerializeToString()


def test_a_repeated_covariance_is_checked_once_and_shared() -> None:
    a, b = pose3d(), pose3d(seq=1)
    da = decode(MessageKind.POSE3D, encode(a))
    db = decode(MessageKind.POSE3D, encode(b))
    assert db.covariance is da.covariance  # the same bytes: the array checked for da
    assert db.equals(b)
    other = sensor_message(MessageKind.POSE3D, 1, a.values, np.eye(6) * 0.2)
    assert decode(MessageKind.POSE3D, encode(other)).covariance[0, 0] == 0.2
    # the cached covariance does not let bad values through
    pb = to_proto(other)
    assert isinstance(pb, sensor_pb2.Pose3D)
    pb.position.y = math.inf
    with pytest.raises(MessageError, match=r"position.y: expected a finite value"):
        decode(MessageKind.POSE3D, pb.SerializeToString())
    assert_same(MessageKind.POSE3D, pb.SerializeToString())
    # nor is a bad covariance remembered
    bad = _covariance_with(MessageKind.POSE3D, 1, 0.5)
    for _ in range(2):
        with pytest.raises(MessageError, match="symmetric"):
            decode(MessageKind.POSE3D, bad)


# --- decode_rows: many payloads at once, row for row what decode gives -------------------------


def assert_rows_equal_decode(kind: MessageKind, payloads: list[bytes]) -> None:
    rows = decode_rows(kind, payloads)
    spec = KIND_SPECS[kind]
    assert rows.values.shape == (len(payloads), spec.value_size)
    assert rows.covariance.shape == (len(payloads), spec.dim, spec.dim)
    assert not rows.values.flags.writeable and not rows.covariance.flags.writeable
    for i, p in enumerate(payloads):
        kind_of, one = outcome(decode, kind, p)
        if kind_of == "error":
            assert str(rows.errors[i]) == one
            continue
        assert rows.errors[i] is None
        assert isinstance(one, SensorMessage)
        got = SensorMessage(
            kind,
            rows.stamps_ns[i],
            rows.values[i],
            rows.covariance[i],
            rows.masks[i],
            rows.frame_ids[i],
            rows.source_ids[i],
            rows.seqs[i],
            rows.clocks[i],
        )
        assert got.equals(one)
        # bit for bit, NaN included
        assert rows.values[i].tobytes() == one.values.tobytes()
        assert rows.covariance[i].tobytes() == one.covariance.tobytes()


@pytest.mark.parametrize("kind", list(MessageKind))
@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_decode_rows_equals_decode_row_for_row(kind: MessageKind, data: st.DataObject) -> None:
    payloads = []
    for _ in range(data.draw(st.integers(0, 6))):
        payload = bytearray(encode(data.draw(messages(kind))))
        if data.draw(st.booleans()):  # corrupted: any outcome, the same as decode's
            for _ in range(data.draw(st.integers(1, 3))):
                payload[data.draw(st.integers(0, len(payload) - 1))] = data.draw(
                    st.integers(0, 255)
                )
        payloads.append(bytes(payload))
    assert_rows_equal_decode(kind, payloads)  # few: one by one
    assert_rows_equal_decode(kind, payloads * 8)  # the vectorised pass (≥ 8 payloads)


def test_decode_rows_takes_each_odd_message_through_decode() -> None:
    kind = MessageKind.POSE3D
    good = pose3d()
    odd_quaternion = to_proto(good)
    assert isinstance(odd_quaternion, sensor_pb2.Pose3D)
    odd_quaternion.orientation.w = 1.0004  # within tolerance: normalised, as decode does
    nan_masked = to_proto(good)
    assert isinstance(nan_masked, sensor_pb2.Pose3D)
    nan_masked.position.x = math.nan
    nan_masked.mask = 0b111110
    payloads = [
        encode(good),
        odd_quaternion.SerializeToString(),
        nan_masked.SerializeToString(),
        _covariance_with(kind, 1, 0.5),  # asymmetric: rejected
        _covariance_with(kind, 1, 1e308),  # overflows the sum: the detailed check decides
        b"\xff\xff",  # not protobuf
        encode(good, 7),
        encode(sensor_message(kind, 6, [1e200, 0, 0, 1, 0, 0, 0], np.eye(6))),  # large values
    ]
    assert len(payloads) >= sensor_mod._VECTOR_MIN  # the vectorised pass
    assert_rows_equal_decode(kind, payloads)
    rows = decode_rows(kind, payloads)
    assert [e is None for e in rows.errors] == [True, True, True, False, False, False, True, True]
    assert rows.values[1, 3] != 1.0004  # normalised
    assert rows.seqs[6] == 7
