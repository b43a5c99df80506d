"""Measurement models: h(x) and H for a motion model's state layout, per sensor message type.

A measurement model is bound to the motion model whose state it observes, and carries the
sensor's mask (which components to use, in covariance order), its extrinsic transform to the
body frame (``R_body_sensor``, ``t_body_sensor``: a point in the sensor frame p_s maps to
R_bs p_s + t_bs in the body frame) and, for accelerometers, whether gravity is removed.

What each rigid-body model predicts (k = the motion model's body kinematics, see
:func:`vind.models.kernels.kinematics`; ω × t is the lever-arm effect):

* Pose: p_s = p + R_wb t_bs; orientation R_ws = R_wb R_bs. 3D: z = [x y z qw qx qy qz] as in
  ``vind.msg``'s Pose3D values and the orientation residual is the rotation vector
  Log(R_wsᵀ R_z) in the sensor frame (its covariance is the message's rotation-error block);
  2D: z = [x, y, yaw], residual wrap(z_yaw − yaw(R_ws)).
* Twist: v_s = R_bsᵀ (v_b + ω × t_bs), ω_s = R_bsᵀ ω.
* Accel: a_s = R_bsᵀ (a_b + ω × (ω × t_bs)) with gravity removed, or the specific force
  f_s = R_bsᵀ (a_b + ω × (ω × t_bs) − R_wbᵀ g_w) (g_w = (0, 0, −g)) as an accelerometer reads it.
  No motion model holds angular acceleration, so the angular components cannot be used.
* Range: s ‖p + R_wb t_bs − b‖ + c to a beacon b known in the world frame, with the range
  scale s and bias c either fixed (default 1 and 0) or states of an augmented motion model
  (:class:`~vind.models.Augmented`), estimated with the rest.
* Linear: z = H x.

At each update the components used are those in both the model's mask and the message's mask
whose value and covariance row are finite; the rest are dropped (NaN/inf components reduce the
measurement instead of poisoning it).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import Any, ClassVar, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import EstimationError
from vind.layouts import COMPONENT_KINEMATICS, MESSAGE_LAYOUTS, MessageKind, kind_from_name
from vind.models import kernels as _k
from vind.models.motion import MotionModel

__all__ = [
    "MEASUREMENT_CLASSES",
    "MEASUREMENT_MODELS",
    "Accel2DMeasurement",
    "Accel3DMeasurement",
    "LinearMeasurement",
    "MaskLike",
    "MeasurementModel",
    "Pose2DMeasurement",
    "Pose3DMeasurement",
    "RangeMeasurement",
    "Twist2DMeasurement",
    "Twist3DMeasurement",
    "mask_bits",
    "measurement_class",
    "measurement_model_from_name",
]

FloatArray = NDArray[np.float64]
#: A mask: a bitfield (bit i = component i, as in ``vind.msg``) or one boolean per component.
MaskLike = int | Sequence[bool] | NDArray[np.bool_]

STANDARD_GRAVITY_M_S2 = 9.80665


_F64 = np.dtype(np.float64)


def _components(kind: MessageKind) -> tuple[str, ...]:
    """A message kind's components, from the layout table."""
    return MESSAGE_LAYOUTS[kind].components


def _value_size(kind: MessageKind) -> int:
    """A message kind's number of values, from the layout table."""
    return MESSAGE_LAYOUTS[kind].value_size


def _as_kernel_array(a: ArrayLike) -> FloatArray:
    """``a`` itself if a writeable C-contiguous float64 array, else a float64 copy (so that a
    read-only message view never compiles a second kernel specialisation)."""
    if type(a) is np.ndarray and a.dtype is _F64 and a.flags.carray:  # C-contiguous, writeable
        return a
    return np.array(a, dtype=np.float64, order="C")


def mask_bits(mask: MaskLike | None, dim: int, what: str = "mask") -> int:
    """A mask as a bitfield of ``dim`` bits (None: every component)."""
    if mask is None:
        return (1 << dim) - 1
    if isinstance(mask, int | np.integer):
        bits = int(mask)
        if bits < 0 or bits >> dim:
            raise EstimationError(f"{what}: expected a bitfield of {dim} bits, got {bits:#x}")
        return bits
    flags = np.asarray(mask, dtype=bool).reshape(-1)
    if flags.size != dim:
        raise EstimationError(f"{what}: expected {dim} booleans, got {flags.size}")
    return int(sum(1 << i for i, f in enumerate(flags) if f))


class MeasurementModel:
    """Base of every measurement model (configuration of the measurement kernels).

    Attributes:
        motion_model: the motion model whose state is observed.
        components: names of the message's components, in covariance (and mask) order.
        value_size: number of entries of z (7 for Pose3D: position and q_wxyz).
        mask: configured mask as a bitfield.
        iparams / fparams: kernel parameters (layout in :mod:`vind.models.kernels`).
    """

    kind: ClassVar[int] = -1
    #: the message kind this model measures (None: not bound to a kind, e.g. ``linear``)
    message: ClassVar[MessageKind | None] = None
    components: tuple[str, ...] = ()
    value_size: int = 0
    #: kinematic quantity needed by each component (``None``: component never available)
    needs: tuple[str | None, ...] = ()

    def __init__(
        self,
        motion_model: MotionModel,
        mask: MaskLike | None = None,
        R_body_sensor: ArrayLike | None = None,
        t_body_sensor: ArrayLike | None = None,
        *,
        is3d: bool = True,
        gravity_removed: bool = True,
        gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
        extra: Sequence[float] = (),
    ) -> None:
        self.motion_model = motion_model
        dim = len(self.components)
        bits = mask_bits(mask, dim, f"{type(self).__name__}.mask")
        available = self._available_bits(motion_model)
        if mask is None:
            bits &= available
        elif bits & ~available:
            missing = [c for i, c in enumerate(self.components) if (bits & ~available) >> i & 1]
            raise EstimationError(
                f"{type(self).__name__}: motion model {motion_model.name!r} cannot predict "
                f"{', '.join(missing)} (it exposes {', '.join(sorted(motion_model.kinematics))})"
            )
        self.mask = bits
        R = np.eye(3) if R_body_sensor is None else np.array(R_body_sensor, dtype=np.float64)
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6):
            raise EstimationError(
                f"{type(self).__name__}.R_body_sensor: expected a 3x3 rotation matrix, "
                f"got {R.tolist()}"
            )
        if np.linalg.det(R) < 0:
            raise EstimationError(f"{type(self).__name__}.R_body_sensor: determinant is -1")
        t = np.zeros(3) if t_body_sensor is None else np.array(t_body_sensor, dtype=np.float64)
        if t.shape != (3,) or not np.all(np.isfinite(t)):
            raise EstimationError(
                f"{type(self).__name__}.t_body_sensor: expected 3 finite values [m], got {t!r}"
            )
        self.R_body_sensor: FloatArray = R
        self.t_body_sensor: FloatArray = t
        self.gravity_removed = bool(gravity_removed)
        fprm = np.zeros(_k.FP_SIZE)
        fprm[_k.FP_R_BS : _k.FP_R_BS + 9] = R.reshape(-1)
        fprm[_k.FP_T_BS : _k.FP_T_BS + 3] = t
        fprm[_k.FP_GRAVITY] = gravity_m_s2
        fprm[_k.FP_BEACON : _k.FP_BEACON + len(extra)] = extra
        self.fparams: FloatArray = fprm
        iprm = np.zeros(_k.IP_SIZE, dtype=np.int64)
        iprm[_k.IP_KIND] = self.kind
        iprm[_k.IP_IS3D] = 1 if is3d else 0
        iprm[_k.IP_DIM] = dim
        iprm[_k.IP_MASK] = bits
        iprm[_k.IP_GRAVITY_REMOVED] = 1 if gravity_removed else 0
        iprm[_k.IP_NX] = motion_model.dim_x
        iprm[_k.IP_RANGE_SCALE_X : _k.IP_RANGE_BIAS_DX + 1] = -1  # no range scale/bias states
        iprm[_k.IP_YAW_OFFSET_X : _k.IP_YAW_OFFSET_DX + 1] = -1  # no heading-offset state
        self.iparams: NDArray[np.int64] = iprm
        self._R_shape = (dim, dim)
        self._z_shape = (self.value_size,)

    def _bind_yaw_offset(self, yaw_offset_rad: float, state: str | None) -> None:
        """A pose sensor whose heading reference is the world turned by ψ_off about z (an AHRS
        referenced to magnetic north in a filter whose world is ENU): its orientation reads
        R_z(−ψ_off) R_world_sensor. ψ_off is fixed (``yaw_offset_rad``) or the state named
        ``state`` of an Augmented model (estimated; ``yaw_offset_rad`` is then unused)."""
        if not math.isfinite(yaw_offset_rad):
            raise EstimationError(
                f"{type(self).__name__}.yaw_offset_rad: expected a finite value, got "
                f"{yaw_offset_rad}"
            )
        self.yaw_offset_rad = float(yaw_offset_rad)
        self.yaw_offset_state = state
        self.fparams[_k.FP_YAW_OFFSET] = self.yaw_offset_rad
        if state is None:
            return
        mm = self.motion_model
        if state not in mm.state_names or state not in mm.error_names:
            raise EstimationError(
                f"{type(self).__name__}: motion model {mm.name!r} has no state {state!r} (an "
                "Augmented model holds calibration states); states are " + ", ".join(mm.state_names)
            )
        self.iparams[_k.IP_YAW_OFFSET_X] = mm.state_names.index(state)
        self.iparams[_k.IP_YAW_OFFSET_DX] = mm.error_names.index(state)

    def _available_bits(self, motion_model: MotionModel) -> int:
        bits = 0
        for i, need in enumerate(self.needs):
            if need is not None and need in motion_model.kinematics:
                bits |= 1 << i
        return bits

    @property
    def dim(self) -> int:
        """Number of covariance components of the message."""
        return len(self.components)

    # -- single evaluations (the filters call the kernels directly) --------------------------

    def prepare(self, z: ArrayLike, R: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """z and R as the float64 arrays the kernels take (checking their sizes)."""
        za = _as_kernel_array(z)
        Ra = _as_kernel_array(R)
        if za.ndim == 1 and za.shape[0] == self.value_size and Ra.shape == self._R_shape:
            return za, Ra
        za = za.reshape(-1)
        if za.size != self.value_size:
            raise EstimationError(
                f"{type(self).__name__}: expected z with {self.value_size} values, got {za.size}"
            )
        if Ra.ndim == 1 and Ra.size == self.dim:
            Ra = np.diag(Ra)
        if Ra.shape != (self.dim, self.dim):
            raise EstimationError(
                f"{type(self).__name__}: expected R of shape ({self.dim}, {self.dim}), "
                f"got {Ra.shape}"
            )
        return za, Ra

    def linearize(
        self, x: ArrayLike, z: ArrayLike, R: ArrayLike, mask: MaskLike | None = None
    ) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64]]:
        """Innovation y = z ⊟ h(x), H = −∂y/∂δx, R of the used components, used indices."""
        mm = self.motion_model
        xa = np.array(x, dtype=np.float64).reshape(-1)
        if xa.size != mm.dim_x:
            raise EstimationError(f"{type(self).__name__}: expected x with {mm.dim_x} values")
        za, Ra = self.prepare(z, R)
        bits = -1 if mask is None else mask_bits(mask, self.dim)
        used = _k.meas_select(self.iparams, za, Ra, bits)
        y, H = _k.meas_residual(
            mm.kernel_id, mm.dim_dx, self.iparams, self.fparams, xa, za, used, True
        )
        return y, H, _k.meas_noise(Ra, used), used

    def used_components(
        self, z: ArrayLike, R: ArrayLike, mask: MaskLike | None = None
    ) -> NDArray[np.int64]:
        """Indices (covariance order) of the components an update would use."""
        return self.linearize(self.motion_model.initial_state(), z, R, mask)[3]

    def __repr__(self) -> str:
        names = [c for i, c in enumerate(self.components) if self.mask >> i & 1]
        return f"{type(self).__name__}(motion={self.motion_model.name!r}, mask={names})"


class Pose3DMeasurement(MeasurementModel):
    """Pose3D: z = [x, y, z, qw, qx, qy, qz]; covariance (x, y, z, rotation error x, y, z)."""

    kind = _k.MEAS_POSE
    message = MessageKind.POSE3D
    components = _components(message)
    value_size = _value_size(message)
    needs = COMPONENT_KINEMATICS[message]

    def __init__(
        self,
        motion_model: MotionModel,
        mask: MaskLike | None = None,
        R_body_sensor: ArrayLike | None = None,
        t_body_sensor: ArrayLike | None = None,
        *,
        yaw_offset_rad: float = 0.0,
        yaw_offset_state: str | None = None,
    ) -> None:
        super().__init__(motion_model, mask, R_body_sensor, t_body_sensor, is3d=True)
        self._bind_yaw_offset(yaw_offset_rad, yaw_offset_state)


class Pose2DMeasurement(MeasurementModel):
    """Pose2D: z = [x, y, yaw]."""

    kind = _k.MEAS_POSE
    message = MessageKind.POSE2D
    components = _components(message)
    value_size = _value_size(message)
    needs = COMPONENT_KINEMATICS[message]

    def __init__(
        self,
        motion_model: MotionModel,
        mask: MaskLike | None = None,
        R_body_sensor: ArrayLike | None = None,
        t_body_sensor: ArrayLike | None = None,
        *,
        yaw_offset_rad: float = 0.0,
        yaw_offset_state: str | None = None,
    ) -> None:
        super().__init__(motion_model, mask, R_body_sensor, t_body_sensor, is3d=False)
        self._bind_yaw_offset(yaw_offset_rad, yaw_offset_state)


class Twist3DMeasurement(MeasurementModel):
    """Twist3D: z = [vx, vy, vz, roll_rate, pitch_rate, yaw_rate] in the sensor frame."""

    kind = _k.MEAS_TWIST
    message = MessageKind.TWIST3D
    components: tuple[str, ...] = _components(message)
    value_size = _value_size(message)
    needs: tuple[str | None, ...] = COMPONENT_KINEMATICS[message]

    def __init__(
        self,
        motion_model: MotionModel,
        mask: MaskLike | None = None,
        R_body_sensor: ArrayLike | None = None,
        t_body_sensor: ArrayLike | None = None,
    ) -> None:
        super().__init__(motion_model, mask, R_body_sensor, t_body_sensor, is3d=True)
        self._check_lever_arm()

    def _check_lever_arm(self) -> None:
        # with a lever arm the sensor's velocity depends on ω: the model must hold it
        lin = any(self.mask >> i & 1 for i in range(2 if self.dim == 3 else 3))
        if (
            lin
            and np.any(self.t_body_sensor)
            and "angular_velocity" not in self.motion_model.kinematics
        ):
            raise EstimationError(
                f"{type(self).__name__}: a lever arm t_body_sensor needs the angular velocity, "
                f"which motion model {self.motion_model.name!r} does not hold"
            )


class Twist2DMeasurement(Twist3DMeasurement):
    """Twist2D: z = [vx, vy, yaw_rate] in the sensor frame."""

    message = MessageKind.TWIST2D
    components: tuple[str, ...] = _components(message)
    value_size = _value_size(message)
    needs: tuple[str | None, ...] = COMPONENT_KINEMATICS[message]

    def __init__(
        self,
        motion_model: MotionModel,
        mask: MaskLike | None = None,
        R_body_sensor: ArrayLike | None = None,
        t_body_sensor: ArrayLike | None = None,
    ) -> None:
        MeasurementModel.__init__(
            self, motion_model, mask, R_body_sensor, t_body_sensor, is3d=False
        )
        self._check_lever_arm()


class Accel3DMeasurement(MeasurementModel):
    """Accel3D: z = [ax, ay, az, ·, ·, ·] in the sensor frame; angular components unsupported.

    Args:
        gravity_removed: True if the message has gravity removed; False if it is the specific
            force an accelerometer reads (then h adds −R_wsᵀ g_w).
    """

    kind = _k.MEAS_ACCEL
    message = MessageKind.ACCEL3D
    components: tuple[str, ...] = _components(message)
    value_size = _value_size(message)
    needs: tuple[str | None, ...] = COMPONENT_KINEMATICS[message]

    def __init__(
        self,
        motion_model: MotionModel,
        mask: MaskLike | None = None,
        R_body_sensor: ArrayLike | None = None,
        t_body_sensor: ArrayLike | None = None,
        *,
        gravity_removed: bool = True,
        gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
    ) -> None:
        super().__init__(
            motion_model,
            mask,
            R_body_sensor,
            t_body_sensor,
            is3d=self.value_size == 6,
            gravity_removed=gravity_removed,
            gravity_m_s2=gravity_m_s2,
        )


class Accel2DMeasurement(Accel3DMeasurement):
    """Accel2D: z = [ax, ay, ·] in the sensor frame (yaw acceleration unsupported)."""

    message = MessageKind.ACCEL2D
    components: tuple[str, ...] = _components(message)
    value_size = _value_size(message)
    needs: tuple[str | None, ...] = COMPONENT_KINEMATICS[message]


class RangeMeasurement(MeasurementModel):
    """Range [m] from the sensor (at t_body_sensor) to a beacon at a known world position.

    h(x) = s ‖p + R_wb t_bs − b‖ + c: the range scale s and bias c [m] are fixed values
    (``scale``, ``bias_m``) or states of the motion model, named by ``scale_state`` and
    ``bias_state`` (e.g. an :class:`~vind.models.Augmented` model's ``radio.range_scale``);
    H then has the columns ∂h/∂s = ‖·‖ and ∂h/∂c = 1 besides the geometry's.

    Args:
        motion_model: the motion model whose state is observed.
        beacon_world: the beacon's position in the world frame [m].
        t_body_sensor: the antenna's lever arm in the body frame [m].
        scale, bias_m: the fixed scale (> 0) and bias used when not estimated.
        scale_state, bias_state: names of the states holding the scale and the bias, or None.
    """

    kind = _k.MEAS_RANGE
    message = MessageKind.RANGE
    components = _components(message)
    # z is the range alone: the beacon's position is the model's (``beacon_world``), so the
    # message's optional beacon position is not part of the measured vector
    value_size = len(components)
    needs = COMPONENT_KINEMATICS[message]

    def __init__(
        self,
        motion_model: MotionModel,
        beacon_world: ArrayLike,
        t_body_sensor: ArrayLike | None = None,
        *,
        scale: float = 1.0,
        bias_m: float = 0.0,
        scale_state: str | None = None,
        bias_state: str | None = None,
    ) -> None:
        b = np.array(beacon_world, dtype=np.float64).reshape(-1)
        if b.size != 3 or not np.all(np.isfinite(b)):
            raise EstimationError(
                f"RangeMeasurement.beacon_world: expected 3 finite values, got {b}"
            )
        if (
            t_body_sensor is not None
            and np.any(t_body_sensor)
            and "orientation" not in motion_model.kinematics
        ):
            raise EstimationError("RangeMeasurement: a lever arm needs the orientation")
        if not (math.isfinite(scale) and scale > 0.0):
            raise EstimationError(f"RangeMeasurement.scale: expected a value > 0, got {scale}")
        if not math.isfinite(bias_m):
            raise EstimationError(f"RangeMeasurement.bias_m: expected a finite value, got {bias_m}")
        super().__init__(motion_model, None, None, t_body_sensor, extra=b.tolist())
        self.beacon_world = b
        self.scale = float(scale)
        self.bias_m = float(bias_m)
        self.scale_state = scale_state
        self.bias_state = bias_state
        self.fparams[_k.FP_RANGE_SCALE] = self.scale
        self.fparams[_k.FP_RANGE_BIAS] = self.bias_m
        for name, ix, idx in (
            (scale_state, _k.IP_RANGE_SCALE_X, _k.IP_RANGE_SCALE_DX),
            (bias_state, _k.IP_RANGE_BIAS_X, _k.IP_RANGE_BIAS_DX),
        ):
            if name is None:
                self.iparams[ix] = self.iparams[idx] = -1
                continue
            if name not in motion_model.state_names or name not in motion_model.error_names:
                raise EstimationError(
                    f"RangeMeasurement: motion model {motion_model.name!r} has no state "
                    f"{name!r} (an Augmented model holds calibration states); states are "
                    + ", ".join(motion_model.state_names)
                )
            self.iparams[ix] = motion_model.state_names.index(name)
            self.iparams[idx] = motion_model.error_names.index(name)
        if scale_state is not None and scale_state == bias_state:
            raise EstimationError("RangeMeasurement: the scale and the bias need two states")

    @property
    def models_scale_and_bias(self) -> bool:
        """True if h includes a scale or bias (estimated, or fixed other than 1 and 0): the
        readings are then fused raw, not corrected by the range stream."""
        ip = self.iparams
        return bool(
            ip[_k.IP_RANGE_SCALE_X] >= 0
            or ip[_k.IP_RANGE_BIAS_X] >= 0
            or self.scale != 1.0
            or self.bias_m != 0.0
        )


class LinearMeasurement(MeasurementModel):
    """z = H x with H of shape (m, dim_x); for a vector state (dim_x = dim_dx)."""

    kind = _k.MEAS_LINEAR

    def __init__(
        self, motion_model: MotionModel, H: ArrayLike, mask: MaskLike | None = None
    ) -> None:
        Hm = np.array(H, dtype=np.float64)
        if Hm.ndim != 2 or Hm.shape[1] != motion_model.dim_x:
            raise EstimationError(
                f"LinearMeasurement: expected H of shape (m, {motion_model.dim_x}), got {Hm.shape}"
            )
        if motion_model.dim_x != motion_model.dim_dx:
            raise EstimationError("LinearMeasurement: needs a vector state (no manifold part)")
        m = Hm.shape[0]
        self.components = tuple(f"z{i}" for i in range(m))
        self.value_size = m
        self.H_matrix: FloatArray = np.ascontiguousarray(Hm)
        super().__init__(motion_model, mask)
        self.fparams = np.ascontiguousarray(Hm.reshape(-1))

    def _available_bits(self, motion_model: MotionModel) -> int:
        return (1 << len(self.components)) - 1


#: The measurement model of each message kind (the one kind -> class map).
MEASUREMENT_CLASSES: Final[Mapping[MessageKind, type[MeasurementModel]]] = MappingProxyType(
    {
        cls.message: cls
        for cls in (
            Pose2DMeasurement,
            Pose3DMeasurement,
            Twist2DMeasurement,
            Twist3DMeasurement,
            Accel2DMeasurement,
            Accel3DMeasurement,
            RangeMeasurement,
        )
        if cls.message is not None
    }
)
assert set(MEASUREMENT_CLASSES) == set(MessageKind), "every message kind has a measurement model"


def measurement_class(kind: MessageKind | str) -> type[MeasurementModel]:
    """The measurement model class of a message kind (a :class:`MessageKind` or its name,
    ``"Pose3D"`` or ``"vind.v1.Pose3D"``).

    Raises:
        EstimationError: not a message kind.
    """
    if not isinstance(kind, MessageKind):
        try:
            kind = kind_from_name(str(kind))
        except ValueError as err:
            raise EstimationError(str(err)) from None
    return MEASUREMENT_CLASSES[kind]


#: Measurement model constructors by lower-case name: every kind's (``pose3d``...) and
#: ``linear``.
MEASUREMENT_MODELS: Final[Mapping[str, Callable[..., MeasurementModel]]] = MappingProxyType(
    {
        **{kind.value.lower(): cls for kind, cls in MEASUREMENT_CLASSES.items()},
        "linear": LinearMeasurement,
    }
)


def measurement_model_from_name(
    name: str, motion_model: MotionModel, **params: Any
) -> MeasurementModel:
    """A measurement model by name (``pose3d``, ``Pose3D`` or ``vind.v1.Pose3D`` alike)."""
    key = name.removeprefix("vind.v1.").lower()
    try:
        cls = MEASUREMENT_MODELS[key]
    except KeyError:
        raise EstimationError(
            f"unknown measurement model {name!r}; expected one of "
            + ", ".join(sorted(MEASUREMENT_MODELS))
        ) from None
    try:
        return cls(motion_model, **params)
    except TypeError as err:
        raise EstimationError(f"measurement model {name!r}: {err}") from err
