"""The fast wire codec of sensor messages: the bytes a publisher sends and a subscriber reads.

:func:`encode` and :func:`decode` give the same bytes and the same messages as protobuf's own
serialisation and :func:`~vind.msg.from_proto`, with the covariance written from and read into
numpy directly; :func:`decode_rows` decodes many payloads of one kind and validates them in one
vectorised pass (:func:`~vind.msg.message.validate_rows`).
"""

from __future__ import annotations

import struct
import sys
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
from google.protobuf.message import DecodeError
from numpy.typing import NDArray

from vind.errors import MessageError
from vind.layouts import MESSAGE_LAYOUTS, MessageKind
from vind.msg.message import SensorMessage, _readonly, new_message
from vind.msg.proto import (
    _PROTO_CLASSES,
    _SET_VALUES,
    _VALUES_OF,
    SensorProto,
    from_proto,
    head,
)
from vind.msg.validation import checked_values, validate_rows

__all__ = [
    "DecodedRows",
    "SensorEncoder",
    "decode",
    "decode_rows",
    "encode",
    "sensor_decoder",
]

# --- the wire: the covariance and mask fields written and read directly -----------------------
#
# The serialized form of a sensor message ends with its covariance, a packed repeated double
# (field tag, byte length, the dim² values as little-endian IEEE doubles: exactly the bytes of
# a float64 array), then the optional mask (field tag, one varint byte for any valid mask).
# Protobuf serializes fields in field-number order, and the concatenation of serialized fields
# is the serialized message, so ``encode`` serializes the rest with protobuf and appends these
# fields itself (byte for byte what protobuf would write), and ``decode`` parses the part before
# them with protobuf and reads the covariance as a numpy view of the payload's bytes. Anything
# that does not have this exact layout takes the general path (protobuf for every field).


class _Wire(NamedTuple):
    kind: MessageKind
    name: str
    cls: type[SensorProto]
    dim: int
    size: int  # dim²
    full_mask: int
    cov_prefix: bytes  # tag and length of the packed covariance
    mask_tag: int
    values_of: Callable[[SensorProto], Sequence[float]]  # _values_of for this kind
    values_array: Callable[[Sequence[float]], NDArray[np.float64]]  # read-only float64 array


def _array_maker(n: int) -> Callable[[Sequence[float]], NDArray[np.float64]]:
    # packing the doubles and viewing the bytes is one C call where np.array then clearing the
    # writeable flag are two, and the view of immutable bytes is read-only for good
    pack = struct.Struct(f"<{n}d").pack
    frombuffer = np.frombuffer

    def values_array(values: Sequence[float]) -> NDArray[np.float64]:
        return frombuffer(pack(*values), _F8)

    return values_array


def _varint(n: int) -> bytes:
    out = bytearray()
    while n >= 0x80:
        out.append(n & 0x7F | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


def _wire(kind: MessageKind) -> _Wire:
    cls = _PROTO_CLASSES[kind]
    spec = MESSAGE_LAYOUTS[kind]
    fields = cls.DESCRIPTOR.fields_by_name
    cov_tag = fields["covariance"].number << 3 | 2  # length-delimited (packed)
    mask_tag = fields["mask"].number << 3  # varint
    # the layout encode writes: covariance and mask are the message's last two fields
    assert fields["mask"].number == fields["covariance"].number + 1 == len(fields), kind
    size = spec.dim * spec.dim
    prefix = _varint(cov_tag) + _varint(8 * size)
    return _Wire(
        kind,
        kind.value,
        cls,
        spec.dim,
        size,
        spec.full_mask,
        prefix,
        mask_tag,
        _VALUES_OF[kind],
        _array_maker(spec.value_size),
    )


_F8 = np.dtype("<f8")
_WIRE: dict[MessageKind, _Wire] = {kind: _wire(kind) for kind in MessageKind}
_LITTLE_ENDIAN = sys.byteorder == "little"  # a float64 array's bytes are the wire's doubles


def encode(m: SensorMessage, seq: int | None = None) -> bytes:
    """Wire bytes of a sensor message (with ``header.seq`` = ``seq`` if given, else ``m.seq``).

    The same bytes as ``to_proto(m).SerializeToString()``, without the covariance's round trip
    through a list and protobuf's container: it is written from the array's bytes.
    """
    w = _WIRE[m.kind]
    pb = head(m, m.seq if seq is None else seq)
    cov = m.covariance
    mask = m.mask
    if cov.dtype is _F8 and cov.size == w.size and _LITTLE_ENDIAN and 0 <= mask < 0x80:
        out = pb.SerializeToString() + w.cov_prefix + cov.tobytes()
        if mask != w.full_mask:
            out += bytes((w.mask_tag, mask))
        return out
    pb.covariance.extend(cov.reshape(-1).tolist())  # not float64, or an odd mask
    if mask != w.full_mask:
        pb.mask = mask
    return pb.SerializeToString()


class SensorEncoder:
    """Encodes messages of one kind as :func:`encode` does (the same bytes), for a publisher.

    It keeps one protobuf message and sets only the fields that change (stamp, seq, clock,
    values) on it, instead of building a new one per message. The frame
    and source ids are set when they change (the message is then built anew, so protobuf's
    arena does not grow with every new string).
    """

    __slots__ = ("_frame_id", "_header", "_set_values", "_source_id", "_template", "_w", "kind")

    def __init__(self, kind: MessageKind) -> None:
        self.kind = kind
        self._w = _WIRE[kind]
        self._new_template("", "")

    def _new_template(self, frame_id: str, source_id: str) -> None:
        pb = self._w.cls()
        h = pb.header
        h.frame_id = frame_id
        h.source_id = source_id
        self._template, self._header = pb, h
        self._frame_id, self._source_id = frame_id, source_id
        set_values = _SET_VALUES[self.kind]
        self._set_values: Callable[[list[float]], None] = lambda v: set_values(pb, v)

    def encode(self, m: SensorMessage, seq: int) -> bytes:
        """Wire bytes of ``m`` with ``header.seq`` = ``seq``.

        Raises:
            MessageError: ``m`` is not of this encoder's kind.
        """
        if m.kind is not self.kind:
            raise MessageError(f"encoder of {self.kind.value} got a {m.kind.value}")
        w = self._w
        cov = m.covariance
        mask = m.mask
        if not (cov.dtype is _F8 and cov.size == w.size and _LITTLE_ENDIAN and 0 <= mask < 0x80):
            return encode(m, seq)  # not float64, or an odd mask: the general path
        if m.frame_id != self._frame_id or m.source_id != self._source_id:
            self._new_template(m.frame_id, m.source_id)
        h = self._header
        h.stamp_ns = m.stamp_ns
        h.seq = seq
        h.clock = m.clock  # type: ignore[assignment]
        self._set_values(m.values.tolist())
        out = self._template.SerializeToString() + w.cov_prefix + cov.tobytes()
        if mask != w.full_mask:
            out += bytes((w.mask_tag, mask))
        return out


def _split(w: _Wire, payload: bytes) -> tuple[int, int]:
    """Where the payload's trailing covariance field starts and the mask after it (-1: none),
    if the payload ends with them as ``encode`` writes them; (-1, -1) otherwise."""
    prefix = w.cov_prefix
    n = len(payload) - len(prefix) - 8 * w.size
    if (
        n >= 2
        and payload[-2] == w.mask_tag
        and payload[-1] < 0x80
        and payload.startswith(prefix, n - 2)
    ):
        return n - 2, payload[-1]
    if n >= 0 and payload.startswith(prefix, n):
        return n, -1
    return -1, -1


# per kind: the covariance bytes of the last message decoded by the fast path whose covariance
# passed the checks, and its array (the checks depend on the covariance alone)
_LAST_COVARIANCE: dict[MessageKind, tuple[bytes, NDArray[np.float64], list[float]]] = {
    kind: (b"\xff" * (8 * w.size + 3), np.zeros((w.dim, w.dim)), [0.0] * w.size)
    for kind, w in _WIRE.items()
}


def _decode_fast(w: _Wire, payload: bytes) -> SensorMessage | None:
    """:func:`decode` for payloads laid out as ``encode`` writes them; None for any other
    layout (the general path then decides).

    The part before the covariance is parsed by protobuf. Since it parses on its own into whole
    fields without covariance or mask, parsing the full payload gives the same fields plus the
    covariance and mask read here: the result is the general path's, checked by the same
    functions in the same order (so a bad message gets the same error).
    """
    at, mask = _split(w, payload)
    if at < 0:
        return None
    pb = w.cls()
    try:
        pb.ParseFromString(payload[:at])
    except DecodeError:
        return None
    if pb.covariance or pb.HasField("mask"):
        return None  # covariance values or a mask before the end: not our layout
    kind, dim = w.kind, w.dim
    if mask < 0:
        mask = w.full_mask
    h = pb.header
    stamp_ns = h.stamp_ns
    start = at + len(w.cov_prefix)
    cached = _LAST_COVARIANCE[kind]  # one read: (bytes, array) stay a consistent pair
    if payload.startswith(cached[0], start):
        # the same covariance bytes as the last valid message of this kind (a sensor with a
        # fixed covariance): the same read-only array, already checked
        cov = cached[1]
        values = checked_values(
            kind,
            stamp_ns,
            w.values_of(pb),
            cached[2],
            mask,
            True,  # covariance checked
        )
    else:
        flat = np.frombuffer(payload, _F8, w.size, start)  # a read-only view of the payload
        entries = flat.tolist()
        values = checked_values(kind, stamp_ns, w.values_of(pb), entries, mask)
        cov = flat.reshape(dim, dim)
        _LAST_COVARIANCE[kind] = (payload[start : start + 8 * w.size], cov, entries)
    return new_message(
        kind,
        stamp_ns,
        w.values_array(values),
        cov,
        mask,
        h.frame_id,
        h.source_id,
        h.seq,
        h.clock,
    )


def _decode_general(kind: MessageKind, payload: bytes) -> SensorMessage:
    pb = _PROTO_CLASSES[kind]()
    try:
        pb.ParseFromString(payload)
    except DecodeError as err:
        raise MessageError(f"{kind.value}: cannot parse {len(payload)} bytes: {err}") from err
    return from_proto(pb)


def decode(kind: MessageKind, payload: bytes) -> SensorMessage:
    """Parse and validate wire bytes of a known kind; raises MessageError (never DecodeError)."""
    if type(payload) is bytes and _LITTLE_ENDIAN:
        m = _decode_fast(_WIRE[kind], payload)
        if m is not None:
            return m
    return _decode_general(kind, payload)


def sensor_decoder(kind: MessageKind) -> Callable[[bytes], SensorMessage]:
    """``decode`` bound to one kind (what a subscriber calls per message)."""
    w = _WIRE[kind]
    fast = _decode_fast if _LITTLE_ENDIAN else None

    def decode_kind(payload: bytes) -> SensorMessage:
        if fast is not None and type(payload) is bytes:
            m = fast(w, payload)
            if m is not None:
                return m
        return _decode_general(kind, payload)

    return decode_kind


# --- many payloads at once --------------------------------------------------------------------


class DecodedRows(NamedTuple):
    """N payloads of one kind decoded by :func:`decode_rows`, as columns.

    Row i is what :func:`decode` gives for payload i (the same values, covariance, mask...), or
    ``errors[i]`` is the ``MessageError`` it raises (the row's other entries are then zeros).

    Attributes:
        stamps_ns, seqs, masks, clocks: per row.
        values: (N, value_size) float64.
        covariance: (N, dim, dim) float64, read-only.
        frame_ids, source_ids: per row.
        errors: per row, None or the error.
    """

    stamps_ns: list[int]
    seqs: list[int]
    masks: list[int]
    clocks: list[int]
    values: NDArray[np.float64]
    covariance: NDArray[np.float64]
    frame_ids: list[str]
    source_ids: list[str]
    errors: list[MessageError | None]


# fewer payloads than this are decoded one by one: the vectorised pass costs a dozen numpy
# calls whatever N is, more than it saves on a few messages
_VECTOR_MIN = 8


def _rows_one_by_one(kind: MessageKind, payloads: Sequence[bytes]) -> DecodedRows:
    w = _WIRE[kind]
    n = len(payloads)
    stamps, seqs, masks, clocks = [0] * n, [0] * n, [0] * n, [0] * n
    frame_ids, source_ids = [""] * n, [""] * n
    errors: list[MessageError | None] = [None] * n
    zero_values = np.zeros(MESSAGE_LAYOUTS[kind].value_size)
    zero_cov = np.zeros((w.dim, w.dim))
    values, covs = [zero_values] * n, [zero_cov] * n
    for i, p in enumerate(payloads):
        try:
            m = decode(kind, p)
        except MessageError as err:
            errors[i] = err
            continue
        stamps[i], seqs[i], masks[i], clocks[i] = m.stamp_ns, m.seq, m.mask, m.clock
        frame_ids[i], source_ids[i] = m.frame_id, m.source_id
        values[i], covs[i] = m.values, m.covariance
    if n == 1:  # views, no copy
        v, c = values[0][None], covs[0][None]
        v.flags.writeable = c.flags.writeable = False
    elif n == 0:
        v, c = _readonly(np.zeros((0, zero_values.size))), _readonly(zero_cov[None][:0])
    else:
        v, c = _readonly(np.stack(values)), _readonly(np.stack(covs))
    return DecodedRows(stamps, seqs, masks, clocks, v, c, frame_ids, source_ids, errors)


def decode_rows(kind: MessageKind, payloads: Sequence[bytes]) -> DecodedRows:
    """:func:`decode` of many payloads of one kind, validated in one vectorised pass.

    Each payload laid out as :func:`encode` writes it has the part before its covariance parsed
    by protobuf; the rows of all of them are then validated together by
    :func:`~vind.msg.message.validate_rows`, the validator the per-message path asks too, so a
    row (or its error) is the per-message path's. A payload with another layout, a negative
    stamp or an odd mask is decoded alone by :func:`decode`.
    """
    n = len(payloads)
    if n < _VECTOR_MIN:
        return _rows_one_by_one(kind, payloads)
    w = _WIRE[kind]
    vsize = MESSAGE_LAYOUTS[kind].value_size
    cls, values_of, split = w.cls, w.values_of, _split
    full_mask, cov_at, nbytes = w.full_mask, len(w.cov_prefix), 8 * w.size
    stamps, seqs, masks, clocks = [0] * n, [0] * n, [0] * n, [0] * n
    frame_ids, source_ids = [""] * n, [""] * n
    errors: list[MessageError | None] = [None] * n
    flat: list[float] = []
    covs: list[bytes] = []
    slow: list[int] = []
    zero_values = (0.0,) * vsize
    zero_cov = bytes(nbytes)
    fast = _LITTLE_ENDIAN
    for i, p in enumerate(payloads):
        at, mask = split(w, p) if fast and type(p) is bytes else (-1, -1)
        if at >= 0:
            pb = cls()
            try:
                pb.ParseFromString(p[:at])
            except DecodeError:
                at = -1
            else:
                h = pb.header
                stamp = h.stamp_ns
                if pb.covariance or pb.HasField("mask") or mask > full_mask or stamp < 0:
                    at = -1
        if at < 0:
            slow.append(i)
            flat.extend(zero_values)
            covs.append(zero_cov)
            continue
        stamps[i] = stamp
        seqs[i] = h.seq
        clocks[i] = h.clock
        frame_ids[i] = h.frame_id
        source_ids[i] = h.source_id
        masks[i] = full_mask if mask < 0 else mask
        flat.extend(values_of(pb))
        start = at + cov_at
        covs.append(p[start : start + nbytes])
    values = np.array(flat, dtype=np.float64).reshape(n, vsize)
    cov = np.frombuffer(b"".join(covs), _F8).reshape(n, w.size)
    if n:
        verdict = validate_rows(kind, stamps, values, cov, masks)
        values = verdict.values
        ok = verdict.accepted
        ok[slow] = True  # decoded alone below
        if not ok.all():
            cov = cov.copy()
            for i in np.flatnonzero(~ok).tolist():
                errors[i] = verdict.error(kind, i, row_prefix=False)
                values[i] = 0.0
                cov[i] = 0.0
            cov.flags.writeable = False
        if slow:
            if not cov.flags.writeable:
                cov = cov.copy()
            for i in slow:
                try:
                    m = decode(kind, payloads[i])
                except MessageError as err:
                    errors[i] = err
                    values[i] = 0.0
                    cov[i] = 0.0
                    continue
                stamps[i], seqs[i], masks[i], clocks[i] = m.stamp_ns, m.seq, m.mask, m.clock
                frame_ids[i], source_ids[i] = m.frame_id, m.source_id
                values[i] = m.values
                cov[i] = m.covariance.reshape(-1)
            cov.flags.writeable = False
    values.flags.writeable = False
    return DecodedRows(
        stamps,
        seqs,
        masks,
        clocks,
        values,
        cov.reshape(n, w.dim, w.dim),
        frame_ids,
        source_ids,
        errors,
    )
