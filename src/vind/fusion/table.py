"""The stream table: what the compiled step needs to know of a core's filter, model and streams.

Built once per :class:`vind.fusion.FusionCore` and used by both drivers of the step (the live
core per event and the batch pass over a recording), so that both hand the kernels the same
arrays.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vind.filters import (
    BayesFilter,
    ExtendedKalmanFilter,
    KalmanFilter,
    UnscentedKalmanFilter,
    kf_compatible,
)
from vind.filters.base import gate_value
from vind.fusion.codes import FilterKind, Role
from vind.fusion.streams import InputPart, InputStream, MeasurementStream, RangeStream
from vind.models import LinearMotionModel, MeasurementModel, MotionModel

__all__ = ["INPUT_NAMES", "StreamTable", "build_table", "filter_kind"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: the IMU readings a motion model's inputs are drawn from, in the order of the held arrays
INPUT_NAMES = ("a_x", "a_y", "a_z", "omega_x", "omega_y", "omega_z")

#: the smallest value and covariance widths of the event tables (a Pose3D: 7 values, 6 × 6)
_MIN_VALUES = 7
_MIN_DIM = 6


def filter_kind(flt: BayesFilter, motion_model: MotionModel) -> FilterKind:
    """The kernels' kind for a filter of the bank; TypeError for anything else (or a KF
    with a nonlinear model, which it cannot predict)."""
    if isinstance(flt, ExtendedKalmanFilter):
        return FilterKind.EKF
    if isinstance(flt, UnscentedKalmanFilter):
        return FilterKind.UKF
    if isinstance(flt, KalmanFilter):
        why = kf_compatible(motion_model, None)
        if why:
            raise TypeError(f"fusion: {why}")
        # on a point-mass model the KF's equations are the EKF kernels' (see vind.filters.kalman)
        return FilterKind.KF if isinstance(motion_model, LinearMotionModel) else FilterKind.EKF
    raise TypeError(f"fusion: expected a KF, EKF or UKF, got {type(flt).__name__}")


@dataclass(frozen=True)
class StreamTable:
    """The compiled step's view of one core (arrays in the order of the kernel arguments).

    Streams are indexed inputs first, then measurements, then ranges; ``beacon_rows`` maps a
    range stream's index to its beacon id -> model row.
    """

    fkind: FilterKind
    ukf_prm: FloatArray  # alpha, beta, kappa
    pred_iters: int
    mid: int
    mprm: FloatArray
    Qc: FloatArray
    u_src: IntArray
    needs: IntArray
    max_dt_s: float
    s_role: IntArray
    s_rot: FloatArray
    s_size: IntArray
    s_noise_on: IntArray
    s_noise: FloatArray
    s_gate: FloatArray
    s_range: FloatArray
    m_iprm: IntArray
    m_fprm: FloatArray
    model_row: IntArray  # per stream: its measurement-model row (-1 for inputs and ranges)
    beacon_rows: Mapping[int, Mapping[int, int]]
    n_values: int  # width of the value rows
    n_dim: int  # width of the covariance rows

    def kernel_table(self) -> tuple[Any, ...]:
        """The table as the tuple the kernels take (positions ``vind.fusion.step.T_*``)."""
        return (
            int(self.fkind), self.ukf_prm, self.pred_iters, self.mid, self.mprm, self.Qc,
            self.u_src, self.needs, self.max_dt_s, self.s_role, self.s_rot, self.s_size,
            self.s_noise_on, self.s_noise, self.s_gate, self.s_range, self.m_iprm, self.m_fprm,
        )  # fmt: skip


def build_table(
    flt: BayesFilter,
    motion_model: MotionModel,
    inputs: Sequence[InputStream],
    measurements: Sequence[MeasurementStream],
    ranges: Sequence[RangeStream],
    max_dt_s: float,
) -> StreamTable:
    """The stream table of a core (its streams already checked against the model)."""
    fkind = filter_kind(flt, motion_model)
    if isinstance(flt, KalmanFilter):
        for m in measurements:
            why = kf_compatible(motion_model, m.model)
            if why:
                raise TypeError(f"fusion: KalmanFilter, stream {m.name!r}: {why}")
        if ranges:
            raise TypeError("fusion: KalmanFilter cannot fuse ranges (a nonlinear measurement)")
    mm = motion_model
    if isinstance(flt, UnscentedKalmanFilter):
        ukf_prm = np.array([flt.alpha, flt.beta, flt.kappa])
        pred_iters = flt.mean_iterations if mm.dim_x != mm.dim_dx else 1
    else:
        ukf_prm = np.zeros(3)
        pred_iters = 1
    n_streams = len(inputs) + len(measurements) + len(ranges)
    models: list[MeasurementModel] = [m.model for m in measurements]
    models += [model for r in ranges for model in r.models.values()]
    n_values = max([_MIN_VALUES, *(m.value_size for m in models)])
    n_dim = max([_MIN_DIM, *(m.dim for m in models)])
    role = np.full(n_streams, int(Role.MEASUREMENT), dtype=np.int64)
    rot = np.tile(np.eye(3), (n_streams, 1, 1))
    size = np.zeros((n_streams, 2), dtype=np.int64)
    noise_on = np.zeros(n_streams, dtype=np.int64)
    noise = np.zeros((n_streams, n_dim, n_dim))
    gate = np.full(n_streams, math.inf)
    rng = np.zeros((n_streams, 5))
    rng[:, 0] = 1.0
    model_row = np.full(n_streams, -1, dtype=np.int64)
    beacon_rows: dict[int, dict[int, int]] = {}
    for i, s in enumerate(inputs):
        role[i] = Role.ACCEL if s.part is InputPart.ACCEL else Role.GYRO
        rot[i] = s.R_body_sensor
    base = len(inputs)
    for j, m in enumerate(measurements):
        i = base + j
        size[i] = (m.model.value_size, m.model.dim)
        if m.noise is not None:
            noise_on[i] = 1
            noise[i, : m.model.dim, : m.model.dim] = m.noise
        gate[i] = gate_value(m.nis_gate)
        model_row[i] = j
    row = len(measurements)
    base += len(measurements)
    for j, r in enumerate(ranges):
        i = base + j
        role[i] = Role.RANGE
        size[i] = (1, 1)
        gate[i] = gate_value(r.nis_gate)
        has_var = r.variance_m2 is not None
        rng[i] = (
            r.scale,
            r.bias_m,
            1.0 if has_var else 0.0,
            r.variance_m2 or 0.0,
            1.0 if r.huber else 0.0,
        )
        beacon_rows[i] = {}
        for beacon in r.models:
            beacon_rows[i][beacon] = row
            row += 1
    n_i = max([1, *(m.iparams.size for m in models)])
    n_f = max([1, *(m.fparams.size for m in models)])
    m_iprm = np.zeros((max(len(models), 1), n_i), np.int64)
    m_fprm = np.zeros((max(len(models), 1), n_f))
    for k, model in enumerate(models):
        m_iprm[k, : model.iparams.size] = model.iparams
        m_fprm[k, : model.fparams.size] = model.fparams
    needs_set = set(mm.input_names)
    needs = np.array(
        [
            bool(needs_set & {"a_x", "a_y", "a_z"}),
            bool(needs_set & {"omega_x", "omega_y", "omega_z"}),
        ],
        dtype=np.int64,
    )
    return StreamTable(
        fkind=fkind,
        ukf_prm=ukf_prm,
        pred_iters=int(pred_iters),
        mid=int(mm.kernel_id),
        mprm=np.ascontiguousarray(mm.params, dtype=np.float64),
        Qc=np.ascontiguousarray(mm.Qc, dtype=np.float64),
        u_src=np.array([INPUT_NAMES.index(u) for u in mm.input_names], dtype=np.int64),
        needs=needs,
        max_dt_s=float(max_dt_s),
        s_role=role,
        s_rot=np.ascontiguousarray(rot, dtype=np.float64),
        s_size=size,
        s_noise_on=noise_on,
        s_noise=noise,
        s_gate=gate,
        s_range=rng,
        m_iprm=m_iprm,
        m_fprm=m_fprm,
        model_row=model_row,
        beacon_rows=beacon_rows,
        n_values=int(n_values),
        n_dim=int(n_dim),
    )
