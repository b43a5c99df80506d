"""What a valid sensor message is, once.

What a valid message is lives here once, in :func:`validate_rows`: rows of stamps, values,
covariances and masks in, the verdict and, per rejected row, the reason out (naming the field
and the value). Every path that accepts messages uses it: :func:`sensor_message`, the protobuf
conversion, the wire decoder (one message or many), :class:`~vind.msg.MessageBatch` and the
simulator. The per-message paths first try a few sufficient conditions in pure Python (cheaper
than numpy on one short row) and ask :func:`validate_rows` only when one of them fails, so they
accept exactly what it accepts.

The rules, per kind from :data:`vind.layouts.MESSAGE_LAYOUTS`:

* the stamp is an int64 ≥ 0 ns; the mask has bits for the kind's components only;
* the covariance is finite (a Range's may be NaN: "not given"), symmetric within
  :data:`SYMMETRY_TOLERANCE` relative to its largest entry, with variances ≥ 0, and positive
  semi-definite: no eigenvalue below −:data:`PSD_TOLERANCE` times its largest entry (a
  correlation beyond ±1 is no covariance, and fused it makes the filter's P indefinite);
* a value is finite, or NaN where its component is masked out (never infinite); the kind's
  required values are finite whatever the mask, its optional group is all finite or all NaN,
  non-negative values are ≥ 0 and integer values are integers in 0..2³²−1;
* Pose3D's quaternion is finite and of unit norm within :data:`QUATERNION_NORM_TOLERANCE` if
  the orientation is used (it is then normalised), and may be absent (non-finite, or zero)
  if it is not.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import MessageError
from vind.layouts import MESSAGE_LAYOUTS, MessageKind, MessageLayout

__all__ = [
    "PSD_TOLERANCE",
    "QUATERNION_NORM_TOLERANCE",
    "SYMMETRY_TOLERANCE",
    "RowVerdict",
    "check_covariance",
    "check_stamp",
    "checked_values",
    "mask_nan_bits",
    "validate_rows",
]

#: Accepted deviation of a quaternion's norm from 1; within it the quaternion is normalised.
QUATERNION_NORM_TOLERANCE = 1e-3
#: Relative tolerance of the covariance symmetry check: |C - Cᵀ| ≤ tol · max(1, max |C|).
SYMMETRY_TOLERANCE = 1e-9
#: Relative tolerance of the positive semi-definiteness check: the smallest eigenvalue of a
#: covariance may be as low as −tol · max |C| (rounding of a valid matrix), no lower.
PSD_TOLERANCE = 1e-9
#: Largest integer value (Range's beacon id is a uint32).
_UINT32_MAX = 2**32 - 1


class _Rules(NamedTuple):
    """A kind's layout turned into the index lists the checks use."""

    layout: MessageLayout
    name: str
    dim: int
    full_mask: int
    value_bits: tuple[int, ...]  # per value: the mask bits of the components it measures
    fields: tuple[str, ...]  # per value: protobuf field path
    plain: tuple[int, ...]  # values checked one by one (not quaternion, not optional)
    required: frozenset[int]
    nonnegative: tuple[int, ...]
    integer: tuple[int, ...]
    optional: tuple[int, ...]  # the optional group (all finite or all NaN)
    optional_field: str
    quaternion: tuple[int, ...]  # Pose3D's (w, x, y, z) value indices, else ()
    rotation_bits: int  # the mask bits of the components the quaternion measures
    upper: NDArray[np.intp]  # row-major indices of the covariance's upper triangle
    lower: NDArray[np.intp]  # and of the lower one, pairwise
    diagonal: NDArray[np.intp]


def _rules(layout: MessageLayout) -> _Rules:
    names = layout.value_names
    d = layout.dim
    bits = [0] * len(names)
    quaternion: tuple[int, ...] = ()
    rotation_bits = 0
    for c, values in enumerate(layout.component_values):
        for v in values:
            bits[v] |= 1 << c
        if len(values) > 1:
            quaternion = values
            rotation_bits |= 1 << c
    optional = tuple(names.index(n) for n in layout.optional_values)
    plain = tuple(i for i in range(len(names)) if i not in quaternion and i not in optional)
    optional_field = layout.value_fields[optional[0]].partition(".")[0] if optional else ""
    return _Rules(
        layout,
        layout.name,
        d,
        layout.full_mask,
        tuple(bits),
        layout.value_fields,
        plain,
        frozenset(names.index(n) for n in layout.required_values),
        tuple(names.index(n) for n in layout.nonnegative_values),
        tuple(names.index(n) for n in layout.integer_values),
        optional,
        optional_field,
        quaternion,
        rotation_bits,
        np.array([r * d + c for r in range(d) for c in range(r + 1, d)], dtype=np.intp),
        np.array([c * d + r for r in range(d) for c in range(r + 1, d)], dtype=np.intp),
        np.array([r * d + r for r in range(d)], dtype=np.intp),
    )


_RULES: dict[MessageKind, _Rules] = {kind: _rules(lay) for kind, lay in MESSAGE_LAYOUTS.items()}


def mask_nan_bits(kind: MessageKind, values: Sequence[float], mask: int) -> int:
    """``mask`` with the bit of every component some of whose values are NaN cleared (a sensor
    that did not measure it)."""
    bits = _RULES[kind].value_bits
    for i, v in enumerate(values):
        if math.isnan(v):
            mask &= ~bits[i]
    return mask


def _stamp_reason(stamp_ns: int) -> str | None:
    """Why a stamp is rejected, None if it is valid."""
    if not -(2**63) <= stamp_ns < 2**63:
        return f"header.stamp_ns: expected an int64, got {stamp_ns}"
    if stamp_ns < 0:
        return f"header.stamp_ns: expected a time ≥ 0 ns, got {stamp_ns}"
    return None


def indefinite(mats: NDArray[np.float64]) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Per (d, d) matrix of a (k, d, d) stack of finite symmetric matrices: is one of its
    eigenvalues below −PSD_TOLERANCE · max |C|, and its lowest eigenvalue. One function for
    the messages' per-row and vectorised paths and for a filter's belief, so all give the
    same verdict."""
    if mats.shape[0] == 0:
        return np.zeros(0, dtype=bool), np.zeros(0)
    lowest: NDArray[np.float64] = np.asarray(np.linalg.eigvalsh(mats)[:, 0], dtype=np.float64)
    scale = np.abs(mats).reshape(mats.shape[0], -1).max(axis=1)
    return np.asarray(lowest < -PSD_TOLERANCE * scale), lowest


def _covariance_valid(cov: Sequence[float], dim: int) -> bool:
    """The rules of :func:`_covariance_reason` in numpy for a finite covariance: True only if
    that function would find nothing (False: ask it what, NaN entries included). Every message
    built or decoded passes here, and a Python pass over 36 entries costs four times this."""
    C = np.asarray(cov, dtype=np.float64).reshape(dim, dim)
    if not np.isfinite(C).all():
        return False
    largest = float(np.abs(C).max())
    tol = SYMMETRY_TOLERANCE * max(1.0, largest)
    diag = np.diagonal(C)
    if diag.min() < 0.0 or float(np.abs(C - C.T).max()) > tol:
        return False
    if dim > 1 and np.count_nonzero(C) > np.count_nonzero(diag):
        # indefinite()'s test, on the one matrix
        return not float(np.linalg.eigvalsh(C)[0]) < -PSD_TOLERANCE * largest
    return True


def _covariance_reason(cov: Sequence[float], dim: int, nan_ok: bool = False) -> str | None:
    """Why a row-major covariance is rejected, None if it is valid (finite, or NaN if
    ``nan_ok``; variances ≥ 0; symmetric within tolerance)."""
    if len(cov) != dim * dim:
        return f"covariance: expected {dim * dim} values (row-major {dim}x{dim}), got {len(cov)}"
    if _covariance_valid(cov, dim):
        return None
    scale = 1.0
    for i, c in enumerate(cov):
        if math.isfinite(c):
            scale = max(scale, abs(c))
        elif not (nan_ok and math.isnan(c)):
            return (
                f"covariance[{i}] (row {i // dim}, col {i % dim}): expected a finite value, got {c}"
            )
    tol = SYMMETRY_TOLERANCE * scale
    for row in range(dim):
        d = cov[row * dim + row]
        if d < 0.0:
            return (
                f"covariance[{row * dim + row}] (variance of component {row}): expected ≥ 0, "
                f"got {d}"
            )
        for col in range(row + 1, dim):
            a, b = cov[row * dim + col], cov[col * dim + row]
            if abs(a - b) > tol:
                return (
                    f"covariance: expected a symmetric matrix, got [{row},{col}] = {a} but "
                    f"[{col},{row}] = {b}"
                )
    if dim > 1 and all(math.isfinite(c) for c in cov):
        mat = np.array(cov, dtype=np.float64).reshape(1, dim, dim)
        dense = any(cov[r * dim + c] != 0.0 for r in range(dim) for c in range(dim) if r != c)
        if dense and (verdict := indefinite(mat))[0][0]:
            low = float(verdict[1][0])
            return (
                f"covariance: expected a positive semi-definite matrix, got one with "
                f"eigenvalue {low:.6g} (a correlation beyond ±1)"
            )
    return None


def check_stamp(name: str, stamp_ns: int) -> None:
    """Raise ``MessageError`` (``name.header.stamp_ns: ...``) unless the stamp is valid."""
    why = _stamp_reason(stamp_ns)
    if why is not None:
        raise MessageError(f"{name}.{why}")


def check_covariance(name: str, cov: Sequence[float], dim: int) -> None:
    """Raise ``MessageError`` (``name.covariance...``) unless the covariance is valid."""
    why = _covariance_reason(cov, dim)
    if why is not None:
        raise MessageError(f"{name}.{why}")


def _row_reason(
    r: _Rules, stamp_ns: int, values: Sequence[float], cov: Sequence[float], mask: int
) -> str | None:
    """Why one row is rejected (``field: expected ..., got ...``), None if it is valid.

    The explanation of :func:`validate_rows`'s verdict: the same rules, in the order a reader
    checks a message (mask, stamp, covariance entry by entry, values, quaternion), so the
    first broken one is named.
    """
    dim = r.dim
    if not 0 <= mask <= r.full_mask:
        return f"mask: expected a bitfield of {dim} components (0..{r.full_mask}), got {mask}"
    why = _stamp_reason(stamp_ns) or _covariance_reason(cov, dim, r.layout.variance_optional)
    if why is not None:
        return why
    for i in r.plain:
        v = values[i]
        if not math.isfinite(v) and (
            mask & r.value_bits[i] or not math.isnan(v) or i in r.required
        ):
            why = (
                "a finite value"
                if math.isnan(v)
                else "a finite value (or NaN if masked out)"
                if i not in r.required
                else "a finite value"
            )
            return f"{r.fields[i]}: expected {why}, got {v}"
    for i in r.nonnegative:
        if values[i] < 0.0:
            return f"{r.fields[i]}: expected ≥ 0, got {values[i]}"
    for i in r.integer:
        v = values[i]
        if v != math.floor(v) or v > _UINT32_MAX:
            return f"{r.fields[i]}: expected an integer in 0..{_UINT32_MAX}, got {v}"
    if r.optional:
        group = [values[i] for i in r.optional]
        if not (all(math.isfinite(v) for v in group) or all(math.isnan(v) for v in group)):
            return (
                f"{r.optional_field}: expected {len(group)} finite values or none (NaN), got "
                f"({', '.join(str(v) for v in group)})"
            )
    if r.quaternion:
        w, x, y, z = (values[i] for i in r.quaternion)
        used = mask & r.rotation_bits != 0
        if not all(math.isfinite(q) for q in (w, x, y, z)):
            if used:
                return (
                    "orientation: expected a finite unit quaternion, got "
                    f"(w, x, y, z) = ({w}, {x}, {y}, {z})"
                )
            return None
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE and (used or norm != 0.0):
            return (
                f"orientation: expected a unit quaternion (|q| = 1 ± "
                f"{QUATERNION_NORM_TOLERANCE:g}), got |q| = {norm:.6g} for (w, x, y, z) = "
                f"({w}, {x}, {y}, {z})"
            )
    return None


class RowVerdict(NamedTuple):
    """What :func:`validate_rows` says of N rows.

    Attributes:
        accepted: (N,) bool: row i is a valid message.
        values: (N, value_size) float64: the values with quaternions normalised (the input
            array itself if nothing needed it).
        reasons: per row, None if accepted, else why not (``field: expected ..., got ...``).
    """

    accepted: NDArray[np.bool_]
    values: NDArray[np.float64]
    reasons: list[str | None]

    def error(self, kind: MessageKind, i: int, row_prefix: bool = True) -> MessageError:
        """The ``MessageError`` of rejected row i: ``Pose2D[i].x: ...`` (``Pose2D.x: ...``
        without the row prefix)."""
        where = f"{kind.value}[{i}]" if row_prefix else kind.value
        return MessageError(f"{where}.{self.reasons[i]}")

    def raise_first(self, kind: MessageKind, row_prefix: bool = True) -> None:
        """Raise the error of the first rejected row, if any."""
        bad = np.flatnonzero(~self.accepted)
        if bad.size:
            raise self.error(kind, int(bad[0]), row_prefix)


def _all_surely_valid(
    r: _Rules,
    t: NDArray[np.integer],
    v: NDArray[np.float64],
    cf: NDArray[np.float64],
    mi: NDArray[np.int64],
) -> bool:
    """True if every row passes sufficient conditions of the rules (masks and stamps in range,
    all finite, exactly symmetric, variances ≥ 0, unit quaternions to 1e-12 that need no
    normalising, a Range's value rules): the common case, in a dozen whole-array operations
    instead of the per-rule pass."""
    if not (
        mi.min() >= 0
        and mi.max() <= r.full_mask
        and t.min() >= 0
        and np.isfinite(cf).all()
        and cf[:, r.diagonal].min() >= 0.0
        and (r.upper.size == 0 or bool((cf[:, r.upper] == cf[:, r.lower]).all()))
        and (r.upper.size == 0 or not cf[:, r.upper].any())  # diagonal: surely semi-definite
    ):
        return False
    if r.optional:  # a group that may be absent: the rest finite, the group all or nothing
        rest = [i for i in range(v.shape[1]) if i not in r.optional]
        if not np.isfinite(v[:, rest]).all():
            return False
        group = v[:, list(r.optional)]
        if not (np.isfinite(group).all(axis=1) | np.isnan(group).all(axis=1)).all():
            return False
    elif not np.isfinite(v).all():
        return False
    for i in r.nonnegative:
        if v[:, i].min() < 0.0:
            return False
    for i in r.integer:
        if not ((v[:, i] == np.floor(v[:, i])).all() and v[:, i].max() <= _UINT32_MAX):
            return False
    if r.quaternion:
        iw, ix, iy, iz = r.quaternion
        if np.abs(v[:, list(r.quaternion)]).max() > 1.5:  # no unit quaternion (and no overflow)
            return False
        qw, qx, qy, qz = v[:, iw], v[:, ix], v[:, iy], v[:, iz]
        norm = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        if np.abs(norm - 1.0).max() > 1e-12:
            return False
    return True


def validate_rows(
    kind: MessageKind,
    stamps_ns: ArrayLike,
    values: ArrayLike,
    covariance: ArrayLike,
    masks: ArrayLike,
) -> RowVerdict:
    """Validate N messages of one kind given as rows; the one definition of a valid message.

    Args:
        kind: the message kind.
        stamps_ns: (N,) integer stamps [ns].
        values: (N, value_size) float64 values.
        covariance: (N, dim, dim) or (N, dim²) row-major covariances.
        masks: (N,) integer bitfields.

    Returns:
        The verdict per row, the values with quaternions normalised and the reasons.

    Raises:
        MessageError: the arrays do not have the kind's shapes.
    """
    r = _RULES[kind]
    t = np.asarray(stamps_ns)
    n = t.shape[0] if t.ndim == 1 else -1
    v = np.asarray(values, dtype=np.float64)
    c = np.asarray(covariance, dtype=np.float64)
    m = np.asarray(masks)
    size = r.dim * r.dim
    if (
        n < 0
        or v.shape != (n, r.layout.value_size)
        or c.reshape(n, -1).shape != (n, size)
        or m.shape != (n,)
    ):
        raise MessageError(
            f"{r.name}: expected rows of stamps (N,), values (N, {r.layout.value_size}), "
            f"covariances (N, {r.dim}, {r.dim}) and masks (N,), got {t.shape}, {v.shape}, "
            f"{c.shape}, {m.shape}"
        )
    cf = c.reshape(n, size)
    mi = m.astype(np.int64, copy=False)
    if n and _all_surely_valid(r, t, v, cf, mi):
        return RowVerdict(np.ones(n, dtype=bool), v, [None] * n)
    ok = (mi >= 0) & (mi <= r.full_mask) & (t >= 0)
    # covariance: finite (or NaN where allowed), variances ≥ 0, symmetric within tolerance
    finite_c = np.isfinite(cf)
    if r.layout.variance_optional:
        ok &= (finite_c | np.isnan(cf)).all(axis=1)
    else:
        ok &= finite_c.all(axis=1)
    with np.errstate(invalid="ignore", over="ignore"):
        ok &= ~(cf[:, r.diagonal] < 0.0).any(axis=1)
        if r.upper.size:
            upper, lower = cf[:, r.upper], cf[:, r.lower]
            inexact = np.flatnonzero(~(upper == lower).all(axis=1))
            if inexact.size:  # symmetric within tolerance (exactly, in the common case)
                c_in = cf[inexact]
                scale = np.maximum(1.0, np.where(finite_c[inexact], np.abs(c_in), 0.0).max(axis=1))
                asym = np.abs(upper[inexact] - lower[inexact])
                ok[inexact] &= ~(asym > (SYMMETRY_TOLERANCE * scale)[:, None]).any(axis=1)
            # positive semi-definite (a diagonal one surely is; others by their eigenvalues)
            dense = np.flatnonzero(ok & finite_c.all(axis=1) & (cf[:, r.upper] != 0.0).any(axis=1))
            if dense.size:
                ok[dense] &= ~indefinite(cf[dense].reshape(-1, r.dim, r.dim))[0]
        # values
        finite_v = np.isfinite(v)
        all_finite = bool(finite_v.all())
        nan_v = np.zeros_like(finite_v) if all_finite else np.isnan(v)
        for i in () if all_finite else r.plain:
            used = (mi & r.value_bits[i]) != 0
            if i in r.required:
                ok &= finite_v[:, i]
            else:
                ok &= finite_v[:, i] | (nan_v[:, i] & ~used)
        for i in r.nonnegative:
            ok &= ~(v[:, i] < 0.0)
        for i in r.integer:
            ok &= ~((v[:, i] != np.floor(v[:, i])) | (v[:, i] > _UINT32_MAX))
        if r.optional:
            group = list(r.optional)
            ok &= finite_v[:, group].all(axis=1) | nan_v[:, group].all(axis=1)
        if r.quaternion:
            iw, ix, iy, iz = r.quaternion
            qw, qx, qy, qz = v[:, iw], v[:, ix], v[:, iy], v[:, iz]
            used_q = (mi & r.rotation_bits) != 0
            finite_q = finite_v[:, list(r.quaternion)].all(axis=1)
            # the per-row expression, in the same order: the same doubles
            norm = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            off = np.abs(norm - 1.0)
            within = off <= QUATERNION_NORM_TOLERANCE
            ok &= np.where(finite_q, within | (~used_q & (norm == 0.0)), ~used_q)
            fix = ok & finite_q & within & (off > 1e-12)
            if fix.any():
                v = v.copy()
                rows = np.flatnonzero(fix)
                q = np.array(r.quaternion, dtype=np.intp)
                v[np.ix_(rows, q)] = v[np.ix_(rows, q)] / norm[rows, None]
    reasons: list[str | None] = [None] * n
    if not ok.all():
        ts = t.tolist()
        for i in np.flatnonzero(~ok).tolist():
            why = _row_reason(r, int(ts[i]), v[i].tolist(), cf[i].tolist(), int(mi[i]))
            # the verdict and its explanation are the same rules: a row rejected above has a
            # reason (the tests hold them to it)
            reasons[i] = why if why is not None else "rejected"
    return RowVerdict(ok, v, reasons)


# --- one message: sufficient conditions in pure Python, the validator when one fails ---------

# per covariance size: the upper and lower triangles and the diagonal (row-major indices)
_UPPER = {
    d: operator.itemgetter(*[r * d + c for r in range(d) for c in range(r + 1, d)]) for d in (3, 6)
}
_LOWER = {
    d: operator.itemgetter(*[c * d + r for r in range(d) for c in range(r + 1, d)]) for d in (3, 6)
}
_DIAGONAL = {d: operator.itemgetter(*[r * d + r for r in range(d)]) for d in (3, 6)}
_isfinite = math.isfinite
_PLAIN_KINDS = frozenset(
    kind
    for kind, lay in MESSAGE_LAYOUTS.items()
    if not (lay.optional_values or lay.required_values or lay.nonnegative_values)
    and not lay.integer_values
)


def _covariance_surely_valid(cov: Sequence[float]) -> bool:
    """Finite, diagonal, variances ≥ 0: each a sufficient condition of the rules (the
    sum of finite entries may still overflow: the validator then finds nothing wrong)."""
    n = len(cov)
    if n == 1:
        return _isfinite(cov[0]) and cov[0] >= 0.0
    dim = 6 if n == 36 else 3
    upper = _UPPER[dim](cov)
    return bool(
        _isfinite(sum(cov))
        and not any(upper)  # diagonal: surely semi-definite (others: the eigenvalue check)
        and min(_DIAGONAL[dim](cov)) >= 0.0
    )


def _range_surely_valid(values: Sequence[float]) -> bool:
    """A finite non-negative range, an integer beacon id, a beacon position given or not."""
    rng, bid, bx, by, bz = values
    return (
        _isfinite(rng)
        and rng >= 0.0
        and 0.0 <= bid <= _UINT32_MAX
        and bid == math.floor(bid)
        and (_isfinite(bx + by + bz) or (math.isnan(bx) and math.isnan(by) and math.isnan(bz)))
    )


# per kind: (full mask, what the values' fast check is): 0 = finite values, 1 = finite values
# and a unit quaternion at 3..6, 2 = a Range's rules, 3 = none (a kind with value rules but no
# fast check of its own: the validator decides every message, correct if slower)
_FAST: dict[MessageKind, tuple[int, int]] = {
    kind: (
        lay.full_mask,
        2
        if kind is MessageKind.RANGE
        else (1 if lay.has_quaternion else 0)
        if kind in _PLAIN_KINDS
        else 3,
    )
    for kind, lay in MESSAGE_LAYOUTS.items()
}


def _nan_only_where_masked(values: Sequence[float], mask: int) -> bool:
    """Every value finite, or NaN where its component's mask bit is clear (a sensor that did
    not measure it): the common message of a partial sensor, for the kinds whose values are
    their components."""
    return all(
        _isfinite(v) or (not (mask >> i) & 1 and math.isnan(v)) for i, v in enumerate(values)
    )


def checked_values(
    kind: MessageKind,
    stamp_ns: int,
    values: Sequence[float],
    cov: Sequence[float],
    mask: int,
    covariance_checked: bool = False,
) -> Sequence[float]:
    """Validate one message given as lists; returns its values (quaternion normalised).

    The common valid case costs a few calls in C over short lists; only when a sufficient
    condition fails do the rules run one by one (naming the offending entry), the same rules
    as :func:`validate_rows`, so this accepts exactly what the validator accepts.

    Args:
        covariance_checked: the covariance is known to have passed (a decoder's cache of the
            last valid covariance bytes).

    Raises:
        MessageError: ``Kind.field: expected ..., got ...``.
    """
    full_mask, how = _FAST[kind]
    if (
        0 <= mask <= full_mask
        and stamp_ns >= 0
        and (covariance_checked or _covariance_surely_valid(cov))
    ):
        if how == 0:
            if _isfinite(sum(values)) or _nan_only_where_masked(values, mask):
                return values
        elif how == 1:
            if _isfinite(sum(values)):
                w, x, y, z = values[3], values[4], values[5], values[6]
                if abs(w * w + x * x + y * y + z * z - 1.0) < 2e-12:  # already a unit quaternion
                    return values
        elif how == 2 and _range_surely_valid(values):
            return values
    # the rules row by row, in pure Python: on one short row cheaper than the numpy pass, and
    # the same verdict (the tests hold validate_rows and _row_reason to it)
    r = _RULES[kind]
    why = _row_reason(r, stamp_ns, values, cov, mask)
    if why is not None:
        raise MessageError(f"{kind.value}.{why}")
    if r.quaternion:
        iw, ix, iy, iz = r.quaternion
        w, x, y, z = values[iw], values[ix], values[iy], values[iz]
        if all(math.isfinite(q) for q in (w, x, y, z)):
            # validate_rows' expression, in the same order: the same doubles
            norm = math.sqrt(w * w + x * x + y * y + z * z)
            if 1e-12 < abs(norm - 1.0) <= QUATERNION_NORM_TOLERANCE:
                out = list(values)
                out[iw], out[ix], out[iy], out[iz] = w / norm, x / norm, y / norm, z / norm
                return out
    return values
