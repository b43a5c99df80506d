"""One compiled pass of the fusion core over a whole, stamp-ordered event sequence (replay).

:meth:`vind.node.fusion.FusionCore.run_sequence` prepares flat arrays and calls
:func:`run_sequence` once; the kernel does exactly what ``FusionCore.push`` does per event
(the same filter kernels, called in the same order with the same arguments), without a Python
round trip per message. Its results are bit-identical to pushing the same events one by one;
``tests/unit/node/test_sequence.py`` holds it to that.

Array conventions (N events, S streams, M measurement models):

* events are given in the core's order, (stamp, stream, seq); ``ev_row`` points into the value
  and covariance tables (``vals`` (·, 7), ``cov`` (·, 6, 6)), so that no row is copied;
* a range event's row holds (range, variance) and its model row is its beacon's (-1: unknown);
* stream roles: ``ROLE_ACCEL``, ``ROLE_GYRO`` (inputs), ``ROLE_MEAS``, ``ROLE_RANGE``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vind.filters._kernels import ekf_predict, ekf_update_into, ukf_predict, ukf_update
from vind.models._kernels import OK, kinematics, mv

ROLE_ACCEL = 0
ROLE_GYRO = 1
ROLE_MEAS = 2
ROLE_RANGE = 3

FILTER_EKF = 0
FILTER_UKF = 1

# outcome codes (the order of vind.node.fusion.Outcome)
APPLIED = 0
GATED = 1
LATE = 2
WAITING = 3
UNUSABLE = 4
DUPLICATE = 5

MIN_VARIANCE = 1e-9  # = vind.node.fusion.MIN_VARIANCE

# what FusionCore._pose_events decided for an event of a differential/relative stream
PRE_NONE = 0  # fuse the row ev_row points at
PRE_HELD = 1  # a differential stream's first pose: applied, nothing fused
PRE_UNUSABLE = 2  # a differential pose at its predecessor's stamp


@njit(cache=True)
def _predict_to(
    fkind: int,
    ukf_prm: np.ndarray,
    pred_iters: int,
    mid: int,
    mprm: np.ndarray,
    Qc: np.ndarray,
    max_dt_s: float,
    x: np.ndarray,
    P: np.ndarray,
    stamp_set: bool,
    stamp: int,
    target: int,
    u_src: np.ndarray,
    accel: np.ndarray,
    gyro: np.ndarray,
) -> tuple[int, np.ndarray, np.ndarray]:
    """FusionCore._predict: (status, x, P) predicted from ``stamp`` to ``target`` with the
    latest inputs held (zero-order)."""
    if not stamp_set or target <= stamp:
        return OK, x, P
    u = _input_vector(u_src, accel, gyro)
    dt = (target - stamp) * 1e-9
    steps = max(1, math.ceil(dt / max_dt_s - 1e-9))
    h = dt / steps
    for _ in range(steps):
        xn = np.empty(x.size)
        Pn = np.empty((P.shape[0], P.shape[0]))
        if fkind == FILTER_EKF:
            st = ekf_predict(mid, mprm, Qc, x, P, u, h, xn, Pn)
        else:
            st = ukf_predict(
                mid, mprm, Qc, x, P, u, h, ukf_prm[0], ukf_prm[1], ukf_prm[2], pred_iters, xn, Pn
            )
        if st != OK:
            return st, x, P
        x, P = xn, Pn
    return OK, x, P


@njit(cache=True)
def _input_vector(u_src: np.ndarray, accel: np.ndarray, gyro: np.ndarray) -> np.ndarray:
    u = np.empty(u_src.size)
    for j in range(u_src.size):
        k = u_src[j]
        u[j] = accel[k] if k < 3 else gyro[k - 3]
    return u


@njit(cache=True)
def run_sequence(
    fkind: int,
    ukf_prm: np.ndarray,  # alpha, beta, kappa
    pred_iters: int,
    mid: int,
    ndx: int,
    mprm: np.ndarray,
    Qc: np.ndarray,
    u_src: np.ndarray,  # per model input: 0-2 accel x/y/z, 3-5 gyro x/y/z
    needs: np.ndarray,  # (needs accel, needs gyro) as 0/1
    max_dt_s: float,
    x0: np.ndarray,
    P0: np.ndarray,
    ev_stamp: np.ndarray,
    ev_stream: np.ndarray,
    ev_seq: np.ndarray,
    ev_row: np.ndarray,
    ev_model: np.ndarray,
    ev_pre: np.ndarray,
    vals: np.ndarray,
    cov: np.ndarray,
    masks: np.ndarray,
    s_role: np.ndarray,
    s_rot: np.ndarray,  # (S, 3, 3) inputs: R_body_sensor
    s_size: np.ndarray,  # (S, 2): value size, covariance dimension
    s_noise_on: np.ndarray,  # (S,) 0/1: configured noise replaces the message's
    s_noise: np.ndarray,  # (S, 6, 6)
    s_gate: np.ndarray,
    s_range: np.ndarray,  # (S, 5): scale, bias, has variance (0/1), variance, Huber (0/1)
    m_iprm: np.ndarray,
    m_fprm: np.ndarray,
    period_ns: int,
    predict_to_now: bool,
    out_t: np.ndarray,
    out_x: np.ndarray,
    out_P: np.ndarray,
    ev_outcome: np.ndarray,
    s_nis: np.ndarray,  # (S, 4) out: sum, count, last, down-weighted (Huber) updates
    fin_x: np.ndarray,
    fin_P: np.ndarray,
    fin_in: np.ndarray,  # (2, 3) out: latest accel, gyro
    fin_i: np.ndarray,  # out: stamp set, stamp, have accel, have gyro, fused, rejected
) -> tuple[int, int, int]:
    """Fuse every event; returns (status, outputs written, index of the failing event).

    ``fkind`` is a plain argument, not a numba literal: a literal specialisation per filter
    halved the cold compile but ran the pass about 1.5 times slower (measured on bag 1)."""
    x = x0
    P = P0
    stamp_set = False
    stamp = 0
    have_a = False
    have_w = False
    accel = np.zeros(3)
    gyro = np.zeros(3)
    need_a = needs[0] == 1
    need_w = needs[1] == 1
    next_set = False
    next_out = 0
    n_out = 0
    fused = 0
    rejected = 0
    n = ev_stamp.size
    for i in range(n):
        t = ev_stamp[i]
        k = ev_stream[i]
        ready = (not need_a or have_a) and (not need_w or have_w)
        if next_set:
            while next_out < t:
                if predict_to_now:
                    bx, bP = x, P
                    if ready:
                        st, bx, bP = _predict_to(
                            fkind, ukf_prm, pred_iters, mid, mprm, Qc, max_dt_s, x, P,
                            stamp_set, stamp, next_out, u_src, accel, gyro,
                        )  # fmt: skip
                        if st != OK:
                            return st, n_out, i
                    out_t[n_out] = next_out
                    out_x[n_out] = bx
                    out_P[n_out] = bP
                    n_out += 1
                elif stamp_set and (n_out == 0 or stamp > out_t[n_out - 1]):
                    out_t[n_out] = stamp
                    out_x[n_out] = x
                    out_P[n_out] = P
                    n_out += 1
                next_out += period_ns
        if i > 0 and t == ev_stamp[i - 1] and k == ev_stream[i - 1] and ev_seq[i] == ev_seq[i - 1]:
            ev_outcome[i] = DUPLICATE
        else:
            role = s_role[k]
            r = ev_row[i]
            if role in (ROLE_ACCEL, ROLE_GYRO):
                v = np.empty(3)
                off = 0 if role == ROLE_ACCEL else 3
                for j in range(3):
                    v[j] = vals[r, off + j]
                vec = mv(s_rot[k], v)
                finite = True
                for j in range(3):
                    if not math.isfinite(vec[j]):
                        finite = False
                if not finite:
                    ev_outcome[i] = UNUSABLE
                else:
                    if ready:
                        st, x, P = _predict_to(
                            fkind, ukf_prm, pred_iters, mid, mprm, Qc, max_dt_s, x, P,
                            stamp_set, stamp, t, u_src, accel, gyro,
                        )  # fmt: skip
                        if st != OK:
                            return st, n_out, i
                    if role == ROLE_ACCEL:
                        accel = vec
                        have_a = True
                    else:
                        gyro = vec
                        have_w = True
                    if ready or ((not need_a or have_a) and (not need_w or have_w)):
                        stamp = t
                        stamp_set = True
                    ev_outcome[i] = APPLIED
            elif not ready:
                ev_outcome[i] = WAITING
            elif ev_pre[i] == PRE_HELD:
                ev_outcome[i] = APPLIED
            elif ev_pre[i] == PRE_UNUSABLE:
                ev_outcome[i] = UNUSABLE
            else:
                if role == ROLE_MEAS:
                    vs = s_size[k, 0]
                    d = s_size[k, 1]
                    z = np.empty(vs)
                    for j in range(vs):
                        z[j] = vals[r, j]
                    R = np.empty((d, d))
                    bits = masks[r]
                    if s_noise_on[k] == 1:
                        for a in range(d):
                            for b in range(d):
                                R[a, b] = s_noise[k, a, b]
                    else:  # FusionCore._floored
                        for a in range(d):
                            for b in range(d):
                                R[a, b] = cov[r, a, b]
                        for a in range(d):
                            if (bits >> a) & 1 and not cov[r, a, a] > 0.0:
                                for b in range(d):
                                    R[a, b] = 0.0
                                    R[b, a] = 0.0
                        for a in range(d):
                            if (bits >> a) & 1 and not cov[r, a, a] > 0.0:
                                R[a, a] = MIN_VARIANCE
                    usable = True
                else:  # range
                    mrow = ev_model[i]
                    variance = s_range[k, 3] if s_range[k, 2] == 1.0 else vals[r, 1]
                    scale = s_range[k, 0]
                    zr = (vals[r, 0] - s_range[k, 1]) / scale
                    usable = mrow >= 0 and math.isfinite(zr) and math.isfinite(variance)
                    d = 1
                    z = np.empty(1)
                    z[0] = zr
                    R = np.empty((1, 1))
                    R[0, 0] = max(variance, MIN_VARIANCE) / (scale * scale)
                    bits = -1
                if not usable:
                    ev_outcome[i] = UNUSABLE
                else:
                    st, xp, Pp = _predict_to(
                        fkind, ukf_prm, pred_iters, mid, mprm, Qc, max_dt_s, x, P,
                        stamp_set, stamp, t, u_src, accel, gyro,
                    )  # fmt: skip
                    if st != OK:
                        return st, n_out, i
                    if not stamp_set or t > stamp:
                        stamp = t
                        stamp_set = True
                    mrow = ev_model[i]
                    ox = np.empty(x.size)
                    oP = np.empty((ndx, ndx))
                    oy = np.empty(d)
                    oS = np.empty((d, d))
                    ou = np.empty(d, dtype=np.int64)
                    if fkind == FILTER_EKF:
                        st, m_used, nis, gated = ekf_update_into(
                            mid, ndx, m_iprm[mrow], m_fprm[mrow], xp, Pp, z, R, bits,
                            s_gate[k], ox, oP, oy, oS, ou,
                        )  # fmt: skip
                    else:
                        st, m_used, nis, gated = ukf_update(
                            mid, ndx, m_iprm[mrow], m_fprm[mrow], xp, Pp, z, R, bits,
                            s_gate[k], ukf_prm[0], ukf_prm[1], ukf_prm[2], ox, oP, oy, oS, ou,
                        )  # fmt: skip
                    x, P = xp, Pp
                    if st != OK or m_used == 0:
                        ev_outcome[i] = UNUSABLE
                    else:
                        s_nis[k, 0] += nis
                        s_nis[k, 1] += 1.0
                        s_nis[k, 2] = nis
                        if gated and role == ROLE_RANGE and s_range[k, 4] == 1.0:
                            # Huber (FusionCore._apply_range): R' = R + (d/c − 1) S
                            w = math.sqrt(nis / s_gate[k])
                            R2 = np.empty((1, 1))
                            R2[0, 0] = R[0, 0] + (w - 1.0) * oS[0, 0]
                            if fkind == FILTER_EKF:
                                st, m_used, _nis2, gated = ekf_update_into(
                                    mid, ndx, m_iprm[mrow], m_fprm[mrow], xp, Pp, z, R2, bits,
                                    math.inf, ox, oP, oy, oS, ou,
                                )  # fmt: skip
                            else:
                                st, m_used, _nis2, gated = ukf_update(
                                    mid, ndx, m_iprm[mrow], m_fprm[mrow], xp, Pp, z, R2, bits,
                                    math.inf, ukf_prm[0], ukf_prm[1], ukf_prm[2], ox, oP, oy,
                                    oS, ou,
                                )  # fmt: skip
                            if st != OK or m_used == 0:
                                ev_outcome[i] = UNUSABLE
                            else:
                                s_nis[k, 3] += 1.0
                                fused += 1
                                x, P = ox, oP
                                ev_outcome[i] = APPLIED
                        elif gated:
                            rejected += 1
                            ev_outcome[i] = GATED
                        else:
                            fused += 1
                            x, P = ox, oP
                            ev_outcome[i] = APPLIED
        if not next_set and stamp_set:
            next_out = (stamp // period_ns + 1) * period_ns
            next_set = True
    if stamp_set and (n_out == 0 or stamp > out_t[n_out - 1]):
        out_t[n_out] = stamp
        out_x[n_out] = x
        out_P[n_out] = P
        n_out += 1
    fin_x[:] = x
    fin_P[:, :] = P
    for j in range(3):
        fin_in[0, j] = accel[j]
        fin_in[1, j] = gyro[j]
    fin_i[0] = 1 if stamp_set else 0
    fin_i[1] = stamp
    fin_i[2] = 1 if have_a else 0
    fin_i[3] = 1 if have_w else 0
    fin_i[4] = fused
    fin_i[5] = rejected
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
