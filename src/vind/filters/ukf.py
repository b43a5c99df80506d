"""Unscented Kalman filter with Van der Merwe's scaled sigma points, on manifold models."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from vind.errors import EstimationError
from vind.filters._common import F64, ND, state_array
from vind.filters.base import (
    Belief,
    StepBuffers,
    UpdateResult,
    check_belief,
    check_status,
    output_buffers,
    step_inputs,
    step_into_inputs,
    step_options,
    update_arrays,
    update_result,
)
from vind.filters.kernels import ukf_predict, ukf_update
from vind.filters.step_kernels import ukf_step, ukf_step_packed
from vind.models.measurement import MaskLike, MeasurementModel
from vind.models.motion import MotionModel

__all__ = ["UnscentedKalmanFilter"]


class UnscentedKalmanFilter:
    """UKF with scaled sigma points χ = x ⊞ (0, ±√(n+λ) columns of chol(P)), λ = α²(n+κ) − n.

    Weights: Wm₀ = λ/(n+λ), Wc₀ = Wm₀ + 1 − α² + β, Wmᵢ = Wcᵢ = 1/(2(n+λ)); n = dim of δx.

    predict:  𝒴ᵢ = f(χᵢ, u, dt),  x = mean of 𝒴 in the chart at 𝒴₀ (``mean_iterations``
              Gauss-Newton steps on a manifold), P = Σ Wcᵢ (𝒴ᵢ ⊟ x)(𝒴ᵢ ⊟ x)ᵀ + Q
    update:   sigma points are drawn again from the prior (x, P); eᵢ = z ⊟ h(χᵢ),
              y = Σ Wmᵢ eᵢ, S = Σ Wcᵢ (eᵢ − y)(eᵢ − y)ᵀ + R, P_xz = −Σ Wcᵢ (χᵢ ⊟ x)(eᵢ − y)ᵀ,
              K = P_xz S⁻¹, x = x ⊞ K y and P in Joseph form with H = P_xzᵀ P⁻¹ (equal to
              P − K S Kᵀ, FilterPy's form, up to rounding).

    Args:
        alpha, beta, kappa: sigma-point spread and prior-knowledge parameters.
        mean_iterations: Gauss-Newton iterations of the predicted mean (1 is exact for vector
            states; used ≥ 1).
    """

    name = "ukf"

    def __init__(
        self, alpha: float = 1e-3, beta: float = 2.0, kappa: float = 0.0, mean_iterations: int = 2
    ) -> None:
        if not alpha > 0.0:
            raise EstimationError(f"UnscentedKalmanFilter.alpha: expected > 0, got {alpha}")
        if mean_iterations < 1:
            raise EstimationError(
                f"UnscentedKalmanFilter.mean_iterations: expected ≥ 1, got {mean_iterations}"
            )
        self.alpha = float(alpha)
        self.beta = float(beta)
        self.kappa = float(kappa)
        self.mean_iterations = int(mean_iterations)

    def __repr__(self) -> str:
        return f"UnscentedKalmanFilter(alpha={self.alpha}, beta={self.beta}, kappa={self.kappa})"

    def predict(
        self, belief: Belief, motion_model: MotionModel, u: ArrayLike | None, dt_s: float
    ) -> Belief:
        """Time update over ``dt_s`` seconds with the input ``u``."""
        x, P = belief
        if not (
            type(x) is ND
            and type(P) is ND
            and x.dtype is F64
            and P.dtype is F64
            and x.shape[0] == motion_model.dim_x
            and P.shape[0] == motion_model.dim_dx
        ):
            check_belief(belief, motion_model, "UnscentedKalmanFilter.predict")
            x = state_array(x)
            P = state_array(P)
        xn = np.empty(motion_model.dim_x)
        Pn = np.empty((motion_model.dim_dx, motion_model.dim_dx))
        st = ukf_predict(
            motion_model.kernel_id,
            motion_model.params,
            motion_model.Qc,
            x,
            P,
            motion_model.input_array(u),
            float(dt_s),
            self.alpha,
            self.beta,
            self.kappa,
            self.mean_iterations if motion_model.dim_x != motion_model.dim_dx else 1,
            xn,
            Pn,
        )
        if st:
            check_status(st, "UnscentedKalmanFilter.predict")
        return Belief(xn, Pn)

    def update(
        self,
        belief: Belief,
        measurement_model: MeasurementModel,
        z: ArrayLike,
        R: ArrayLike,
        *,
        mask: MaskLike | None = None,
        nis_gate: float | None = None,
    ) -> UpdateResult:
        """Measurement update (arguments as :meth:`ExtendedKalmanFilter.update`)."""
        mm = measurement_model.motion_model
        x, P, z, R, bits, gate = update_arrays(
            belief, measurement_model, z, R, mask, nis_gate, "UnscentedKalmanFilter.update"
        )
        out = output_buffers(mm, measurement_model.dim)
        st, m, nis, gated = ukf_update(
            mm.kernel_id,
            mm.dim_dx,
            measurement_model.iparams,
            measurement_model.fparams,
            x,
            P,
            z,
            R,
            bits,
            gate,
            self.alpha,
            self.beta,
            self.kappa,
            *out,
        )
        return update_result(st, m, nis, gated, out, "UnscentedKalmanFilter.update")

    def step(
        self,
        belief: Belief,
        motion_model: MotionModel,
        u: ArrayLike | None,
        dt_s: float,
        measurement_model: MeasurementModel,
        z: ArrayLike,
        R: ArrayLike,
        *,
        mask: MaskLike | None = None,
        nis_gate: float | None = None,
    ) -> UpdateResult:
        """:meth:`predict` then :meth:`update` in one kernel call (see
        :meth:`ExtendedKalmanFilter.step`), bit for bit the same result."""
        x, P, u, z, R = step_inputs(
            belief, motion_model, u, measurement_model, z, R, "UnscentedKalmanFilter.step"
        )
        bits, k, gate = step_options(measurement_model, mask, nis_gate)
        out = output_buffers(motion_model, k)
        st, m, nis, gated = ukf_step(
            motion_model.kernel_id,
            motion_model.params,
            motion_model.Qc,
            x,
            P,
            u,
            float(dt_s),
            self.alpha,
            self.beta,
            self.kappa,
            self.mean_iterations if motion_model.dim_x != motion_model.dim_dx else 1,
            measurement_model.iparams,
            measurement_model.fparams,
            z,
            R,
            bits,
            gate,
            *out,
        )
        if st and m < 0:
            check_status(st, "UnscentedKalmanFilter.step (predict)")
        return update_result(st, m, nis, gated, out, "UnscentedKalmanFilter.step")

    def step_buffers(
        self, motion_model: MotionModel, measurement_model: MeasurementModel, belief: Belief
    ) -> StepBuffers:
        """Buffers for :meth:`step_into`: a copy of ``belief`` and room for the outputs,
        the models and the belief checked once."""
        iters = self.mean_iterations if motion_model.dim_x != motion_model.dim_dx else 1
        return StepBuffers(
            self, motion_model, measurement_model, belief,
            (self.alpha, self.beta, self.kappa), iters,
        )  # fmt: skip

    def step_into(
        self,
        buffers: StepBuffers,
        u: ArrayLike | None,
        dt_s: float,
        z: ArrayLike,
        R: ArrayLike,
        *,
        mask: MaskLike | None = None,
        nis_gate: float | None = None,
    ) -> tuple[int, float, bool]:
        """:meth:`step` on the belief held in ``buffers``, overwritten with the result (see
        :meth:`ExtendedKalmanFilter.step_into`; a failed predict leaves the belief as it
        was)."""
        u, z, R, bits, gate = step_into_inputs(
            self, "UnscentedKalmanFilter.step_into", buffers, u, z, R, mask, nis_gate
        )
        st, m, nis, gated = ukf_step_packed(
            buffers.ints, buffers.floats, buffers.work, u, float(dt_s), z, R, bits, gate
        )
        if st:
            check_status(st, "UnscentedKalmanFilter.step_into (predict)" if m < 0
                         else "UnscentedKalmanFilter.step_into")  # fmt: skip
        return m, nis, gated
