"""Extended Kalman filter (error-state on manifold models), one numba kernel call per step."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from vind.filters._common import F64, ND, state_array
from vind.filters._kernels import ekf_predict, ekf_update
from vind.filters.base import (
    _INF,
    Belief,
    UpdateResult,
    check_belief,
    check_status,
    gate_value,
)
from vind.models.measurement import MaskLike, MeasurementModel, mask_bits
from vind.models.motion import MotionModel

__all__ = ["ExtendedKalmanFilter"]


class ExtendedKalmanFilter:
    """EKF on the model's error state.

    predict:  x = f(x, u, dt),  F = ∂f/∂δx,  P = F P Fᵀ + Q
    update:   y = z ⊟ h(x),  S = H P Hᵀ + R,  K = P Hᵀ S⁻¹,  x = x ⊞ K y,
              P = (I − K H) P (I − K H)ᵀ + K R Kᵀ   (Joseph form)

    For a manifold state (``imu3d``) δx lives in the tangent space and ⊞ injects the rotation
    error into the quaternion; the covariance reset Jacobian (≈ I − ½[δθ×]) is taken as I.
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
        x, P = belief
        if not (
            type(x) is ND
            and type(P) is ND
            and x.dtype is F64
            and P.dtype is F64
            and x.shape[0] == mm.dim_x
            and P.shape[0] == mm.dim_dx
        ):
            check_belief(belief, mm, "ExtendedKalmanFilter.update")
            x = state_array(x)
            P = state_array(P)
        if not (
            type(z) is ND
            and type(R) is ND
            and z.dtype is F64
            and R.dtype is F64
            and z.shape == measurement_model._z_shape
            and R.shape == measurement_model._R_shape
            and z.flags.carray
            and R.flags.carray
        ):
            z, R = measurement_model.prepare(z, R)
        d = measurement_model.dim
        xn = np.empty(mm.dim_x)
        Pn = np.empty((mm.dim_dx, mm.dim_dx))
        y = np.empty(d)
        S = np.empty((d, d))
        used = np.empty(d, dtype=np.int64)
        st, m, nis, gated = ekf_update(
            mm.kernel_id,
            mm.dim_dx,
            measurement_model.iparams,
            measurement_model.fparams,
            x,
            P,
            z,
            R,
            -1 if mask is None else mask_bits(mask, measurement_model.dim),
            _INF if nis_gate is None else gate_value(nis_gate),
            xn,
            Pn,
            y,
            S,
            used,
        )
        if st:
            check_status(st, "ExtendedKalmanFilter.update")
        if m < d:  # views of the used part (the arrays are this call's own)
            y = y[:m]
            S = S[:m, :m]
            used = used[:m]
        return UpdateResult(Belief(xn, Pn), y, S, nis, gated, used)
