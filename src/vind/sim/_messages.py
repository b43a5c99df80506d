"""Batch construction of :class:`~vind.msg.SensorMessage` lists from arrays.

A 60 s scenario has tens of thousands of messages: :func:`build_messages` validates them with
the data layer's own validator (:func:`vind.msg.validate_rows`), vectorised over the batch, then
creates the messages with the trusted constructor as row views of one read-only array, sharing
the covariance when it is constant.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import MessageError
from vind.msg import KIND_SPECS, MessageKind, SensorMessage, new_message, validate_rows

__all__ = ["build_messages", "interleave"]


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a = np.ascontiguousarray(a, dtype=np.float64)
    if a.flags.writeable:
        a = a.copy()
        a.flags.writeable = False
    return a


def build_messages(
    kind: MessageKind,
    stamps_ns: ArrayLike,
    values: ArrayLike,
    covariance: ArrayLike,
    *,
    mask: int,
    frame_id: str,
    source_id: str,
    clock: int,
    seq_start: int = 0,
    seq_step: int = 1,
) -> list[SensorMessage]:
    """Validated messages of one kind from arrays.

    Args:
        kind: message kind.
        stamps_ns: (N,) integer stamps [ns].
        values: (N, value_size); NaN allowed only in components whose mask bit is clear.
        covariance: (dim, dim) shared by all, or (N, dim, dim).
        mask: bitfield of usable components (the same for all).
        frame_id, source_id, clock: header fields.
        seq_start, seq_step: sequence number of the first message and the increment (2 for two
            streams interleaved with :func:`interleave`).

    Raises:
        MessageError: a value breaks the data layer's rules (names the message index).
    """
    spec = KIND_SPECS[kind]
    stamps = np.asarray(stamps_ns)
    n = stamps.shape[0]
    v = np.asarray(values, dtype=np.float64).reshape(n, spec.value_size)
    c = np.asarray(covariance, dtype=np.float64)
    shared = c.ndim == 2
    c = c.reshape((spec.dim, spec.dim) if shared else (n, spec.dim, spec.dim))
    if n == 0:
        return []
    if not np.issubdtype(stamps.dtype, np.integer):
        raise MessageError(f"{kind.value}.header.stamp_ns: expected integer nanoseconds")
    rows = np.broadcast_to(c, (n, spec.dim, spec.dim)) if shared else c
    verdict = validate_rows(kind, stamps, v, rows, np.full(n, mask, dtype=np.int64))
    verdict.raise_first(kind)
    vals = _readonly(verdict.values)
    covs = _readonly(c)
    seq = range(seq_start, seq_start + n * seq_step, seq_step)
    stamp_list = [int(s) for s in stamps.tolist()]
    if shared:
        return [
            new_message(kind, s, vals[i], covs, mask, frame_id, source_id, q, clock)
            for i, (s, q) in enumerate(zip(stamp_list, seq, strict=True))
        ]
    return [
        new_message(kind, s, vals[i], covs[i], mask, frame_id, source_id, q, clock)
        for i, (s, q) in enumerate(zip(stamp_list, seq, strict=True))
    ]


def interleave(*lists: list[SensorMessage]) -> list[SensorMessage]:
    """Merge equally long, same-stamp lists element-wise (a₀ b₀ a₁ b₁ ...)."""
    out: list[SensorMessage] = []
    for group in zip(*lists, strict=True):
        out.extend(group)
    return out
