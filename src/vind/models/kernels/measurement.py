"""Measurement-model kernels: the components used, the residual and its Jacobian by kind, the
noise of the used components (see :mod:`vind.models.kernels`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vind.models.kernels.base import (
    FP_BEACON,
    FP_GRAVITY,
    FP_R_BS,
    FP_RANGE_BIAS,
    FP_RANGE_SCALE,
    FP_T_BS,
    FP_YAW_OFFSET,
    IP_DIM,
    IP_GRAVITY_REMOVED,
    IP_IS3D,
    IP_KIND,
    IP_MASK,
    IP_NX,
    IP_RANGE_BIAS_DX,
    IP_RANGE_BIAS_X,
    IP_RANGE_SCALE_DX,
    IP_RANGE_SCALE_X,
    IP_YAW_OFFSET_DX,
    IP_YAW_OFFSET_X,
    K_A,
    K_P,
    K_SIZE,
    K_TH,
    K_V,
    K_W,
    MEAS_ACCEL,
    MEAS_LINEAR,
    MEAS_POSE,
    MEAS_RANGE,
    MEAS_TWIST,
    cross,
    dot,
    lin2,
    lin3,
    matrix_from_quat,
    mlin2,
    mm,
    mtm,
    mtv,
    mv,
    put,
    rot_z,
    skew,
    so3_jl_inv,
    so3_log,
    unflatten,
    vscale,
    wrap,
)
from vind.models.kernels.motion import (
    kinematics,
)

# ---------------------------------------------------------------------------------------------
# measurement models


@njit(cache=True)
def _component_index3(is3d: int, i: int) -> int:
    """Index in the 6-component 3D layout of component i of the message."""
    if is3d == 1:
        return i
    if i == 2:
        return 5  # 2D: (x, y, yaw) → (x, y, ·, ·, ·, yaw)
    return i


@njit(cache=True)
def meas_select(iprm: np.ndarray, z: np.ndarray, R: np.ndarray, mask_bits: int) -> np.ndarray:
    """Message components used: in the mask and with finite value and covariance row."""
    kind = iprm[IP_KIND]
    dim = iprm[IP_DIM]
    bits = mask_bits & iprm[IP_MASK]
    cand = np.zeros(dim, dtype=np.bool_)
    q_ok = True
    if kind == MEAS_POSE and iprm[IP_IS3D] == 1:
        for k in range(3, 7):
            if not np.isfinite(z[k]):
                q_ok = False
    for i in range(dim):
        if (bits >> i) & 1 == 0:
            continue
        if kind == MEAS_POSE and iprm[IP_IS3D] == 1 and i >= 3:
            ok = q_ok
        else:
            ok = bool(np.isfinite(z[i]))
        cand[i] = ok
    n = 0
    used = np.empty(dim, dtype=np.int64)
    for i in range(dim):
        if not cand[i]:
            continue
        ok = True
        for j in range(dim):
            if cand[j] and not np.isfinite(R[i, j]):
                ok = False
        if ok:
            used[n] = i
            n += 1
    return used[:n].copy()


@njit(cache=True)
def meas_residual(
    mid: int,
    ndx: int,
    iprm: np.ndarray,
    fprm: np.ndarray,
    x: np.ndarray,
    z: np.ndarray,
    used: np.ndarray,
    want_H: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """Innovation y = z ⊟ h(x) on the used components and H = −∂y/∂δx (y ≈ y₀ − H δx)."""
    kind = iprm[IP_KIND]
    m = used.size
    y = np.empty(m)
    if kind == MEAS_LINEAR:
        nx = iprm[IP_NX]
        Hl = unflatten(fprm, int(0), iprm[IP_DIM], nx)  # noqa: UP018, RUF046
        hx = mv(Hl, x)  # h = H x
        H = np.zeros((m, ndx)) if want_H else np.empty((0, 0))
        for r in range(m):
            y[r] = z[used[r]] - hx[used[r]]
            if want_H:
                put(H[r], Hl[used[r]])
        return y, H
    p, Rwb, vb, wb, ab, J = kinematics(mid, x, ndx)
    Rbs = unflatten(fprm, int(FP_R_BS), int(3), int(3))  # noqa: UP018, RUF046
    t = fprm[FP_T_BS : FP_T_BS + 3].copy()
    is3d = iprm[IP_IS3D]
    e = np.zeros(6)  # full residual in the 3D component layout
    D = np.zeros((6, K_SIZE))  # −∂e/∂k on the kinematic quantities (k = p, δθ, v, ω, a)
    if kind == MEAS_RANGE:
        d = lin3(p, 1.0, mv(Rwb, t), 1.0, fprm[FP_BEACON : FP_BEACON + 3], -1.0)
        rng = math.sqrt(dot(d, d))
        si = iprm[IP_RANGE_SCALE_X]
        bi = iprm[IP_RANGE_BIAS_X]
        estimated = si >= 0 or bi >= 0 or fprm[FP_RANGE_SCALE] != 1.0 or fprm[FP_RANGE_BIAS] != 0.0
        sc = 1.0
        if estimated:  # h = s ‖p + R t − b‖ + bias, s and bias states or fixed values
            sc = x[si] if si >= 0 else fprm[FP_RANGE_SCALE]
            bias = x[bi] if bi >= 0 else fprm[FP_RANGE_BIAS]
            e[0] = z[0] - (sc * rng + bias)
        else:
            e[0] = z[0] - rng  # h = ‖p + R t − b‖
        uvec = vscale(d, sc / max(rng, 1e-12))
        G = mm(Rwb, skew(vscale(t, -1.0)))
        gu = mtv(G, uvec)
        for j in range(3):
            D[0, K_P + j] = uvec[j]
            D[0, K_TH + j] = gu[j]
        y[0] = e[0]
        D1 = np.zeros((1, K_SIZE))
        put(D1[0], D[0])
        H = mm(D1, J) if want_H else np.empty((0, 0))
        if want_H and estimated:
            if si >= 0:
                H[0, iprm[IP_RANGE_SCALE_DX]] += rng  # ∂h/∂s = ‖·‖
            if bi >= 0:
                H[0, iprm[IP_RANGE_BIAS_DX]] += 1.0  # ∂h/∂bias = 1
        return y, H
    RbsT = np.ascontiguousarray(Rbs.T)
    # ∂e/∂ψ_off of an estimated heading-reference offset (3D component layout); zero otherwise
    e_off = np.zeros(6)
    if kind == MEAS_POSE:
        # without H (a UKF's sigma points) only e is computed: D and the Jacobians feed H alone
        ps = lin2(p, 1.0, mv(Rwb, t), 1.0)  # p_sensor = p + R_wb t_bs
        for i in range(3):
            e[i] = (z[i] if (is3d == 1 or i < 2) else 0.0) - ps[i]
        if want_H:
            G = mm(Rwb, skew(vscale(t, -1.0)))  # ∂p_sensor/∂δθ
            for i in range(3):
                D[i, K_P + i] = 1.0
                for j in range(3):
                    D[i, K_TH + j] = G[i, j]
        need_rot = False
        for r in range(m):
            if used[r] >= (3 if is3d == 1 else 2):
                need_rot = True
        Rws = mm(Rwb, Rbs)
        # the sensor's heading reference is the world turned by ψ_off about z: it reads
        # R_z(−ψ_off) R_ws (a magnetometer's north against the filter's east, say)
        oi = iprm[IP_YAW_OFFSET_X]
        off = x[oi] if oi >= 0 else fprm[FP_YAW_OFFSET]
        if need_rot and off != 0.0:
            Rws = mm(rot_z(-off), Rws)
        if not need_rot:
            pass  # position only: the orientation rows are never selected
        elif is3d == 1:
            Rz = matrix_from_quat(z[3:7])
            phi = so3_log(mtm(Rws, Rz))  # y_rot = Log(R_hᵀ R_z), sensor frame
            put(e[3:6], phi)
            if want_H:
                Jinv = so3_jl_inv(phi)
                A = mm(Jinv, RbsT)  # H_rot = J_l⁻¹(y) R_bsᵀ
                for i in range(3):
                    for j in range(3):
                        D[3 + i, K_TH + j] = A[i, j]
                if oi >= 0:  # R_h(ψ + ε) = R_h Exp(−R_hᵀ e_z ε): ∂y/∂ε = J_l⁻¹(y) R_hᵀ e_z
                    a = mv(Jinv, np.ascontiguousarray(Rws[2, :]))
                    for i in range(3):
                        e_off[3 + i] = a[i]
        else:
            r00 = Rws[0, 0]
            r10 = Rws[1, 0]
            den = r00 * r00 + r10 * r10
            e[5] = wrap(z[2] - math.atan2(r10, r00))  # y_yaw = wrap(z − yaw(R_ws) + ψ_off)
            e_off[5] = 1.0
            if want_H:
                # ∂yaw/∂δθ_s from R_ws Exp(δθ_s), δθ_s = R_bsᵀ δθ
                gvec = np.empty(3)
                for k in range(3):
                    ek = np.zeros(3)
                    ek[k] = 1.0
                    M = mm(Rws, skew(ek))
                    gvec[k] = (r00 * M[1, 0] - r10 * M[0, 0]) / den
                gb = mv(Rbs, gvec)
                for j in range(3):
                    D[5, K_TH + j] = gb[j]
    elif kind == MEAS_TWIST:
        vs = mv(RbsT, lin2(vb, 1.0, cross(wb, t), 1.0))  # v_s = R_bsᵀ (v_b + ω × t)
        ws = mv(RbsT, wb)  # ω_s = R_bsᵀ ω
        A = mm(RbsT, skew(vscale(t, -1.0)))
        for i in range(3):
            for j in range(3):
                D[i, K_V + j] = RbsT[i, j]
                D[i, K_W + j] = A[i, j]
                D[3 + i, K_W + j] = RbsT[i, j]
        for i in range(3):
            e[i] = vs[i]
            e[3 + i] = ws[i]
        for i in range(6):
            e[i] = -e[i]
        if is3d == 1:
            for i in range(6):
                e[i] += z[i]
        else:
            e[0] += z[0]
            e[1] += z[1]
            e[5] += z[2]
    elif kind == MEAS_ACCEL:
        wt = cross(wb, t)
        ac = lin2(
            ab, 1.0, cross(wb, wt), 1.0
        )  # a_sensor_origin = a + ω × (ω × t) (no angular acceleration)
        Gw = mlin2(skew(wt), -1.0, mm(skew(wb), skew(t)), -1.0)  # ∂(ω × (ω × t))/∂ω
        B = np.zeros((3, 3))
        if iprm[IP_GRAVITY_REMOVED] == 0:
            g_w = np.zeros(3)
            g_w[2] = -fprm[FP_GRAVITY]
            gb = mtv(Rwb, g_w)
            ac = lin2(ac, 1.0, gb, -1.0)  # specific force f = a − R_wbᵀ g_w
            B = skew(vscale(gb, -1.0))  # ∂(−R_wbᵀ g_w)/∂δθ
        As = mv(RbsT, ac)
        A1 = mm(RbsT, Gw)
        A2 = mm(RbsT, B)
        for i in range(3):
            e[i] = -As[i]
            for j in range(3):
                D[i, K_A + j] = RbsT[i, j]
                D[i, K_W + j] = A1[i, j]
                D[i, K_TH + j] = A2[i, j]
        if is3d == 1:
            for i in range(3):
                e[i] += z[i]
        else:
            e[0] += z[0]
            e[1] += z[1]
    H = np.zeros((m, ndx)) if want_H else np.empty((0, 0))
    if want_H:
        Dsel = np.zeros((m, K_SIZE))
        for r in range(m):
            put(Dsel[r], D[_component_index3(is3d, used[r])])
        H = mm(Dsel, J)
        od = iprm[IP_YAW_OFFSET_DX]
        if kind == MEAS_POSE and iprm[IP_YAW_OFFSET_X] >= 0:
            for r in range(m):
                H[r, od] -= e_off[_component_index3(is3d, used[r])]  # H = −∂y/∂δx
    for r in range(m):
        y[r] = e[_component_index3(is3d, used[r])]
    return y, H


@njit(cache=True)
def meas_noise(R: np.ndarray, used: np.ndarray) -> np.ndarray:
    """R reduced to the used components (symmetrised)."""
    m = used.size
    Ru = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            Ru[i, j] = 0.5 * (R[used[i], used[j]] + R[used[j], used[i]])
    return Ru
