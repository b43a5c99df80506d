"""Measurement models of the five modalities: residuals and analytic Jacobians.

Every sensor ``s`` has an extrinsic ``T_body_sensor = (R_e, t_e)`` (``p_body = R_e p_s + t_e``),
a time offset ``τ`` (its sample stamped ``t_s`` is valid at ``t = t_s + τ`` on the reference
clock) and, for some modalities, an additive bias ``b``. With the body trajectory ``R, p`` and
its derivatives at ``t`` (``ω, α, α̇`` body frame; ``v, a, j`` world frame) and gravity ``g``
(world frame, e.g. ``(0, 0, -9.81)``), the predictions and residuals ``r = prediction - z`` are:

- ``pose3d``: ``p + R t_e`` and ``R R_e``; ``r = [p + R t_e - z_p, log(R_zᵀ R R_e)]``
  (in its own frame ``T_world_reference = (R_a, t_a)``: ``R_aᵀ(p + R t_e - t_a)``, ``R_aᵀ R R_e``)
- ``position``: ``r = p + R t_e - z_p`` (own frame: ``R_aᵀ(p + R t_e - t_a) - z_p``)
- ``gyro``: ``r = R_eᵀ ω + b - z``
- ``accel`` (specific force): ``r = R_eᵀ (Rᵀ(a - g) + [α]× t_e + [ω]×² t_e) + b - z``
- ``twist``: ``r = [R_eᵀ (Rᵀ v + ω × t_e) + b_v - z_v,  R_eᵀ ω + b_ω - z_ω]``

Jacobians are with respect to: the k control points of the sample's segment (rotation: right
perturbation, translation: additive; interleaved per control point: 3 rotation then 3
translation columns), the extrinsic rotation (``R_e ← R_e exp(δ)``), the lever arm, the time
offset (the time derivative of the prediction), the bias and the 2-DoF gravity direction
(``g = R_g exp([δ₁, δ₂, 0]) (0, 0, -|g|)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vind.calibration.series import Modality
from vind.calibration.trajectory import SplineTrajectory, TrajectoryEval
from vind.geometry import skew, so3_log, so3_right_jacobian_inverse

__all__ = ["Linearization", "ModelInput", "evaluate_model", "required_derivatives"]

FloatArray = NDArray[np.float64]

_EYE3 = np.eye(3)


def _T(M: FloatArray) -> FloatArray:
    return np.swapaxes(M, -1, -2)


def _mv(M: FloatArray, v: FloatArray) -> FloatArray:
    """Batched matrix–vector product ``M v`` for (..., 3, 3) and (..., 3)."""
    out: FloatArray = np.einsum("...ij,...j->...i", M, v)
    return out


@dataclass(frozen=True, eq=False)
class ModelInput:
    """One sensor's measurements in the form the models use.

    Attributes:
        modality: what is measured.
        z: (N, m) measured values (pose3d: position only, (N, 3); rotation in ``Rz``).
        Rz: (N, 3, 3) measured rotations (pose3d), else None.
    """

    modality: Modality
    z: FloatArray
    Rz: FloatArray | None = None


@dataclass(frozen=True, eq=False)
class Linearization:
    """Residuals of one sensor and (if requested) their Jacobians.

    Attributes:
        seg: (N,) segment of each sample.
        r: (N, d) residuals (prediction - measurement), unwhitened.
        J_spline: (N, d, 6k) with respect to the sample's k control points.
        J_rot, J_trans, J_offset, J_bias, J_gravity: (N, d, 3), (N, d, 3), (N, d, 1),
            (N, d, b), (N, d, 2); None where the modality does not depend on the parameter.
        J_world_rot, J_world_trans: (N, d, 3) with respect to the sensor's own world frame
            (right perturbation of R_a, additive on t_a), when it has one.
    """

    seg: NDArray[np.intp]
    r: FloatArray
    J_spline: FloatArray | None = None
    J_rot: FloatArray | None = None
    J_trans: FloatArray | None = None
    J_offset: FloatArray | None = None
    J_bias: FloatArray | None = None
    J_gravity: FloatArray | None = None
    J_world_rot: FloatArray | None = None
    J_world_trans: FloatArray | None = None


def required_derivatives(modality: Modality, jac: bool) -> tuple[int, int]:
    """``(deriv, jac)`` arguments of :meth:`SplineTrajectory.evaluate` for a modality."""
    base = {
        Modality.POSE3D: 0,
        Modality.POSITION: 0,
        Modality.GYRO: 1,
        Modality.TWIST: 1,
        Modality.ACCEL: 2,
    }[modality]
    if not jac:
        return base, -1
    return base + 1, base  # one more derivative for the time-offset Jacobian


def _spline_jacobian(
    J_rot_knots: FloatArray, M_trans: FloatArray | None, B: FloatArray | None, k: int
) -> FloatArray:
    """Interleave rotation (N, d, 3k) and translation (M_trans (N, d, 3) ⊗ weights (N, k))
    Jacobians into (N, d, 6k)."""
    N, d, _ = J_rot_knots.shape
    out = np.empty((N, d, k, 6))
    out[..., :3] = J_rot_knots.reshape(N, d, k, 3)
    if M_trans is None or B is None:
        out[..., 3:] = 0.0
    else:
        out[..., 3:] = M_trans[:, :, None, :] * B[:, None, :, None]
    return out.reshape(N, d, 6 * k)


def evaluate_model(
    inp: ModelInput,
    traj: SplineTrajectory,
    t_s: FloatArray,
    R_e: FloatArray,
    t_e: FloatArray,
    bias: FloatArray | None,
    R_g: FloatArray,
    gravity_m_s2: float,
    jac: bool,
    world: tuple[FloatArray, FloatArray] | None = None,
) -> Linearization:
    """Residuals (and Jacobians) of one sensor's samples.

    Args:
        inp: the measurements.
        traj: body trajectory.
        t_s: (N,) sample times on the reference clock (stamps + time offset), s.
        R_e, t_e: extrinsic T_body_sensor rotation (3, 3) and lever arm (3,) m.
        bias: additive bias (3 or 6) or None.
        R_g: gravity-direction rotation: g = R_g (0, 0, -gravity_m_s2).
        gravity_m_s2: gravity magnitude.
        jac: compute Jacobians.
        world: ``T_world_reference = (R_a, t_a)`` of a pose/position sensor that reports in its
            own frame (``p_z = R_aᵀ (p + R t_e - t_a)``, ``R_z = R_aᵀ R R_e``); None = the world.

    Returns:
        A :class:`Linearization`.
    """
    mod = inp.modality
    deriv, jd = required_derivatives(mod, jac)
    ev = traj.evaluate(t_s, deriv, jd)
    k = traj.order
    if mod is Modality.POSE3D:
        return _pose3d(inp, ev, R_e, t_e, world, jac, k)
    if mod is Modality.POSITION:
        return _position(inp, ev, R_e, t_e, world, jac, k)
    if mod is Modality.GYRO:
        return _gyro(inp, ev, R_e, bias, jac, k)
    if mod is Modality.ACCEL:
        return _accel(inp, ev, R_e, t_e, bias, R_g, gravity_m_s2, jac, k)
    return _twist(inp, ev, R_e, t_e, bias, jac, k)


def _pose3d(
    inp: ModelInput,
    ev: TrajectoryEval,
    R_e: FloatArray,
    t_e: FloatArray,
    world: tuple[FloatArray, FloatArray] | None,
    jac: bool,
    k: int,
) -> Linearization:
    assert inp.Rz is not None
    R = ev.R
    N = R.shape[0]
    R_a, t_a = world if world is not None else (_EYE3, np.zeros(3))
    x = ev.p + R @ t_e - t_a  # sensor position in the world frame, minus the frame's origin
    p_pred = x @ R_a  # R_aᵀ x, row-wise
    M = R_a.T @ (R @ R_e)  # predicted R_reference_sensor
    rR = so3_log(_T(inp.Rz) @ M, atol=None)
    r = np.concatenate([p_pred - inp.z, rR], axis=1)
    if not jac:
        return Linearization(ev.seg, r)
    assert ev.JR is not None and ev.v is not None and ev.w is not None
    JrInv = so3_right_jacobian_inverse(rR)
    G = JrInv @ R_e.T
    RaT_R = R_a.T @ R
    Jrk = np.concatenate([-(RaT_R @ skew(t_e)) @ ev.JR, G @ ev.JR], axis=1)
    Mt = np.zeros((N, 6, 3))
    Mt[:, :3, :] = R_a.T
    J_rot = np.zeros((N, 6, 3))
    J_rot[:, 3:, :] = JrInv
    J_trans = np.zeros((N, 6, 3))
    J_trans[:, :3, :] = RaT_R
    J_off = np.concatenate([(ev.v + _mv(R, np.cross(ev.w, t_e))) @ R_a, _mv(G, ev.w)], axis=1)
    J_wr = J_wt = None
    if world is not None:
        # R_a ← R_a exp(δ): exp(-δ) R_aᵀ x ≈ p + [p]× δ;  log(R_zᵀ exp(-δ) M) ≈ r - J_r⁻¹ Mᵀ δ
        J_wr = np.concatenate([skew(p_pred), -(JrInv @ _T(M))], axis=1)
        J_wt = np.zeros((N, 6, 3))
        J_wt[:, :3, :] = -R_a.T
    return Linearization(
        ev.seg,
        r,
        _spline_jacobian(Jrk, Mt, ev.Bp, k),
        J_rot=J_rot,
        J_trans=J_trans,
        J_offset=J_off[..., None],
        J_world_rot=J_wr,
        J_world_trans=J_wt,
    )


def _position(
    inp: ModelInput,
    ev: TrajectoryEval,
    R_e: FloatArray,
    t_e: FloatArray,
    world: tuple[FloatArray, FloatArray] | None,
    jac: bool,
    k: int,
) -> Linearization:
    R = ev.R
    N = R.shape[0]
    R_a, t_a = world if world is not None else (_EYE3, np.zeros(3))
    p_pred = (ev.p + R @ t_e - t_a) @ R_a
    r = p_pred - inp.z
    if not jac:
        return Linearization(ev.seg, r)
    assert ev.JR is not None and ev.v is not None and ev.w is not None
    RaT_R = R_a.T @ R
    Jrk = -(RaT_R @ skew(t_e)) @ ev.JR
    Mt = np.broadcast_to(R_a.T, (N, 3, 3))
    J_off = (ev.v + _mv(R, np.cross(ev.w, t_e))) @ R_a
    return Linearization(
        ev.seg,
        r,
        _spline_jacobian(Jrk, Mt, ev.Bp, k),
        J_trans=RaT_R,
        J_offset=J_off[..., None],
        J_world_rot=skew(p_pred) if world is not None else None,
        J_world_trans=np.broadcast_to(-R_a.T, (N, 3, 3)) if world is not None else None,
    )


def _gyro(
    inp: ModelInput,
    ev: TrajectoryEval,
    R_e: FloatArray,
    bias: FloatArray | None,
    jac: bool,
    k: int,
) -> Linearization:
    assert ev.w is not None
    ws = ev.w @ R_e  # R_eᵀ ω for each row
    r = ws - inp.z
    if bias is not None:
        r = r + bias
    if not jac:
        return Linearization(ev.seg, r)
    assert ev.Jw is not None and ev.alpha is not None
    N = r.shape[0]
    Jrk = R_e.T @ ev.Jw
    return Linearization(
        ev.seg,
        r,
        _spline_jacobian(Jrk, None, None, k),
        J_rot=skew(ws),
        J_offset=(ev.alpha @ R_e)[..., None],
        J_bias=np.broadcast_to(_EYE3, (N, 3, 3)) if bias is not None else None,
    )


def _accel(
    inp: ModelInput,
    ev: TrajectoryEval,
    R_e: FloatArray,
    t_e: FloatArray,
    bias: FloatArray | None,
    R_g: FloatArray,
    gravity_m_s2: float,
    jac: bool,
    k: int,
) -> Linearization:
    assert ev.a is not None and ev.w is not None and ev.alpha is not None
    R = ev.R
    g0 = np.array([0.0, 0.0, -gravity_m_s2])
    g = R_g @ g0
    fR = np.einsum("nji,nj->ni", R, ev.a - g)  # Rᵀ (a - g)
    w_te = np.cross(ev.w, t_e)
    fb = fR + np.cross(ev.alpha, t_e) + np.cross(ev.w, w_te)
    fs = fb @ R_e
    r = fs - inp.z
    if bias is not None:
        r = r + bias
    if not jac:
        return Linearization(ev.seg, r)
    assert ev.JR is not None and ev.Jw is not None and ev.Jalpha is not None
    assert ev.jerk is not None and ev.alpha_dot is not None
    N = r.shape[0]
    ReT = R_e.T
    S_te = skew(t_e)
    Sw = skew(ev.w)
    Jrk = ReT @ (skew(fR) @ ev.JR - S_te @ ev.Jalpha - (skew(w_te) + Sw @ S_te) @ ev.Jw)
    Mt = ReT @ _T(R)
    J_trans = ReT @ (skew(ev.alpha) + Sw @ Sw)
    fb_dot = (
        -np.cross(ev.w, fR)
        + np.einsum("nji,nj->ni", R, ev.jerk)
        + np.cross(ev.alpha_dot, t_e)
        + np.cross(ev.alpha, w_te)
        + np.cross(ev.w, np.cross(ev.alpha, t_e))
    )
    dg = -(R_g @ skew(g0))[:, :2]  # ∂g/∂δ (3, 2)
    J_grav = -(Mt @ dg)
    return Linearization(
        ev.seg,
        r,
        _spline_jacobian(Jrk, Mt, ev.Ba, k),
        J_rot=skew(fs),
        J_trans=J_trans,
        J_offset=(fb_dot @ R_e)[..., None],
        J_bias=np.broadcast_to(_EYE3, (N, 3, 3)) if bias is not None else None,
        J_gravity=J_grav,
    )


def _twist(
    inp: ModelInput,
    ev: TrajectoryEval,
    R_e: FloatArray,
    t_e: FloatArray,
    bias: FloatArray | None,
    jac: bool,
    k: int,
) -> Linearization:
    assert ev.v is not None and ev.w is not None
    R = ev.R
    vR = np.einsum("nji,nj->ni", R, ev.v)  # Rᵀ v
    vb = vR + np.cross(ev.w, t_e)
    vs = vb @ R_e
    ws = ev.w @ R_e
    r = np.concatenate([vs, ws], axis=1) - inp.z
    if bias is not None:
        r = r + bias
    if not jac:
        return Linearization(ev.seg, r)
    assert ev.JR is not None and ev.Jw is not None and ev.a is not None
    assert ev.alpha is not None
    N = r.shape[0]
    ReT = R_e.T
    Jrk = np.concatenate([ReT @ (skew(vR) @ ev.JR - skew(t_e) @ ev.Jw), ReT @ ev.Jw], axis=1)
    Mt = np.zeros((N, 6, 3))
    Mt[:, :3, :] = ReT @ _T(R)
    J_rot = np.concatenate([skew(vs), skew(ws)], axis=1)
    J_trans = np.zeros((N, 6, 3))
    J_trans[:, :3, :] = ReT @ skew(ev.w)
    v_dot = -np.cross(ev.w, vR) + np.einsum("nji,nj->ni", R, ev.a) + np.cross(ev.alpha, t_e)
    J_off = np.concatenate([v_dot @ R_e, ev.alpha @ R_e], axis=1)
    return Linearization(
        ev.seg,
        r,
        _spline_jacobian(Jrk, Mt, ev.Bv, k),
        J_rot=J_rot,
        J_trans=J_trans,
        J_offset=J_off[..., None],
        J_bias=np.broadcast_to(np.eye(6), (N, 6, 6)) if bias is not None else None,
    )
