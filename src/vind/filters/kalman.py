"""Linear Kalman filter: the textbook equations on a model's matrices.

Two kinds of linear model reach it: :class:`LinearMotionModel` (F, B and Q given per step, with
:class:`LinearMeasurement`) and the point-mass models (:class:`PointMass`: F = Φ(dt) and Q exact
for any step length, observed by the pose, twist and acceleration measurements, which are
affine in their state). On the second kind the EKF's equations are the KF's — f(x) = Φ x, the
Jacobians are the constant Φ and H, and nothing is linearised — so the filter checks that the
models are linear and runs the EKF's kernels on them."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from vind.errors import EstimationError
from vind.filters._common import state_array
from vind.filters.base import (
    Belief,
    UpdateResult,
    check_belief,
    check_status,
    check_step_models,
    gate_value,
)
from vind.filters.ekf import ExtendedKalmanFilter
from vind.filters.kernels import kf_predict, kf_update
from vind.models.kernels import meas_noise, meas_select
from vind.models.measurement import (
    LinearMeasurement,
    MaskLike,
    MeasurementModel,
    RangeMeasurement,
    mask_bits,
)
from vind.models.motion import LinearMotionModel, MotionModel, PointMass

__all__ = ["KalmanFilter", "kf_compatible"]

#: the equations the KF runs on a point-mass model (see the module's docstring)
_AFFINE = ExtendedKalmanFilter()


def kf_compatible(motion_model: MotionModel, measurement_model: MeasurementModel | None) -> str:
    """Why a KF cannot run these models (``""``: it can)."""
    if isinstance(motion_model, LinearMotionModel):
        if measurement_model is None or isinstance(measurement_model, LinearMeasurement):
            return ""
        return (
            f"a LinearMotionModel is observed through LinearMeasurement models, got "
            f"{type(measurement_model).__name__}"
        )
    if isinstance(motion_model, PointMass):
        if isinstance(measurement_model, RangeMeasurement):
            return "a range is a nonlinear function of the position; use an EKF or a UKF"
        return ""
    return (
        f"KalmanFilter needs a linear motion model (linear or a point-mass model: point_cv2d, "
        f"point_ca2d, point_cv3d, point_ca3d), got {motion_model.name!r}; use "
        "ExtendedKalmanFilter or UnscentedKalmanFilter for nonlinear models"
    )


class KalmanFilter:
    """Linear KF for :class:`LinearMotionModel` and :class:`LinearMeasurement`.

    predict:  x = F x + B u,  P = F P Fᵀ + Q
    update:   y = z − H x,  S = H P Hᵀ + R,  K = P Hᵀ S⁻¹ (S⁻¹ from its Cholesky factor),
              x = x + K y,
              P = (I − K H) P (I − K H)ᵀ + K R Kᵀ   (Joseph form)
    """

    name = "kf"

    def predict(
        self, belief: Belief, motion_model: MotionModel, u: ArrayLike | None, dt_s: float
    ) -> Belief:
        """Time update with the model's F, B, Q: per step for ``linear`` (``dt_s`` is not
        used), Φ(dt_s) and Q(dt_s) for a point-mass model."""
        why = kf_compatible(motion_model, None)
        if why:
            raise EstimationError(why)
        if isinstance(motion_model, PointMass):
            return _AFFINE.predict(belief, motion_model, u, dt_s)
        assert isinstance(motion_model, LinearMotionModel)
        check_belief(belief, motion_model, "KalmanFilter.predict")
        xn, Pn = kf_predict(
            motion_model.F_matrix,
            motion_model.B_matrix,
            motion_model.Qc,
            state_array(belief[0]),
            state_array(belief[1]),
            motion_model.input_array(u),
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
        """Measurement update; components masked out or non-finite are dropped."""
        mm = measurement_model.motion_model
        why = kf_compatible(mm, measurement_model)
        if why:
            raise EstimationError(f"KalmanFilter.update: {why}")
        if not isinstance(measurement_model, LinearMeasurement):
            return _AFFINE.update(belief, measurement_model, z, R, mask=mask, nis_gate=nis_gate)
        check_belief(belief, mm, "KalmanFilter.update")
        za, Ra = measurement_model.prepare(z, R)
        bits = -1 if mask is None else mask_bits(mask, measurement_model.dim)
        used = meas_select(measurement_model.iparams, za, Ra, bits)
        if used.size == 0:
            return UpdateResult(belief, np.zeros(0), np.zeros((0, 0)), 0.0, False, used)
        st, xn, Pn, y, S, nis, gated = kf_update(
            np.ascontiguousarray(measurement_model.H_matrix[used]),
            state_array(belief[0]),
            state_array(belief[1]),
            np.ascontiguousarray(za[used]),
            meas_noise(Ra, used),
            gate_value(nis_gate),
        )
        if st:
            check_status(st, "KalmanFilter.update")
        return UpdateResult(Belief(xn, Pn), y, S, nis, gated, used)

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
        """:meth:`predict` then :meth:`update` (the contract's one-call step)."""
        check_step_models(motion_model, measurement_model, "KalmanFilter.step")
        prior = self.predict(belief, motion_model, u, dt_s)
        return self.update(prior, measurement_model, z, R, mask=mask, nis_gate=nis_gate)
