"""Extended Kalman filter (error-state on manifold models), one numba kernel call per step."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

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
from vind.filters.kernels import ekf_predict, ekf_update_into
from vind.filters.step_kernels import ekf_step, ekf_step_packed
from vind.models.measurement import MaskLike, MeasurementModel
from vind.models.motion import MotionModel

__all__ = ["ExtendedKalmanFilter"]


class ExtendedKalmanFilter:
    """EKF on the model's error state.

    predict:  x = f(x, u, dt),  F = ∂f/∂δx,  P = F P Fᵀ + Q
    update:   y = z ⊟ h(x),  S = H P Hᵀ + R,  K = P Hᵀ S⁻¹,  x = x ⊞ K y,
              P = (I − K H) P (I − K H)ᵀ + K R Kᵀ   (Joseph form)

    For a manifold state (``imu3d``) δx lives in the tangent space and ⊞ injects the rotation
    error into the quaternion, and the covariance is reset with G = I − ½[δθ̂×] on that block
    (P ← G P Gᵀ).
    The filter holds no state: the caller passes and keeps the belief.
    """

    name = "ekf"

    def predict(
        self, belief: Belief, motion_model: MotionModel, u: ArrayLike | None, dt_s: float
    ) -> Belief:
        """Time update over ``dt_s`` seconds with the input ``u`` (see the model's input_names)."""
        x, P = belief
        if not (
            type(x) is ND
            and type(P) is ND
            and x.dtype is F64
            and P.dtype is F64
            and x.shape[0] == motion_model.dim_x
            and P.shape[0] == motion_model.dim_dx
        ):
            check_belief(belief, motion_model, "ExtendedKalmanFilter.predict")
            x = state_array(x)
            P = state_array(P)
        xn = np.empty(motion_model.dim_x)
        Pn = np.empty((motion_model.dim_dx, motion_model.dim_dx))
        ekf_predict(
            motion_model.kernel_id,
            motion_model.params,
            motion_model.Qc,
            x,
            P,
            motion_model.input_array(u),
            float(dt_s),
            xn,
            Pn,
        )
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
        """Measurement update.

        Args:
            belief: prior.
            measurement_model: bound to the motion model of the belief.
            z: the message's values (e.g. Pose3D: x, y, z, qw, qx, qy, qz).
            R: the message's covariance in its component order (or its diagonal).
            mask: the message's mask (bitfield or booleans), combined with the model's.
            nis_gate: reject the update if NIS = yᵀ S⁻¹ y exceeds this (a χ² quantile for the
                number of used components; the squared Mahalanobis distance).
        """
        mm = measurement_model.motion_model
        x, P, z, R, bits, gate = update_arrays(
            belief, measurement_model, z, R, mask, nis_gate, "ExtendedKalmanFilter.update"
        )
        out = output_buffers(mm, measurement_model.dim)
        st, m, nis, gated = ekf_update_into(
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
            *out,
        )
        return update_result(st, m, nis, gated, out, "ExtendedKalmanFilter.update")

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
        """:meth:`predict` then :meth:`update` in one kernel call, bit for bit the same result.

        ``update(predict(belief, motion_model, u, dt_s), measurement_model, z, R, mask=mask,
        nis_gate=nis_gate)`` (arguments as theirs); the predicted belief is not returned.
        """
        x, P, u, z, R = step_inputs(
            belief, motion_model, u, measurement_model, z, R, "ExtendedKalmanFilter.step"
        )
        bits, k, gate = step_options(measurement_model, mask, nis_gate)
        out = output_buffers(motion_model, k)
        st, m, nis, gated = ekf_step(
            motion_model.kernel_id,
            motion_model.params,
            motion_model.Qc,
            x,
            P,
            u,
            float(dt_s),
            measurement_model.iparams,
            measurement_model.fparams,
            z,
            R,
            bits,
            gate,
            *out,
        )
        return update_result(st, m, nis, gated, out, "ExtendedKalmanFilter.step")

    def step_buffers(
        self, motion_model: MotionModel, measurement_model: MeasurementModel, belief: Belief
    ) -> StepBuffers:
        """Buffers for :meth:`step_into`: a copy of ``belief`` and room for the outputs,
        the models and the belief checked once."""
        return StepBuffers(self, motion_model, measurement_model, belief)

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
        """:meth:`step` on the belief held in ``buffers``, overwritten with the result (bit
        for bit :meth:`step`'s); the innovation goes to ``buffers.y``, ``.S``, ``.used``.

        Returns (m, nis, gated): the number of components used, the NIS and whether the gate
        rejected the update (the predicted belief is then kept). Raises
        :class:`EstimationError` as :meth:`step` does; the buffers' belief is then the
        predicted one (S not positive definite).
        """
        u, z, R, bits, gate = step_into_inputs(
            self, "ExtendedKalmanFilter.step_into", buffers, u, z, R, mask, nis_gate
        )
        st, m, nis, gated = ekf_step_packed(
            buffers.ints, buffers.floats, buffers.work, u, float(dt_s), z, R, bits, gate
        )
        if st:
            check_status(st, "ExtendedKalmanFilter.step_into")
        return m, nis, gated
