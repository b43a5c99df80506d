"""Batch construction of :class:`~vind.msg.SensorMessage` lists from arrays.

``vind.msg.sensor_message`` validates one message in pure Python (~30 µs); a 60 s scenario has
tens of thousands. :func:`build_messages` applies the same rules once, vectorised over the
batch (the first message goes through ``sensor_message`` itself, so a wrong layout fails with the
data layer's own error), then creates the messages directly as row views of one read-only
array, sharing the covariance when it is constant.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import MessageError
from vind.msg import KIND_SPECS, MessageKind, SensorMessage, sensor_message
from vind.msg.sensor import QUATERNION_NORM_TOLERANCE, SYMMETRY_TOLERANCE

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
    # the first message through the data layer: layout, mask, covariance, quaternion
    first = sensor_message(
        kind, int(stamps[0]), v[0], c if shared else c[0], mask=mask, mask_nan=False
    )
    if first.mask != mask:
        raise MessageError(f"{kind.value}: mask {mask} changed by validation to {first.mask}")
    if (stamps < 0).any():
        i = int(np.argmax(stamps < 0))
        raise MessageError(
            f"{kind.value}[{i}].header.stamp_ns: expected a time ≥ 0 ns, got {stamps[i]}"
        )
    used = np.array([(mask >> i) & 1 == 1 for i in range(spec.dim)])
    if kind is MessageKind.POSE3D:
        used_values = np.concatenate([used[:3], np.full(4, used[3:].any())])
    else:
        used_values = used
    bad = ~np.isfinite(v) & (used_values[None, :] | ~np.isnan(v))
    if bad.any():
        i, j = (int(k) for k in np.argwhere(bad)[0])
        raise MessageError(
            f"{kind.value}[{i}].{spec.value_names[j]}: expected a finite value "
            f"(or NaN if masked out), got {v[i, j]}"
        )
    if kind is MessageKind.POSE3D and used[3:].any():
        norm = np.linalg.norm(v[:, 3:], axis=1)
        if (np.abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE).any():
            i = int(np.argmax(np.abs(norm - 1.0)))
            raise MessageError(f"{kind.value}[{i}].orientation: expected a unit quaternion")
        # as the data layer: leave already-normalised quaternions bit-exact
        renorm = np.abs(norm - 1.0) > 1e-12
        if renorm.any():
            v = v.copy()
            v[renorm, 3:] /= norm[renorm, None]
    if not shared:
        scale = np.maximum(1.0, np.abs(c).max(axis=(1, 2)))
        asym = np.abs(c - np.swapaxes(c, 1, 2)).max(axis=(1, 2)) > SYMMETRY_TOLERANCE * scale
        diag = np.diagonal(c, axis1=1, axis2=2)
        if not np.isfinite(c).all() or asym.any() or (diag < 0.0).any():
            i = int(np.argmax(asym | (diag < 0.0).any(axis=1) | ~np.isfinite(c).all(axis=(1, 2))))
            raise MessageError(
                f"{kind.value}[{i}].covariance: expected a finite symmetric matrix with "
                "non-negative variances"
            )
    vals = _readonly(v)
    covs = _readonly(c)
    seq = range(seq_start, seq_start + n * seq_step, seq_step)
    stamp_list = [int(s) for s in stamps.tolist()]
    if shared:
        return [
            SensorMessage(kind, s, vals[i], covs, mask, frame_id, source_id, q, clock)
            for i, (s, q) in enumerate(zip(stamp_list, seq, strict=True))
        ]
    return [
        SensorMessage(kind, s, vals[i], covs[i], mask, frame_id, source_id, q, clock)
        for i, (s, q) in enumerate(zip(stamp_list, seq, strict=True))
    ]


def interleave(*lists: list[SensorMessage]) -> list[SensorMessage]:
    """Merge equally long, same-stamp lists element-wise (a₀ b₀ a₁ b₁ ...)."""
    out: list[SensorMessage] = []
    for group in zip(*lists, strict=True):
        out.extend(group)
    return out
