"""One-call filter steps: predict then update in one compiled call, on separate arrays
(:func:`ekf_step`, :func:`ukf_step`) or on the packed buffers of
:class:`~vind.filters.StepBuffers` (:func:`ekf_step_packed`, :func:`ukf_step_packed`, what
``step_into`` calls). The predict and update kernels they chain are
:mod:`vind.filters.kernels`'."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vind.filters.kernels import ekf_predict, ekf_update_into, ukf_predict, ukf_update
from vind.models.kernels import OK, unflatten


@njit(cache=True)
def ekf_step(
    mid: int,
    prm: np.ndarray,
    Qc: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    u: np.ndarray,
    dt: float,
    iprm: np.ndarray,
    fprm: np.ndarray,
    z: np.ndarray,
    R: np.ndarray,
    mask: int,
    gate: float,
    out_x: np.ndarray,
    out_P: np.ndarray,
    out_y: np.ndarray,
    out_S: np.ndarray,
    out_used: np.ndarray,
) -> tuple[int, int, float, bool]:
    """:func:`ekf_predict` then :func:`ekf_update` on its result, bit for bit."""
    ndx = P.shape[0]
    xp = np.empty(x.size)
    Pp = np.empty((ndx, ndx))
    ekf_predict(mid, prm, Qc, x, P, u, dt, xp, Pp)
    return ekf_update_into(
        mid, ndx, iprm, fprm, xp, Pp, z, R, mask, gate, out_x, out_P, out_y, out_S, out_used
    )  # fmt: skip


@njit(cache=True)
def ukf_step(
    mid: int,
    prm: np.ndarray,
    Qc: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    u: np.ndarray,
    dt: float,
    alpha: float,
    beta: float,
    kappa: float,
    mean_iters: int,
    iprm: np.ndarray,
    fprm: np.ndarray,
    z: np.ndarray,
    R: np.ndarray,
    mask: int,
    gate: float,
    out_x: np.ndarray,
    out_P: np.ndarray,
    out_y: np.ndarray,
    out_S: np.ndarray,
    out_used: np.ndarray,
) -> tuple[int, int, float, bool]:
    """:func:`ukf_predict` then :func:`ukf_update` on its result (the same calls). A failed
    predict returns its status with m = −1."""
    ndx = P.shape[0]
    xp = np.empty(x.size)
    Pp = np.empty((ndx, ndx))
    st = ukf_predict(mid, prm, Qc, x, P, u, dt, alpha, beta, kappa, mean_iters, xp, Pp)
    if st != OK:
        return st, -1, math.nan, False
    return ukf_update(
        mid, ndx, iprm, fprm, xp, Pp, z, R, mask, gate, alpha, beta, kappa,
        out_x, out_P, out_y, out_S, out_used,
    )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# the step on packed buffers (StepBuffers): every argument of a numba entry point is unboxed
# on every call, so the loop form passes the models' constant arrays as two packed arrays and
# the belief with the step's outputs as one, nine arguments instead of eighteen.
#
# ints:   [mid, nx, ndx, k, prm offset, prm size, Qc offset, Qc rows, Qc cols, fprm offset,
#          fprm size, iprm offset, iprm size, (UKF) mean iterations, 0, 0, iprm...]
# floats: [prm..., Qc (rows), fprm..., (UKF) alpha, beta, kappa]
# work:   [x (nx), P (ndx², rows), y (k), S (k², rows), used (k)]

PK_MID, PK_NX, PK_NDX, PK_K = 0, 1, 2, 3
PK_PRM, PK_QC, PK_FPRM, PK_IPRM, PK_ITERS, PK_HEAD = 4, 6, 9, 11, 13, 16


@njit(cache=True)
def _segment(a: np.ndarray, start: int, size: int) -> np.ndarray:
    """A C-contiguous copy of a[start : start + size] (a slice would be typed as a strided
    array and compile every kernel below it once more)."""
    out = np.empty(size)
    for i in range(size):
        out[i] = a[start + i]
    return out


@njit(cache=True)
def _isegment(a: np.ndarray, start: int, size: int) -> np.ndarray:
    """:func:`_segment` of an int64 array."""
    out = np.empty(size, dtype=np.int64)
    for i in range(size):
        out[i] = a[start + i]
    return out


@njit(cache=True)
def _packed_models(
    ints: np.ndarray, floats: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(prm, Qc, iprm, fprm) of the packed constant arrays."""
    prm = _segment(floats, ints[PK_PRM], ints[PK_PRM + 1])
    Qc = unflatten(floats, ints[PK_QC], ints[PK_QC + 1], ints[PK_QC + 2])
    fprm = _segment(floats, ints[PK_FPRM], ints[PK_FPRM + 1])
    iprm = _isegment(ints, ints[PK_IPRM], ints[PK_IPRM + 1])
    return prm, Qc, iprm, fprm


@njit(cache=True)
def _unpack_belief(ints: np.ndarray, work: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    nx = ints[PK_NX]
    n = ints[PK_NDX]
    return _segment(work, int(0), nx), unflatten(work, nx, n, n)  # noqa: UP018, RUF046


@njit(cache=True)
def _pack_outputs(
    ints: np.ndarray,
    work: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    y: np.ndarray,
    S: np.ndarray,
    used: np.ndarray,
    m: int,
) -> None:
    nx = ints[PK_NX]
    n = ints[PK_NDX]
    k = ints[PK_K]
    for i in range(nx):
        work[i] = x[i]
    o = nx
    for i in range(n):
        for j in range(n):
            work[o + i * n + j] = P[i, j]
    o += n * n
    for i in range(m):
        work[o + i] = y[i]
    o += k
    for i in range(m):
        for j in range(m):
            work[o + i * k + j] = S[i, j]
    o += k * k
    for i in range(m):
        work[o + i] = float(used[i])


@njit(cache=True)
def ekf_step_packed(
    ints: np.ndarray,
    floats: np.ndarray,
    work: np.ndarray,
    u: np.ndarray,
    dt: float,
    z: np.ndarray,
    R: np.ndarray,
    mask: int,
    gate: float,
) -> tuple[int, int, float, bool]:
    """:func:`ekf_step` on packed buffers, bit for bit: the belief read from ``work`` and the
    posterior with y, S, used written back (the prior whenever the update is not applied)."""
    prm, Qc, iprm, fprm = _packed_models(ints, floats)
    x, P = _unpack_belief(ints, work)
    nx = ints[PK_NX]
    n = ints[PK_NDX]
    k = ints[PK_K]
    ox = np.empty(nx)
    oP = np.empty((n, n))
    oy = np.empty(k)
    oS = np.empty((k, k))
    ou = np.empty(k, dtype=np.int64)
    st, m, nis, gated = ekf_step(
        ints[PK_MID], prm, Qc, x, P, u, dt, iprm, fprm, z, R, mask, gate, ox, oP, oy, oS, ou
    )
    _pack_outputs(ints, work, ox, oP, oy, oS, ou, m)
    return st, m, nis, gated


@njit(cache=True)
def ukf_step_packed(
    ints: np.ndarray,
    floats: np.ndarray,
    work: np.ndarray,
    u: np.ndarray,
    dt: float,
    z: np.ndarray,
    R: np.ndarray,
    mask: int,
    gate: float,
) -> tuple[int, int, float, bool]:
    """:func:`ukf_step` on packed buffers (see :func:`ekf_step_packed`); a failed predict
    leaves ``work`` as it was and returns m = −1."""
    prm, Qc, iprm, fprm = _packed_models(ints, floats)
    x, P = _unpack_belief(ints, work)
    nx = ints[PK_NX]
    n = ints[PK_NDX]
    k = ints[PK_K]
    a0 = floats.size - 3
    ox = np.empty(nx)
    oP = np.empty((n, n))
    oy = np.empty(k)
    oS = np.empty((k, k))
    ou = np.empty(k, dtype=np.int64)
    st, m, nis, gated = ukf_step(
        ints[PK_MID], prm, Qc, x, P, u, dt, floats[a0], floats[a0 + 1], floats[a0 + 2],
        ints[PK_ITERS], iprm, fprm, z, R, mask, gate, ox, oP, oy, oS, ou,
    )  # fmt: skip
    if m >= 0:
        _pack_outputs(ints, work, ox, oP, oy, oS, ou, m)
    return st, m, nis, gated
