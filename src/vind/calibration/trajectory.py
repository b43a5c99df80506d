"""The body trajectory: a cumulative B-spline on SO(3) beside a B-spline in R³.

Orientation (Sommer et al. 2020, "Efficient derivative computation for cumulative B-splines on
Lie groups"), on segment ``i`` with control rotations ``R_i … R_{i+k-1}``::

    R(t) = R_i · Π_{j=1}^{k-1} A_j,    A_j = exp(λ_j(u) d_j),    d_j = log(R_{i+j-1}ᵀ R_{i+j})

Position ``p(t) = Σ_s B_s(u) p_{i+s}`` (world frame). The body angular velocity
(``Rᵀ Ṙ = [ω]×``) and its derivatives follow from the recursion over ``j``::

    ω⁽ʲ⁺¹⁾ = A_jᵀ ω⁽ʲ⁾ + λ̇_j d_j
    α⁽ʲ⁺¹⁾ = A_jᵀ α⁽ʲ⁾ + λ̈_j d_j + [ω⁽ʲ⁺¹⁾]× λ̇_j d_j
    α̇⁽ʲ⁺¹⁾ = A_jᵀ α̇⁽ʲ⁾ - [λ̇_j d_j]× A_jᵀ α⁽ʲ⁾ + λ⃛_j d_j + [α⁽ʲ⁺¹⁾]× λ̇_j d_j + [ω⁽ʲ⁺¹⁾]× λ̈_j d_j

starting from zero. Jacobians with respect to the control points are carried through the same
recursion in forward mode (the tangent-space chain rule that Sommer et al. unroll by hand), with
the perturbations ``R_m ← R_m exp(δ_m)`` (right, local) and ``p_m ← p_m + δp_m``; rotations'
Jacobians are with respect to the right perturbation of ``R(t)``: ``R(t) exp(J_R δ)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.calibration._kernels import so3_spline
from vind.calibration.bspline import (
    UniformGrid,
    basis_matrix,
    cumulative_basis_matrix,
    polynomial_weights,
)
from vind.errors import CalibrationError
from vind.geometry import (
    skew,
    so3_exp,
    so3_left_jacobian_inverse,
    so3_log,
    so3_right_jacobian,
    so3_right_jacobian_inverse,
)

__all__ = ["SplineTrajectory", "TrajectoryEval"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Parameters per control point in the solver's vector: rotation δ (3) then translation δp (3).
PARAMS_PER_CONTROL = 6


def _T(M: FloatArray) -> FloatArray:
    return np.swapaxes(M, -1, -2)


@dataclass(frozen=True, eq=False)
class TrajectoryEval:
    """The trajectory and its derivatives at N times, with optional Jacobians.

    Values are ``None`` when not requested. Jacobians are with respect to the k control points
    ``seg … seg + k - 1`` of each time: rotation ones are (N, 3, 3k) with block m the
    right-perturbation of control rotation ``seg + m``; translation ones are (N, k) scalar
    weights (the Jacobian block is weight × I₃).

    Attributes:
        seg: (N,) segment index.
        R: (N, 3, 3) R_world_body.
        p, v, a, jerk: (N, 3) position and its derivatives in the world frame (m, m/s, ...).
        w, alpha, alpha_dot: (N, 3) body angular velocity (rad/s) and its derivatives, body frame.
        JR, Jw, Jalpha: (N, 3, 3k) Jacobians of the right tangent of R, of ω and of α.
        Bp, Bv, Ba: (N, k) weights of the control positions in p, v and a.
    """

    seg: IntArray
    R: FloatArray
    p: FloatArray
    v: FloatArray | None = None
    a: FloatArray | None = None
    jerk: FloatArray | None = None
    w: FloatArray | None = None
    alpha: FloatArray | None = None
    alpha_dot: FloatArray | None = None
    JR: FloatArray | None = None
    Jw: FloatArray | None = None
    Jalpha: FloatArray | None = None
    Bp: FloatArray | None = None
    Bv: FloatArray | None = None
    Ba: FloatArray | None = None


@dataclass(frozen=True, eq=False)
class SplineTrajectory:
    """Body pose trajectory ``T_world_body(t)`` as a split SO(3) × R³ uniform B-spline.

    Attributes:
        grid: time layout (start, knot spacing, segments, order).
        R_ctrl: (n_control, 3, 3) control rotations.
        p_ctrl: (n_control, 3) control positions (m).
    """

    grid: UniformGrid
    R_ctrl: FloatArray
    p_ctrl: FloatArray
    _d: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = self.grid.n_control
        if self.R_ctrl.shape != (n, 3, 3) or self.p_ctrl.shape != (n, 3):
            raise CalibrationError(
                f"spline control points: expected ({n}, 3, 3) rotations and ({n}, 3) positions, "
                f"got {self.R_ctrl.shape} and {self.p_ctrl.shape}"
            )
        d = so3_log(_T(self.R_ctrl[:-1]) @ self.R_ctrl[1:], atol=None)
        object.__setattr__(self, "_d", d)

    @property
    def order(self) -> int:
        return self.grid.order

    @property
    def n_params(self) -> int:
        """Length of the solver's spline parameter vector (6 per control point)."""
        return PARAMS_PER_CONTROL * self.grid.n_control

    def retract(self, delta: FloatArray) -> SplineTrajectory:
        """Control points moved by ``delta`` (n_control·6,): ``R ← R exp(δ)``, ``p ← p + δp``."""
        dd = delta.reshape(-1, PARAMS_PER_CONTROL)
        return SplineTrajectory(
            self.grid, self.R_ctrl @ so3_exp(dd[:, :3]), self.p_ctrl + dd[:, 3:]
        )

    def _knot_jacobians(self) -> tuple[FloatArray, FloatArray]:
        """``-J_l⁻¹(d_i)`` and ``J_r⁻¹(d_i)`` of every control pair (computed once)."""
        cached: tuple[FloatArray, FloatArray] | None = self.__dict__.get("_dadb")
        if cached is None:
            cached = (
                np.ascontiguousarray(-so3_left_jacobian_inverse(self._d)),
                np.ascontiguousarray(so3_right_jacobian_inverse(self._d)),
            )
            object.__setattr__(self, "_dadb", cached)
        return cached

    def evaluate(self, t_s: ArrayLike, deriv: int = 0, jac: int = -1) -> TrajectoryEval:
        """Trajectory at times ``t_s`` (reference clock, s); the compiled form of
        :meth:`evaluate_reference` (same arguments and results).
        """
        if not 0 <= deriv <= 3 or not -1 <= jac <= min(deriv, 2):
            raise CalibrationError(
                f"trajectory evaluation: expected 0 ≤ deriv ≤ 3 and -1 ≤ jac ≤ min(deriv, 2), "
                f"got deriv={deriv}, jac={jac}"
            )
        grid = self.grid
        k = grid.order
        t = np.asarray(t_s, dtype=np.float64).reshape(-1)
        N = t.shape[0]
        seg, u = grid.locate(t)
        Mc = cumulative_basis_matrix(k)
        lam = np.stack([polynomial_weights(Mc, u, q, grid.dt_s) for q in range(deriv + 1)])
        if jac >= 0:
            Da, Db = self._knot_jacobians()
        else:
            Da = Db = np.zeros((1, 3, 3))
        R = np.empty((N, 3, 3))
        w = np.empty((N, 3)) if deriv >= 1 else np.zeros((1, 3))
        al = np.empty((N, 3)) if deriv >= 2 else np.zeros((1, 3))
        ad = np.empty((N, 3)) if deriv >= 3 else np.zeros((1, 3))
        JR = np.empty((N, 3, 3 * k)) if jac >= 0 else np.zeros((1, 3, 3 * k))
        Jw = np.empty((N, 3, 3 * k)) if jac >= 1 else np.zeros((1, 3, 3 * k))
        Ja = np.empty((N, 3, 3 * k)) if jac >= 2 else np.zeros((1, 3, 3 * k))
        so3_spline(self.R_ctrl, self._d, Da, Db, seg, lam, deriv, jac, R, w, al, ad, JR, Jw, Ja)
        idx = seg[:, None] + np.arange(k)[None, :]
        M = basis_matrix(k)
        pc = self.p_ctrl[idx]
        B = [polynomial_weights(M, u, q, grid.dt_s) for q in range(deriv + 1)]
        pos = [np.einsum("nk,nkc->nc", Bq, pc) for Bq in B]
        return TrajectoryEval(
            seg=seg,
            R=R,
            p=pos[0],
            v=pos[1] if deriv >= 1 else None,
            a=pos[2] if deriv >= 2 else None,
            jerk=pos[3] if deriv >= 3 else None,
            w=w if deriv >= 1 else None,
            alpha=al if deriv >= 2 else None,
            alpha_dot=ad if deriv >= 3 else None,
            JR=JR if jac >= 0 else None,
            Jw=Jw if jac >= 1 else None,
            Jalpha=Ja if jac >= 2 else None,
            Bp=B[0] if jac >= 0 else None,
            Bv=B[1] if jac >= 1 else None,
            Ba=B[2] if jac >= 2 else None,
        )

    def evaluate_reference(self, t_s: ArrayLike, deriv: int = 0, jac: int = -1) -> TrajectoryEval:
        """Trajectory at times ``t_s`` (reference clock, s), in plain numpy.

        Args:
            t_s: (N,) times; outside the domain the end segments extrapolate.
            deriv: highest time derivative of the values: 0 (R, p), 1 (+ω, v), 2 (+α, a),
                3 (+α̇, jerk).
            jac: highest derivative whose Jacobian is wanted (-1 none, 0 R/p, 1 ω/v, 2 α/a);
                at most ``min(deriv, 2)``.

        Returns:
            A :class:`TrajectoryEval`.
        """
        if not 0 <= deriv <= 3 or not -1 <= jac <= min(deriv, 2):
            raise CalibrationError(
                f"trajectory evaluation: expected 0 ≤ deriv ≤ 3 and -1 ≤ jac ≤ min(deriv, 2), "
                f"got deriv={deriv}, jac={jac}"
            )
        grid = self.grid
        k = grid.order
        t = np.asarray(t_s, dtype=np.float64).reshape(-1)
        N = t.shape[0]
        seg, u = grid.locate(t)
        Mc = cumulative_basis_matrix(k)
        lam = [polynomial_weights(Mc, u, q, grid.dt_s) for q in range(deriv + 1)]
        idx = seg[:, None] + np.arange(k)[None, :]

        # --- rotation -------------------------------------------------------------------
        d = self._d[idx[:, :-1]]  # (N, k-1, 3): d_j for j = 1..k-1 (array index j-1)
        phi = lam[0][:, 1:, None] * d
        A = so3_exp(phi)  # (N, k-1, 3, 3)
        R = self.R_ctrl[seg].copy()
        for a in range(k - 1):
            R = R @ A[:, a]

        JR: FloatArray | None = None
        Jw: FloatArray | None = None
        Jalpha: FloatArray | None = None
        Ea: list[FloatArray] = []
        Eb: list[FloatArray] = []
        Da: list[FloatArray] = []
        Db: list[FloatArray] = []
        if jac >= 0:
            Jr_phi = so3_right_jacobian(phi)  # (N, k-1, 3, 3)
            for a in range(k - 1):
                dj = d[:, a]
                Da.append(-so3_left_jacobian_inverse(dj))  # ∂d_j/∂δ_{j-1}
                Db.append(so3_right_jacobian_inverse(dj))  # ∂d_j/∂δ_j
                L = lam[0][:, a + 1, None, None] * Jr_phi[:, a]
                Ea.append(L @ Da[a])
                Eb.append(L @ Db[a])
            # suffix products P_a = A_{a+1} … A_{k-2}
            P = [np.empty((N, 3, 3)) for _ in range(k - 1)]
            P[k - 2] = np.broadcast_to(np.eye(3), (N, 3, 3)).copy()
            for a in range(k - 3, -1, -1):
                P[a] = A[:, a + 1] @ P[a + 1]
            JR = np.zeros((N, 3, 3 * k))
            JR[:, :, 0:3] = _T(A[:, 0] @ P[0])
            for a in range(k - 1):
                PT = _T(P[a])
                JR[:, :, 3 * a : 3 * a + 3] += PT @ Ea[a]
                JR[:, :, 3 * a + 3 : 3 * a + 6] += PT @ Eb[a]

        w = alpha = alpha_dot = None
        if deriv >= 1:
            w = np.zeros((N, 3))
            if deriv >= 2:
                alpha = np.zeros((N, 3))
            if deriv >= 3:
                alpha_dot = np.zeros((N, 3))
            if jac >= 1:
                Jw = np.zeros((N, 3, 3 * k))
            if jac >= 2:
                Jalpha = np.zeros((N, 3, 3 * k))
            for a in range(k - 1):
                AT = _T(A[:, a])
                dj = d[:, a]
                l1 = lam[1][:, a + 1, None]
                c = (AT @ w[..., None])[..., 0]
                w_new = c + l1 * dj
                if alpha is not None:
                    l2 = lam[2][:, a + 1, None]
                    ca = (AT @ alpha[..., None])[..., 0]
                    alpha_new = ca + l2 * dj + np.cross(w_new, l1 * dj)
                    if alpha_dot is not None:
                        l3 = lam[3][:, a + 1, None]
                        alpha_dot = (
                            (AT @ alpha_dot[..., None])[..., 0]
                            - np.cross(l1 * dj, ca)
                            + l3 * dj
                            + np.cross(alpha_new, l1 * dj)
                            + np.cross(w_new, l2 * dj)
                        )
                if Jw is not None:
                    Jw_new = AT @ Jw
                    Sc = skew(c)
                    sa, sb = slice(3 * a, 3 * a + 3), slice(3 * a + 3, 3 * a + 6)
                    Jw_new[:, :, sa] += Sc @ Ea[a] + l1[..., None] * Da[a]
                    Jw_new[:, :, sb] += Sc @ Eb[a] + l1[..., None] * Db[a]
                    if Jalpha is not None:
                        l2m = lam[2][:, a + 1, None, None]
                        Ja_new = AT @ Jalpha
                        Sca = skew(ca)
                        Sw = skew(w_new)
                        l1m = l1[..., None]
                        Ja_new[:, :, sa] += Sca @ Ea[a] + l2m * Da[a] + l1m * (Sw @ Da[a])
                        Ja_new[:, :, sb] += Sca @ Eb[a] + l2m * Db[a] + l1m * (Sw @ Db[a])
                        Ja_new -= l1m * (skew(dj) @ Jw_new)
                        Jalpha = Ja_new
                    Jw = Jw_new
                w = w_new
                if alpha is not None:
                    alpha = alpha_new

        # --- translation ----------------------------------------------------------------
        M = basis_matrix(k)
        pc = self.p_ctrl[idx]  # (N, k, 3)
        B = [polynomial_weights(M, u, q, grid.dt_s) for q in range(deriv + 1)]
        pos = [np.einsum("nk,nkc->nc", Bq, pc) for Bq in B]
        return TrajectoryEval(
            seg=seg,
            R=R,
            p=pos[0],
            v=pos[1] if deriv >= 1 else None,
            a=pos[2] if deriv >= 2 else None,
            jerk=pos[3] if deriv >= 3 else None,
            w=w,
            alpha=alpha,
            alpha_dot=alpha_dot,
            JR=JR,
            Jw=Jw,
            Jalpha=Jalpha,
            Bp=B[0] if jac >= 0 else None,
            Bv=B[1] if jac >= 1 else None,
            Ba=B[2] if jac >= 2 else None,
        )
