"""Columnar batches of one sensor message kind: the form recordings, replay and calibration use.

A :class:`MessageBatch` holds N messages of one kind as arrays (stamps, values, covariances,
masks), validated in one vectorised pass. It converts to and from :class:`SensorMessage`
sequences; readers of recorded data produce batches, so that a 400 s bag is decoded in
milliseconds instead of one Python object per sample.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import MessageError
from vind.layouts import MESSAGE_LAYOUTS, MessageKind
from vind.msg.message import ClockBase, SensorMessage, new_message
from vind.msg.validation import _RULES, validate_rows

__all__ = ["MessageBatch", "merge_batches"]


@dataclass(frozen=True, eq=False)
class MessageBatch:
    """N messages of one kind, as arrays.

    Attributes:
        kind: message kind.
        stamps_ns: (N,) int64, non-decreasing.
        values: (N, value_size) float64 (Pose3D: position + quaternion w, x, y, z).
        covariance: (N, dim, dim) float64.
        mask: (N,) int64 bitfields.
        frame_id, source_id: shared by every message of the batch.
        seq: (N,) uint64 sequence numbers (default 0..N-1).
        clock: ``ClockBase`` of the stamps, shared by every message of the batch.
    """

    kind: MessageKind
    stamps_ns: NDArray[np.int64]
    values: NDArray[np.float64]
    covariance: NDArray[np.float64]
    mask: NDArray[np.int64]
    frame_id: str = ""
    source_id: str = ""
    seq: NDArray[np.uint64] | None = None
    clock: int = ClockBase.EPOCH

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])

    @staticmethod
    def build(
        kind: MessageKind,
        stamps_ns: ArrayLike,
        values: ArrayLike,
        covariance: ArrayLike,
        mask: ArrayLike | int | None = None,
        *,
        frame_id: str = "",
        source_id: str = "",
        sort: bool = True,
    ) -> MessageBatch:
        """Validated batch. ``covariance`` may be (dim, dim) (shared by every message).

        NaN values clear their component's mask bit (as :func:`sensor_message` does); a NaN
        quaternion clears the three orientation bits. The rows are then validated by
        :func:`~vind.msg.message.validate_rows` (quaternions within tolerance of unit norm are
        normalised). ``sort`` orders the batch by stamp (stable).

        Raises:
            MessageError: naming the row, the field and the value (``Pose2D[3].x: ...``).
        """
        spec = MESSAGE_LAYOUTS[kind]
        name = kind.value
        t = np.asarray(stamps_ns)
        if t.ndim != 1 or not np.issubdtype(t.dtype, np.integer):
            raise MessageError(
                f"{name}.stamps_ns: expected a 1-D array of integer nanoseconds, got shape "
                f"{t.shape} of {t.dtype}"
            )
        n = t.shape[0]
        v = np.array(values, dtype=np.float64).reshape(n, -1) if n else np.zeros((0, 0))
        if n and v.shape != (n, spec.value_size):
            raise MessageError(
                f"{name}.values: expected shape ({n}, {spec.value_size}), got {v.shape}"
            )
        v = v.reshape(n, spec.value_size)
        c = np.array(covariance, dtype=np.float64)
        if c.shape == (spec.dim, spec.dim):
            c = np.broadcast_to(c, (n, spec.dim, spec.dim)).copy()
        if c.shape != (n, spec.dim, spec.dim):
            raise MessageError(
                f"{name}.covariance: expected shape ({n}, {spec.dim}, {spec.dim}) or "
                f"({spec.dim}, {spec.dim}), got {c.shape}"
            )
        if mask is None:
            m = np.full(n, spec.full_mask, dtype=np.int64)
        else:
            m = np.broadcast_to(np.asarray(mask, dtype=np.int64), (n,)).copy()
        _mask_nan(kind, v, m)
        verdict = validate_rows(kind, t, v, c, m)
        verdict.raise_first(kind)
        v = verdict.values
        order = np.argsort(t, kind="stable") if sort and n > 1 else None
        if order is not None and not np.all(order[1:] > order[:-1]):
            t, v, c, m = t[order], v[order], c[order], m[order]
        return MessageBatch(
            kind, t.astype(np.int64), v, c, m, frame_id=frame_id, source_id=source_id
        )

    @staticmethod
    def from_messages(messages: Sequence[SensorMessage]) -> MessageBatch:
        """Batch of messages of one kind (frame and source taken from the first)."""
        if not messages:
            raise MessageError("cannot build a batch from no messages (its kind is unknown)")
        kind = messages[0].kind
        for i, msg in enumerate(messages):
            if msg.kind is not kind:
                raise MessageError(f"batch of {kind.value}: message {i} is a {msg.kind.value}")
        return MessageBatch(
            kind,
            np.array([msg.stamp_ns for msg in messages], dtype=np.int64),
            np.stack([msg.values for msg in messages]),
            np.stack([msg.covariance for msg in messages]),
            np.array([msg.mask for msg in messages], dtype=np.int64),
            messages[0].frame_id,
            messages[0].source_id,
            np.array([msg.seq for msg in messages], dtype=np.uint64),
            messages[0].clock,
        )

    def message(self, i: int) -> SensorMessage:
        """The i-th message as a :class:`SensorMessage` (already validated; its arrays are
        read-only views into the batch, so this costs no copy)."""
        if self.values.flags.writeable or self.covariance.flags.writeable:
            self.values.flags.writeable = False
            self.covariance.flags.writeable = False
        return new_message(
            self.kind,
            int(self.stamps_ns[i]),
            self.values[i],
            self.covariance[i],
            int(self.mask[i]),
            self.frame_id,
            self.source_id,
            int(self.seq[i]) if self.seq is not None else i,
            self.clock,
        )

    def __iter__(self) -> Iterator[SensorMessage]:
        for i in range(len(self)):
            yield self.message(i)

    # -- a Range batch as the columns fusion reads (``vind.node.fusion.RangeColumns``) ---------

    @property
    def range_m(self) -> NDArray[np.float64]:
        """Range: (N,) measured ranges [m]."""
        self._require(MessageKind.RANGE, "range_m")
        return self.values[:, 0]

    @property
    def variance_m2(self) -> NDArray[np.float64]:
        """Range: (N,) range variances [m²] (NaN: not given)."""
        self._require(MessageKind.RANGE, "variance_m2")
        return self.covariance[:, 0, 0]

    @property
    def beacon_id(self) -> NDArray[np.int64]:
        """Range: (N,) ids of the beacons."""
        self._require(MessageKind.RANGE, "beacon_id")
        return self.values[:, 1].astype(np.int64)

    @property
    def beacon_world_m(self) -> NDArray[np.float64]:
        """Range: (N, 3) beacon positions in the world frame [m] (NaN rows: not given)."""
        self._require(MessageKind.RANGE, "beacon_world_m")
        return self.values[:, 2:5]

    def _require(self, kind: MessageKind, what: str) -> None:
        if self.kind is not kind:
            raise MessageError(f"{what} exists only on {kind.value} batches, not {self.kind.value}")

    def slice(self, start: int, stop: int) -> MessageBatch:
        return MessageBatch(
            self.kind,
            self.stamps_ns[start:stop],
            self.values[start:stop],
            self.covariance[start:stop],
            self.mask[start:stop],
            self.frame_id,
            self.source_id,
            None if self.seq is None else self.seq[start:stop],
            self.clock,
        )

    def shifted(self, offset_ns: int) -> MessageBatch:
        """Copy with every stamp shifted by ``offset_ns`` (a sensor's time offset)."""
        return MessageBatch(
            self.kind,
            self.stamps_ns + np.int64(offset_ns),
            self.values,
            self.covariance,
            self.mask,
            self.frame_id,
            self.source_id,
            self.seq,
            self.clock,
        )


def _mask_nan(kind: MessageKind, v: NDArray[np.float64], m: NDArray[np.int64]) -> None:
    """Clear the mask bit of every component some of whose values are NaN (in rows whose mask
    is a valid bitfield: the validator names the others as they came)."""
    nan = np.isnan(v)
    if not nan.any():
        return
    bits = _RULES[kind].value_bits
    valid = (m >= 0) & (m <= MESSAGE_LAYOUTS[kind].full_mask)
    for j, b in enumerate(bits):
        if b:
            m[nan[:, j] & valid] &= ~b


def merge_order(
    stamps: Sequence[NDArray[np.int64]],
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The time order of several stamp arrays: (which array, row in it), sorted by stamp; equal
    stamps keep the order of ``stamps`` (stable), so the order is the same on every run."""
    if not stamps:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    t = np.concatenate(stamps)
    which = np.concatenate([np.full(len(s), k, dtype=np.int64) for k, s in enumerate(stamps)])
    rows = np.concatenate([np.arange(len(s), dtype=np.int64) for s in stamps])
    order = np.lexsort((which, t))
    return which[order], rows[order]


def merge_batches(batches: Sequence[tuple[str, MessageBatch]]) -> Iterator[tuple[str, int]]:
    """Merge named batches by stamp: yields (name, row index) in time order (stable: equal
    stamps keep the order of ``batches``)."""
    which, rows = merge_order([b.stamps_ns for _, b in batches])
    names = [n for n, _ in batches]
    for k, r in zip(which.tolist(), rows.tolist(), strict=True):
        yield names[k], r
