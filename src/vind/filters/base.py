"""The filter contract: a belief in, a belief out; the caller owns the belief.

Every filter implements :class:`BayesFilter`::

    belief = flt.predict(belief, motion_model, u, dt_s)
    result = flt.update(belief, measurement_model, z, R, mask=msg.mask, nis_gate=11.3)
    belief = result.belief
    # or both at once (one kernel call; bit for bit the same result):
    result = flt.step(belief, motion_model, u, dt_s, measurement_model, z, R, mask=msg.mask)

Filters hold configuration only (sigma-point parameters, nothing that changes per step), so one
filter object serves any number of beliefs and threads.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import EstimationError
from vind.filters._common import F64, ND, state_array
from vind.filters.step_kernels import PK_HEAD
from vind.models.kernels import OK, P_NOT_PD, S_NOT_PD
from vind.models.measurement import MaskLike, MeasurementModel, mask_bits
from vind.models.motion import MotionModel

__all__ = ["BayesFilter", "Belief", "StepBuffers", "UpdateResult", "belief_from"]

FloatArray = NDArray[np.float64]


class Belief(NamedTuple):
    """A Gaussian belief: mean x and covariance P (a value: never modified in place).

    Attributes:
        x: state vector, shape (dim_x,), layout ``motion_model.state_names``.
        P: covariance of the error state, shape (dim_dx, dim_dx), layout
            ``motion_model.error_names`` (smaller than x for a manifold state).
    """

    x: FloatArray
    P: FloatArray


class UpdateResult(NamedTuple):
    """Outcome of one measurement update.

    Attributes:
        belief: the posterior (the prior itself if gated out or nothing was usable).
        y: innovation y = z ⊟ h(x) on the used components, shape (m,).
        S: innovation covariance, shape (m, m).
        nis: normalised innovation squared yᵀ S⁻¹ y (χ²(m) when consistent).
        gated: True if rejected because nis exceeded the gate.
        used: indices (message covariance order) of the components used, shape (m,).
    """

    belief: Belief
    y: FloatArray
    S: FloatArray
    nis: float
    gated: bool
    used: NDArray[np.int64]


@runtime_checkable
class BayesFilter(Protocol):
    """What a filter of the bank provides; implement these three methods to add one (``step``
    may simply be ``update(predict(...), ...)``)."""

    def predict(
        self, belief: Belief, motion_model: MotionModel, u: ArrayLike | None, dt_s: float
    ) -> Belief:
        """Time update over dt_s seconds with input u (None for models without input)."""
        ...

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
        """Measurement update with z, its covariance R (message layout) and mask."""
        ...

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
        """One Bayes step: ``update(predict(belief, ...), ...)``, bit for bit, in one call."""
        ...


def belief_from(motion_model: MotionModel, x: ArrayLike, P: ArrayLike) -> Belief:
    """A validated :class:`Belief` for a motion model (shapes, finiteness, symmetric PD)."""
    xa = np.array(x, dtype=np.float64).reshape(-1)
    Pa = np.array(P, dtype=np.float64)
    if Pa.ndim == 1 and Pa.size == motion_model.dim_dx:
        Pa = np.diag(Pa)
    if xa.size != motion_model.dim_x:
        raise EstimationError(
            f"belief for {motion_model.name}: expected x with {motion_model.dim_x} values "
            f"({', '.join(motion_model.state_names)}), got {xa.size}"
        )
    if Pa.shape != (motion_model.dim_dx, motion_model.dim_dx):
        raise EstimationError(
            f"belief for {motion_model.name}: expected P of shape "
            f"({motion_model.dim_dx}, {motion_model.dim_dx}), got {Pa.shape}"
        )
    if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(Pa))):
        raise EstimationError(f"belief for {motion_model.name}: x and P must be finite")
    if not np.allclose(Pa, Pa.T, rtol=1e-9, atol=1e-12):
        raise EstimationError(f"belief for {motion_model.name}: P is not symmetric")
    try:
        np.linalg.cholesky(Pa)
    except np.linalg.LinAlgError:
        raise EstimationError(
            f"belief for {motion_model.name}: P is not positive definite"
        ) from None
    if motion_model.dim_x != motion_model.dim_dx:  # manifold state: normalise the quaternion
        xa = motion_model.boxplus(xa, np.zeros(motion_model.dim_dx))
    return Belief(xa, 0.5 * (Pa + Pa.T))


def check_status(status: int, where: str) -> None:
    """Raise the EstimationError a kernel status code stands for."""
    if status == OK:
        return
    if status == P_NOT_PD:
        raise EstimationError(f"{where}: covariance P is not positive definite")
    if status == S_NOT_PD:
        raise EstimationError(f"{where}: innovation covariance S is not positive definite")
    raise EstimationError(f"{where}: kernel failed with status {status}")


def as_vector(a: ArrayLike) -> FloatArray:
    """A fresh float64 C-contiguous 1-D copy (inputs may be read-only message views)."""
    return np.array(a, dtype=np.float64).reshape(-1)


def check_belief(belief: Belief, motion_model: MotionModel, where: str) -> None:
    x, P = belief
    if x.shape != (motion_model.dim_x,) or P.shape != (motion_model.dim_dx, motion_model.dim_dx):
        raise EstimationError(
            f"{where}: belief has x {x.shape}, P {P.shape}; {motion_model.name} needs "
            f"x ({motion_model.dim_x},), P ({motion_model.dim_dx}, {motion_model.dim_dx})"
        )


_INF = float("inf")


def gate_value(nis_gate: float | None) -> float:
    if nis_gate is None:
        return _INF
    g = float(nis_gate)
    if not g > 0.0:
        raise EstimationError(f"nis_gate: expected a positive threshold, got {nis_gate}")
    return g


def update_arrays(
    belief: Belief,
    measurement_model: MeasurementModel,
    z: ArrayLike,
    R: ArrayLike,
    mask: MaskLike | None,
    nis_gate: float | None,
    where: str,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, int, float]:
    """(x, P, z, R, mask bits, gate) as the update kernels take them; free when the inputs
    already are float64 C arrays of the right shapes (every belief a filter returns is)."""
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
        check_belief(belief, mm, where)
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
    bits = -1 if mask is None else mask_bits(mask, measurement_model.dim)
    gate = _INF if nis_gate is None else gate_value(nis_gate)
    return x, P, z, R, bits, gate


def update_result(
    status: int,
    m: int,
    nis: float,
    gated: bool,
    outputs: tuple[FloatArray, FloatArray, FloatArray, FloatArray, NDArray[np.int64]],
    where: str,
) -> UpdateResult:
    """The :class:`UpdateResult` of an update or step kernel's outputs (xn, Pn, y, S, used;
    from :func:`output_buffers`), trimmed to the ``m`` components used (views: the arrays are
    the call's own)."""
    if status:
        check_status(status, where)
    xn, Pn, y, S, used = outputs
    if m < y.shape[0]:
        y, S, used = y[:m], S[:m, :m], used[:m]
    return _new_tuple(UpdateResult, (_new_tuple(Belief, (xn, Pn)), y, S, nis, gated, used))


_EMPTY = np.empty
_I64 = np.dtype(np.int64)
_new_tuple = tuple.__new__  # a NamedTuple without its Python-level __new__


def check_step_models(
    motion_model: MotionModel, measurement_model: MeasurementModel, where: str
) -> None:
    """A step's measurement model must observe the step's motion model."""
    if measurement_model.motion_model is not motion_model:
        raise EstimationError(
            f"{where}: the measurement model observes {measurement_model.motion_model.name!r}, "
            f"not the motion model {motion_model.name!r} of the step"
        )


def step_arrays(
    belief: Belief,
    motion_model: MotionModel,
    measurement_model: MeasurementModel,
    z: ArrayLike,
    R: ArrayLike,
    where: str,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(x, P, z, R) as the step kernels take them, checked (the slow path of a step)."""
    check_step_models(motion_model, measurement_model, where)
    x, P, za, Ra, _, _ = update_arrays(belief, measurement_model, z, R, None, None, where)
    return x, P, za, Ra


def step_inputs(
    belief: Belief,
    motion_model: MotionModel,
    u: ArrayLike | None,
    measurement_model: MeasurementModel,
    z: ArrayLike,
    R: ArrayLike,
    where: str,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """(x, P, u, z, R) as the step kernels take them: the arrays themselves when they already
    are float64 C arrays of the right shapes (every belief a filter returns is), else checked
    copies (:func:`step_arrays`)."""
    x, P = belief
    if not (
        type(x) is ND
        and type(P) is ND
        and type(z) is ND
        and type(R) is ND
        and x.dtype is F64
        and P.dtype is F64
        and z.dtype is F64
        and R.dtype is F64
        and measurement_model.motion_model is motion_model
        and x.shape[0] == motion_model.dim_x
        and P.shape[0] == motion_model.dim_dx
        and z.shape == measurement_model._z_shape
        and R.shape == measurement_model._R_shape
        and z.flags.carray
        and R.flags.carray
    ):
        x, P, z, R = step_arrays(belief, motion_model, measurement_model, z, R, where)
    if not (type(u) is ND and u.dtype is F64 and u.shape == motion_model._u_shape):
        u = motion_model.input_array(u)
    return x, P, u, z, R


def step_options(
    measurement_model: MeasurementModel, mask: MaskLike | None, nis_gate: float | None
) -> tuple[int, int, float]:
    """(mask bits, k, gate): k, the number of components the masks allow, bounds the number
    the kernel uses (non-finite ones drop out) and sizes the output buffers."""
    if mask is None:
        bits = -1
        k = measurement_model.mask.bit_count()
    else:
        bits = mask_bits(mask, measurement_model.dim)
        k = (bits & measurement_model.mask).bit_count()
    return bits, k, (_INF if nis_gate is None else gate_value(nis_gate))


def output_buffers(
    motion_model: MotionModel, k: int
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, NDArray[np.int64]]:
    """Output buffers of an update or step kernel: posterior x, P; y, S, used for up to k
    components."""
    n = motion_model.dim_dx
    return _EMPTY(motion_model.dim_x), _EMPTY((n, n)), _EMPTY(k), _EMPTY((k, k)), _EMPTY(k, _I64)


class StepBuffers:
    """A belief and a step's outputs in preallocated arrays, bound to one filter and one
    (motion model, measurement model) pair: what ``step_into`` of that filter reads and
    overwrites, so that a loop of steps allocates nothing in Python and checks the models and
    the belief once, here. Make them with the filter's ``step_buffers``.

    Attributes:
        x, P: the belief, updated in place by every ``step_into`` (copy them to keep one).
        y, S: the last update's innovation and its covariance in their first ``m`` entries
            (``m`` as ``step_into`` returns it); :attr:`used` the components used.
    """

    __slots__ = (
        "P",
        "S",
        "_used",
        "filter",
        "floats",
        "ints",
        "measurement_model",
        "motion_model",
        "work",
        "x",
        "y",
    )

    def __init__(
        self,
        flt: object,
        motion_model: MotionModel,
        measurement_model: MeasurementModel,
        belief: Belief,
        filter_floats: tuple[float, ...] = (),
        mean_iterations: int = 0,
    ) -> None:
        where = f"{type(flt).__name__}.step_buffers"
        check_step_models(motion_model, measurement_model, where)
        check_belief(belief, motion_model, where)
        if not (np.all(np.isfinite(belief.x)) and np.all(np.isfinite(belief.P))):
            raise EstimationError(f"{where}: x and P must be finite")
        self.filter = flt
        self.motion_model = motion_model
        self.measurement_model = measurement_model
        nx, n, k = motion_model.dim_x, motion_model.dim_dx, measurement_model.dim
        prm = np.asarray(motion_model.params, dtype=np.float64).reshape(-1)
        Qc = np.asarray(motion_model.Qc, dtype=np.float64)
        fprm = np.asarray(measurement_model.fparams, dtype=np.float64).reshape(-1)
        iprm = np.asarray(measurement_model.iparams, dtype=np.int64).reshape(-1)
        q0 = prm.size
        f0 = q0 + Qc.size
        head = [
            motion_model.kernel_id, nx, n, k, 0, prm.size, q0, Qc.shape[0], Qc.shape[1],
            f0, fprm.size, PK_HEAD, iprm.size, mean_iterations, 0, 0,
        ]  # fmt: skip
        self.ints = np.concatenate([np.array(head, dtype=np.int64), iprm])
        self.floats = np.concatenate(
            [prm, Qc.reshape(-1), fprm, np.array(filter_floats, dtype=np.float64)]
        )
        self.work = np.zeros(nx + n * n + k + k * k + k)
        self.x = self.work[0:nx]
        self.P = self.work[nx : nx + n * n].reshape(n, n)
        o = nx + n * n
        self.y = self.work[o : o + k]
        self.S = self.work[o + k : o + k + k * k].reshape(k, k)
        self._used = self.work[o + k + k * k :]
        self.x[:] = belief.x
        self.P[:] = belief.P

    @property
    def used(self) -> NDArray[np.int64]:
        """Indices (message covariance order) of the components the last update used, in
        the first ``m`` entries."""
        return self._used.astype(np.int64)

    @property
    def belief(self) -> Belief:
        """A copy of the current belief."""
        return Belief(self.x.copy(), self.P.copy())


def step_into_inputs(
    flt: object,
    where: str,
    buffers: StepBuffers,
    u: ArrayLike | None,
    z: ArrayLike,
    R: ArrayLike,
    mask: MaskLike | None,
    nis_gate: float | None,
) -> tuple[FloatArray, FloatArray, FloatArray, int, float]:
    """(u, z, R, mask bits, gate) as the packed step kernels take them, for ``flt``'s
    ``step_into`` (``where`` names it in errors): the arrays themselves when they already are
    float64 C arrays of the right shapes, else checked copies; buffers of another filter are
    refused."""
    if buffers.filter is not flt:
        raise EstimationError(f"{where}: the buffers were made by another filter")
    mm_ = buffers.measurement_model
    if not (
        type(z) is ND
        and type(R) is ND
        and z.dtype is F64
        and R.dtype is F64
        and z.shape == mm_._z_shape
        and R.shape == mm_._R_shape
        and z.flags.carray
        and R.flags.carray
    ):
        z, R = mm_.prepare(z, R)
    motion_model = buffers.motion_model
    if not (type(u) is ND and u.dtype is F64 and u.shape == motion_model._u_shape):
        u = motion_model.input_array(u)
    bits = -1 if mask is None else mask_bits(mask, mm_.dim)
    return u, z, R, bits, (_INF if nis_gate is None else gate_value(nis_gate))
