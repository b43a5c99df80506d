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
from vind.msg.kinds import KIND_SPECS, MessageKind
from vind.msg.sensor import (
    QUATERNION_NORM_TOLERANCE,
    SYMMETRY_TOLERANCE,
    ClockBase,
    SensorMessage,
)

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
        quaternion clears the three orientation bits. Quaternions within tolerance of unit norm
        are normalised. ``sort`` orders the batch by stamp (stable).

        Raises:
            MessageError: naming the field, the row and the value.
        """
        spec = KIND_SPECS[kind]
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
        bad = np.flatnonzero((m < 0) | (m > spec.full_mask))
        if bad.size:
            raise MessageError(
                f"{name}.mask[{bad[0]}]: expected a bitfield 0..{spec.full_mask}, got {m[bad[0]]}"
            )
        _mask_nan(kind, v, m)
        _validate(kind, t, v, c, m)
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
        return SensorMessage(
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
    nan = np.isnan(v)
    if not nan.any():
        return
    if kind is MessageKind.POSE3D:
        for i in range(3):
            m[nan[:, i]] &= ~(1 << i)
        m[nan[:, 3:].any(axis=1)] &= 0b000111
    else:
        for i in range(v.shape[1]):
            m[nan[:, i]] &= ~(1 << i)


def _validate(
    kind: MessageKind,
    t: NDArray[np.integer],
    v: NDArray[np.float64],
    c: NDArray[np.float64],
    m: NDArray[np.int64],
) -> None:
    name = kind.value
    if t.size and t.min() < 0:
        i = int(np.argmin(t))
        raise MessageError(f"{name}.stamps_ns[{i}]: expected a time ≥ 0 ns, got {t[i]}")
    if not np.isfinite(c).all():
        i, r, col = (int(a[0]) for a in np.nonzero(~np.isfinite(c)))
        raise MessageError(
            f"{name}.covariance[{i}] (row {r}, col {col}): expected a finite value, "
            f"got {c[i, r, col]}"
        )
    diag = np.diagonal(c, axis1=1, axis2=2)
    if (diag < 0).any():
        i, r = (int(a[0]) for a in np.nonzero(diag < 0))
        raise MessageError(
            f"{name}.covariance[{i}] (variance of component {r}): expected ≥ 0, got {diag[i, r]}"
        )
    scale = np.maximum(1.0, np.abs(c).max(axis=(1, 2))) if c.size else np.zeros(0)
    asym = np.abs(c - c.transpose(0, 2, 1)).max(axis=(1, 2)) if c.size else np.zeros(0)
    bad = np.flatnonzero(asym > SYMMETRY_TOLERANCE * scale)
    if bad.size:
        raise MessageError(
            f"{name}.covariance[{bad[0]}]: expected a symmetric matrix "
            f"(max |C - Cᵀ| = {asym[bad[0]]:.3g})"
        )
    spec = KIND_SPECS[kind]
    n_lin = 3 if kind is MessageKind.POSE3D else spec.dim
    used = (m[:, None] >> np.arange(n_lin)) & 1 == 1
    comp = v[:, :n_lin]
    bad_v = (~np.isfinite(comp) & used) | np.isinf(comp)
    if bad_v.any():
        i, j = (int(a[0]) for a in np.nonzero(bad_v))
        raise MessageError(
            f"{name}.values[{i}] ({spec.value_names[j]}): expected a finite value "
            f"(or NaN if masked out), got {comp[i, j]}"
        )
    if kind is MessageKind.POSE3D and v.shape[0]:
        q = v[:, 3:]
        orient_used = m & 0b111000 != 0
        norm = np.linalg.norm(q, axis=1)
        finite = np.isfinite(norm)
        bad_q = orient_used & (~finite | (np.abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE))
        if bad_q.any():
            i = int(np.flatnonzero(bad_q)[0])
            raise MessageError(
                f"{name}.orientation[{i}]: expected a unit quaternion (|q| = 1 ± "
                f"{QUATERNION_NORM_TOLERANCE:g}), got |q| = {norm[i]:.6g}"
            )
        fix = finite & (norm > 0) & (np.abs(norm - 1.0) > 1e-12)
        q[fix] /= norm[fix, None]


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
