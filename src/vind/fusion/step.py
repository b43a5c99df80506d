"""The one compiled per-event step of the fusion core, and the batch loop over it.

Every rule of fusion that touches the belief lives here, once: the zero-order hold of the IMU
inputs, when the model is ready to be predicted, the prediction split into steps of at most
``max_dt_s``, the variance floor of a message covariance, the range correction, the gate and
the Huber re-update. :class:`vind.fusion.FusionCore` calls :func:`fuse_event` for each event it
applies (live, and again when a late event rewinds the history); :func:`run_events` calls the
same function in a loop over a whole stamp-ordered recording. Both therefore give the same bits
for the same events by construction.

The belief travels as four arrays, the *kernel state*:

* ``x`` (n_x,) and ``P`` (n_dx, n_dx): the belief;
* ``si`` int64 (4,): stamp set (0/1), stamp [ns], accelerometer held (0/1), gyro held (0/1);
* ``sin`` (2, 3): the held body-frame specific force and angular rate.

The *stream table* (built once per core by :mod:`vind.fusion.table`) holds per stream its
role, sensor rotation, value and covariance sizes, configured noise, gate and range
correction, and per measurement-model row the model's parameter arrays.

:func:`fuse_event` writes the new kernel state into the ``o*`` arrays (a copy of the old one
when the event leaves it unchanged) and ``info``: NIS counted (0/1), the NIS, down-weighted
(0/1), fused (0/1), rejected by the gate (0/1), and the number of components the update used
(the NIS's degrees of freedom: the message's mask and the configured one, finite values).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vind.filters.kernels import (
    ekf_predict,
    ekf_update_into,
    kf_predict_into,
    kf_update_into,
    ukf_predict,
    ukf_update,
)
from vind.fusion.codes import MAX_PREDICT_STEPS, MIN_VARIANCE, FilterKind, Outcome, Pre, Role
from vind.models.kernels import OK, kinematics, mv

__all__ = [
    "INFO_SIZE",
    "body_input",
    "first_ready_event",
    "fuse_event",
    "inputs_ready",
    "predict_to",
    "run_events",
    "sample_grid",
    "track_poses",
]

#: entries of ``info``: NIS counted, NIS, down-weighted, fused, rejected, components used
INFO_SIZE = 6

# the stream table tuple (:meth:`vind.fusion.table.StreamTable.kernel_table`), by position
T_FKIND = 0  # FilterKind
T_UKF = 1  # (3,) alpha, beta, kappa
T_ITERS = 2  # Gauss-Newton iterations of the UKF's predicted mean
T_MID = 3  # motion model kernel id
T_MPRM = 4  # motion model parameters
T_QC = 5  # motion model noise
T_USRC = 6  # per model input: 0-2 accel x/y/z, 3-5 gyro x/y/z
T_NEEDS = 7  # (2,) needs accel, needs gyro (0/1)
T_MAXDT = 8  # longest prediction step [s]
T_ROLE = 9  # (S,) Role
T_ROT = 10  # (S, 3, 3) inputs: R_body_sensor
T_SIZE = 11  # (S, 2): value size, covariance dimension
T_NOISE_ON = 12  # (S,) 0/1: configured noise replaces the message's
T_NOISE = 13  # (S, D, D)
T_GATE = 14  # (S,) NIS gate
T_RANGE = 15  # (S, 5): scale, bias, has variance (0/1), variance, Huber (0/1)
T_IPRM = 16  # (M, ·) measurement model integer parameters
T_FPRM = 17  # (M, ·) measurement model float parameters


@njit(cache=True, inline="always")
def inputs_ready(needs: np.ndarray, si: np.ndarray) -> bool:
    """Can the model be predicted: every input it needs (``needs``: accel, gyro as 0/1) held?"""
    return bool((needs[0] == 0 or si[2] == 1) and (needs[1] == 0 or si[3] == 1))


@njit(cache=True, inline="always")
def _is_input(role: int) -> bool:
    return role == Role.ACCEL or role == Role.GYRO  # noqa: PLR1714 (numba: no tuple membership)


@njit(cache=True, inline="always")
def body_input(role: int, R_body_sensor: np.ndarray, z: np.ndarray) -> tuple[bool, np.ndarray]:
    """An input message's reading in the body frame: the linear part (z[0:3]) of an
    accelerometer, the angular part (z[3:6]) of a gyro, rotated by R_body_sensor (the lever
    arm does not apply to inputs); False when it is not finite."""
    v = np.empty(3)
    off = 0 if role == Role.ACCEL else 3
    for j in range(3):
        v[j] = z[off + j]
    vec = mv(R_body_sensor, v)
    for j in range(3):
        if not math.isfinite(vec[j]):
            return False, vec
    return True, vec


@njit(cache=True, inline="always")
def _input_vector(u_src: np.ndarray, sin: np.ndarray) -> np.ndarray:
    """The motion model's input vector u from the held readings (u_src: 0-2 accel x/y/z,
    3-5 gyro x/y/z per entry of u)."""
    u = np.empty(u_src.size)
    for j in range(u_src.size):
        k = u_src[j]
        u[j] = sin[0, k] if k < 3 else sin[1, k - 3]
    return u


@njit(cache=True, inline="always")
def predict_to(
    tab: tuple,  # type: ignore[type-arg]
    x: np.ndarray,
    P: np.ndarray,
    si: np.ndarray,
    sin: np.ndarray,
    target: int,
) -> tuple[int, np.ndarray, np.ndarray]:
    """(status, x, P) predicted from the state's stamp to ``target`` [ns] with the held inputs
    (zero-order hold), in equal steps of at most ``max_dt_s``; the belief itself when the stamp
    is not set or not before ``target`` (the core never predicts backwards)."""
    if si[0] == 0 or target <= si[1]:
        return OK, x, P
    fkind = tab[T_FKIND]
    ukf_prm = tab[T_UKF]
    mid = tab[T_MID]
    mprm = tab[T_MPRM]
    Qc = tab[T_QC]
    u = _input_vector(tab[T_USRC], sin)
    max_dt_s = tab[T_MAXDT]
    dt = (target - si[1]) * 1e-9
    steps = min(max(1, math.ceil(dt / max_dt_s - 1e-9)), MAX_PREDICT_STEPS)
    h = dt / steps
    for _ in range(steps):
        xn = np.empty(x.size)
        Pn = np.empty((P.shape[0], P.shape[0]))
        if fkind == FilterKind.EKF:
            st = ekf_predict(mid, mprm, Qc, x, P, u, h, xn, Pn)
        elif fkind == FilterKind.UKF:
            st = ukf_predict(
                mid, mprm, Qc, x, P, u, h, ukf_prm[0], ukf_prm[1], ukf_prm[2], tab[T_ITERS], xn, Pn
            )
        else:
            st = kf_predict_into(mprm, Qc, x, P, u, xn, Pn)
        if st != OK:
            return st, x, P
        x, P = xn, Pn
    return OK, x, P


@njit(cache=True, inline="always")
def _update(
    fkind: int,
    ukf_prm: np.ndarray,
    mid: int,
    iprm: np.ndarray,
    fprm: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    z: np.ndarray,
    R: np.ndarray,
    bits: int,
    gate: float,
    ox: np.ndarray,
    oP: np.ndarray,
    oy: np.ndarray,
    oS: np.ndarray,
    ou: np.ndarray,
) -> tuple[int, int, float, bool]:
    """One measurement update of the filter of kind ``fkind``: (status, components used, NIS,
    gated), the posterior (or the prior when nothing is applied) in ``ox``, ``oP``."""
    ndx = P.shape[0]
    if fkind == FilterKind.EKF:
        return ekf_update_into(mid, ndx, iprm, fprm, x, P, z, R, bits, gate, ox, oP, oy, oS, ou)
    if fkind == FilterKind.UKF:
        return ukf_update(
            mid, ndx, iprm, fprm, x, P, z, R, bits, gate, ukf_prm[0], ukf_prm[1], ukf_prm[2],
            ox, oP, oy, oS, ou,
        )  # fmt: skip
    return kf_update_into(iprm, fprm, x, P, z, R, bits, gate, ox, oP, oy, oS, ou)


@njit(cache=True, inline="always")
def _emit(
    x: np.ndarray,
    P: np.ndarray,
    si: np.ndarray,
    sin: np.ndarray,
    ox: np.ndarray,
    oP: np.ndarray,
    osi: np.ndarray,
    osin: np.ndarray,
) -> None:
    """Copy a kernel state into the output state."""
    for i in range(x.size):
        ox[i] = x[i]
    n = P.shape[0]
    for i in range(n):
        for j in range(n):
            oP[i, j] = P[i, j]
    for i in range(4):
        osi[i] = si[i]
    for i in range(2):
        for j in range(3):
            osin[i, j] = sin[i, j]


@njit(cache=True, inline="always")
def fuse_event(
    tab: tuple,  # type: ignore[type-arg]
    x: np.ndarray,
    P: np.ndarray,
    si: np.ndarray,
    sin: np.ndarray,
    t: int,
    k: int,
    z: np.ndarray,  # the event's values (a Range: range, beacon id, beacon position)
    cov: np.ndarray,  # the event's covariance (D, D) (a Range: its variance at [0, 0])
    bits: int,  # the event's mask
    mrow: int,  # its measurement-model row (-1: none, e.g. a range to an unknown beacon)
    pre: int,  # Pre code of a differential pose
    ox: np.ndarray,
    oP: np.ndarray,
    osi: np.ndarray,
    osin: np.ndarray,
    info: np.ndarray,
) -> tuple[int, int]:
    """Apply one event of stream ``k`` at stamp ``t`` [ns] to the kernel state; returns
    (status, outcome). A status other than OK is a prediction that failed numerically (the
    output state is then the input state)."""
    for j in range(info.size):
        info[j] = 0.0
    fkind = tab[T_FKIND]
    ukf_prm = tab[T_UKF]
    mid = tab[T_MID]
    needs = tab[T_NEEDS]
    s_role = tab[T_ROLE]
    s_rot = tab[T_ROT]
    s_size = tab[T_SIZE]
    s_noise_on = tab[T_NOISE_ON]
    s_noise = tab[T_NOISE]
    s_gate = tab[T_GATE]
    s_range = tab[T_RANGE]
    m_iprm = tab[T_IPRM]
    m_fprm = tab[T_FPRM]
    role = s_role[k]
    ready = inputs_ready(needs, si)
    if _is_input(role):
        finite, vec = body_input(role, s_rot[k], z)
        if not finite:
            _emit(x, P, si, sin, ox, oP, osi, osin)
            return OK, Outcome.UNUSABLE
        xn, Pn = x, P
        if ready:
            st, xn, Pn = predict_to(tab, x, P, si, sin, t)
            if st != OK:
                _emit(x, P, si, sin, ox, oP, osi, osin)
                return st, Outcome.APPLIED
        _emit(xn, Pn, si, sin, ox, oP, osi, osin)
        row = 0 if role == Role.ACCEL else 1
        for j in range(3):
            osin[row, j] = vec[j]
        osi[2 + row] = 1
        if ready or inputs_ready(needs, osi):
            osi[0] = 1
            osi[1] = t
        return OK, Outcome.APPLIED
    if not ready:
        _emit(x, P, si, sin, ox, oP, osi, osin)
        return OK, Outcome.WAITING
    if pre == Pre.HELD:
        _emit(x, P, si, sin, ox, oP, osi, osin)
        return OK, Outcome.APPLIED
    if pre == Pre.UNUSABLE:
        _emit(x, P, si, sin, ox, oP, osi, osin)
        return OK, Outcome.UNUSABLE
    if role == Role.MEASUREMENT:
        vs = s_size[k, 0]
        d = s_size[k, 1]
        zu = np.empty(vs)
        for j in range(vs):
            zu[j] = z[j]
        R = np.empty((d, d))
        if s_noise_on[k] == 1:
            for a in range(d):
                for b in range(d):
                    R[a, b] = s_noise[k, a, b]
        else:
            # a used component reported with a variance below MIN_VARIANCE (zero, or a tiny
            # positive one such as 1e-20, which would make S and P indefinite in floating
            # point) gets MIN_VARIANCE and loses its correlations: the update stays defined
            # and the value is still used
            for a in range(d):
                for b in range(d):
                    R[a, b] = cov[a, b]
            for a in range(d):
                if (bits >> a) & 1 and not cov[a, a] >= MIN_VARIANCE:
                    for b in range(d):
                        R[a, b] = 0.0
                        R[b, a] = 0.0
            for a in range(d):
                if (bits >> a) & 1 and not cov[a, a] >= MIN_VARIANCE:
                    R[a, a] = MIN_VARIANCE
        usable = True
    else:  # a range r = scale · d + bias, fused as z = (r − bias) / scale, σ² / scale²
        variance = s_range[k, 3] if s_range[k, 2] == 1.0 else cov[0, 0]
        scale = s_range[k, 0]
        zr = (z[0] - s_range[k, 1]) / scale
        usable = mrow >= 0 and math.isfinite(zr) and math.isfinite(variance)
        d = 1
        zu = np.empty(1)
        zu[0] = zr
        R = np.empty((1, 1))
        R[0, 0] = max(variance, MIN_VARIANCE) / (scale * scale)
        bits = -1
    if not usable:
        _emit(x, P, si, sin, ox, oP, osi, osin)
        return OK, Outcome.UNUSABLE
    st, xp, Pp = predict_to(tab, x, P, si, sin, t)
    if st != OK:
        _emit(x, P, si, sin, ox, oP, osi, osin)
        return st, Outcome.UNUSABLE
    _emit(xp, Pp, si, sin, ox, oP, osi, osin)  # the prior: kept unless the update applies
    if si[0] == 0 or t > si[1]:
        osi[0] = 1
        osi[1] = t
    ndx = P.shape[0]
    ux = np.empty(x.size)
    uP = np.empty((ndx, ndx))
    oy = np.empty(d)
    oS = np.empty((d, d))
    ou = np.empty(d, dtype=np.int64)
    st, m_used, nis, gated = _update(
        fkind, ukf_prm, mid, m_iprm[mrow], m_fprm[mrow], xp, Pp, zu, R, bits, s_gate[k],
        ux, uP, oy, oS, ou,
    )  # fmt: skip
    if st != OK or m_used == 0:
        return OK, Outcome.UNUSABLE
    info[0] = 1.0
    info[1] = nis
    info[5] = m_used
    if gated and role == Role.RANGE and s_range[k, 4] == 1.0:
        # Huber: R' = R + (d/c − 1) S so that S' = (d/c) S, d = √NIS, c = √gate
        w = math.sqrt(nis / s_gate[k])
        R2 = np.empty((1, 1))
        R2[0, 0] = R[0, 0] + (w - 1.0) * oS[0, 0]
        st, m_used, _nis2, gated = _update(
            fkind, ukf_prm, mid, m_iprm[mrow], m_fprm[mrow], xp, Pp, zu, R2, bits, math.inf,
            ux, uP, oy, oS, ou,
        )  # fmt: skip
        if st != OK or m_used == 0:
            return OK, Outcome.UNUSABLE
        info[2] = 1.0
    elif gated:
        info[4] = 1.0
        return OK, Outcome.GATED
    info[3] = 1.0
    for i in range(x.size):
        ox[i] = ux[i]
    for i in range(ndx):
        for j in range(ndx):
            oP[i, j] = uP[i, j]
    return OK, Outcome.APPLIED


@njit(cache=True, inline="always")
def _put_output(
    out_t: np.ndarray,
    out_x: np.ndarray,
    out_P: np.ndarray,
    n_out: int,
    t: int,
    x: np.ndarray,
    P: np.ndarray,
) -> int:
    out_t[n_out] = t
    for i in range(x.size):
        out_x[n_out, i] = x[i]
    n = P.shape[0]
    for i in range(n):
        for j in range(n):
            out_P[n_out, i, j] = P[i, j]
    return n_out + 1


@njit(cache=True, inline="always")
def sample_grid(
    tab: tuple,  # type: ignore[type-arg]
    x: np.ndarray,
    P: np.ndarray,
    si: np.ndarray,
    sin: np.ndarray,
    next_out: int,
    until: int,
    period_ns: int,
    predict_to_now: bool,
    out_t: np.ndarray,
    out_x: np.ndarray,
    out_P: np.ndarray,
    n_out: int,
) -> tuple[int, int, int]:
    """The output grid up to (not including) ``until``: at every grid time ``next_out`` before
    it, the belief predicted to that time (``predict_to_now``), or else the newest belief at
    its own stamp when it is newer than the last output. Returns (status, next grid time,
    outputs written)."""
    ready = inputs_ready(tab[T_NEEDS], si)
    while next_out < until:
        if predict_to_now:
            bx, bP = x, P
            if ready:
                st, bx, bP = predict_to(tab, x, P, si, sin, next_out)
                if st != OK:
                    return st, next_out, n_out
            n_out = _put_output(out_t, out_x, out_P, n_out, next_out, bx, bP)
        elif si[0] == 1 and (n_out == 0 or si[1] > out_t[n_out - 1]):
            n_out = _put_output(out_t, out_x, out_P, n_out, si[1], x, P)
        next_out += period_ns
    return OK, next_out, n_out


@njit(cache=True)
def first_ready_event(
    tab: tuple,  # type: ignore[type-arg]
    ev_stream: np.ndarray,
    ev_row: np.ndarray,
    ev_dup: np.ndarray,
    vals: np.ndarray,
) -> int:
    """Index of the first event after which the inputs are complete (as :func:`fuse_event`
    finds it going through the events in order); the number of events if never."""
    needs = tab[T_NEEDS]
    s_role = tab[T_ROLE]
    s_rot = tab[T_ROT]
    si = np.zeros(4, dtype=np.int64)
    if inputs_ready(needs, si):
        return 0
    for i in range(ev_stream.size):
        k = ev_stream[i]
        role = s_role[k]
        if ev_dup[i] or not _is_input(role):
            continue
        finite, _vec = body_input(role, s_rot[k], vals[ev_row[i]])
        if finite:
            si[2 if role == Role.ACCEL else 3] = 1
            if inputs_ready(needs, si):
                return i + 1
    return ev_stream.size


@njit(cache=True)
def run_events(
    tab: tuple,  # type: ignore[type-arg]
    x0: np.ndarray,
    P0: np.ndarray,
    ev_stamp: np.ndarray,
    ev_stream: np.ndarray,
    ev_dup: np.ndarray,
    ev_row: np.ndarray,
    ev_model: np.ndarray,
    ev_pre: np.ndarray,
    vals: np.ndarray,
    cov: np.ndarray,
    masks: np.ndarray,
    period_ns: int,
    predict_to_now: bool,
    out_t: np.ndarray,
    out_x: np.ndarray,
    out_P: np.ndarray,
    ev_outcome: np.ndarray,
    s_nis: np.ndarray,  # (S, 5) out: sum, count, last, down-weighted updates, last one's dof
    fin_x: np.ndarray,
    fin_P: np.ndarray,
    fin_si: np.ndarray,
    fin_sin: np.ndarray,
    fin_n: np.ndarray,  # out: fused, rejected
) -> tuple[int, int, int]:
    """:func:`fuse_event` over every event in order, from the belief (x0, P0) with nothing
    held, with the belief sampled on the output grid by :func:`sample_grid` (the first grid
    time is the first multiple of ``period_ns`` after the first stamp set). Returns (status,
    outputs written, index of the failing event or −1)."""
    ndx = P0.shape[0]
    xa = x0.copy()
    Pa = P0.copy()
    sia = np.zeros(4, dtype=np.int64)
    sina = np.zeros((2, 3))
    xb = np.empty(x0.size)
    Pb = np.empty((ndx, ndx))
    sib = np.zeros(4, dtype=np.int64)
    sinb = np.zeros((2, 3))
    info = np.zeros(INFO_SIZE)
    next_set = False
    next_out = 0
    n_out = 0
    fused = 0
    rejected = 0
    for i in range(ev_stamp.size):
        t = ev_stamp[i]
        k = ev_stream[i]
        if next_set:
            st, next_out, n_out = sample_grid(
                tab, xa, Pa, sia, sina, next_out, t, period_ns, predict_to_now, out_t, out_x,
                out_P, n_out,
            )  # fmt: skip
            if st != OK:
                return st, n_out, i
        if ev_dup[i]:
            ev_outcome[i] = Outcome.DUPLICATE
        else:
            r = ev_row[i]
            st, oc = fuse_event(
                tab, xa, Pa, sia, sina, t, k, vals[r], cov[r], masks[r], ev_model[i], ev_pre[i],
                xb, Pb, sib, sinb, info,
            )  # fmt: skip
            if st != OK:
                return st, n_out, i
            ev_outcome[i] = oc
            if info[0] == 1.0:
                s_nis[k, 0] += info[1]
                s_nis[k, 1] += 1.0
                s_nis[k, 2] = info[1]
                s_nis[k, 4] = info[5]
            s_nis[k, 3] += info[2]
            fused += int(info[3])
            rejected += int(info[4])
            xa, xb = xb, xa
            Pa, Pb = Pb, Pa
            sia, sib = sib, sia
            sina, sinb = sinb, sina
        if not next_set and sia[0] == 1:
            next_out = (sia[1] // period_ns + 1) * period_ns
            next_set = True
    if sia[0] == 1 and (n_out == 0 or sia[1] > out_t[n_out - 1]):
        n_out = _put_output(out_t, out_x, out_P, n_out, sia[1], xa, Pa)
    _emit(xa, Pa, sia, sina, fin_x, fin_P, fin_si, fin_sin)
    fin_n[0] = fused
    fin_n[1] = rejected
    return OK, n_out, -1


@njit(cache=True)
def track_poses(mid: int, ndx: int, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body position (K, 3) and orientation matrix (K, 3, 3) of every state of a track (the
    model's ``body_kinematics``, in one call)."""
    k = states.shape[0]
    pos = np.empty((k, 3))
    rot = np.empty((k, 3, 3))
    for i in range(k):
        p, R, _vb, _wb, _ab, _J = kinematics(mid, states[i].copy(), ndx)
        for a in range(3):
            pos[i, a] = p[a]
            for b in range(3):
                rot[i, a, b] = R[a, b]
    return pos, rot
