"""Motion models: the time update x' = f(x, u, dt) with its Jacobian F and process noise Q.

A motion model is configuration: a kernel id, parameter arrays and names. The mathematics is in
:mod:`vind.models.kernels` (numba), shared by every filter; the methods here (``f``, ``F``,
``Q``, ``boxplus``, ``boxminus``) call the same kernels and exist for tests, diagnostics and
callers that need a single evaluation.

State layouts (``state_names``; ``error_names`` when the covariance is smaller than the state):

The state names, error-state names, angles, inputs and kernel ids of the built-in models come
from the layout table (:data:`vind.layouts.MOTION_LAYOUTS`):

* ``planar_imu``: [x, y, vx, vy, yaw, b_accx, b_accy, b_r]; u = [a_x, a_y, ω_z] (body IMU).
* ``imu3d``: [px py pz, vx vy vz (world), qw qx qy qz, b_a xyz, b_g xyz]; 15-dim error state
  [δp, δv, δθ (body), δb_a, δb_g]; u = [a_x, a_y, a_z, ω_x, ω_y, ω_z] (body IMU).
* ``omni3d``: robot_localization's [x y z, roll pitch yaw, vx vy vz, vroll vpitch vyaw,
  ax ay az] (velocities, rates and accelerations in the body frame); no input.
* ``cv2d``: [x, y, yaw, vx, vy, yaw_rate] (velocity in the body frame); no input.
* ``unicycle2d``: [x, y, yaw, v, yaw_rate]; no input.
* ``linear``: x' = F x + B u with fixed per-step F, B, Q.

:class:`Augmented` appends random-walk states (sensor calibration: a range scale and bias) to
any of these: the base's layout followed by the extra states, in x and in δx.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import EstimationError
from vind.layouts import MOTION_LAYOUTS, MotionLayout
from vind.models import kernels as _k

__all__ = [
    "KINEMATIC_QUANTITIES",
    "Augmented",
    "Cv2D",
    "Imu3D",
    "LinearMotionModel",
    "MotionModel",
    "Omni3D",
    "PlanarImu",
    "PointCa2D",
    "PointCa3D",
    "PointCv2D",
    "PointCv3D",
    "PointMass",
    "Unicycle2D",
]

FloatArray = NDArray[np.float64]

#: Names of the body quantities a motion model can expose to rigid-body measurement models.
KINEMATIC_QUANTITIES = (
    "position",
    "orientation",
    "linear_velocity",
    "angular_velocity",
    "linear_acceleration",
)

_EMPTY = np.zeros(0)
_F64 = np.dtype(np.float64)


def _vector(value: ArrayLike, size: int, what: str) -> FloatArray:
    a = np.array(value, dtype=np.float64).reshape(-1)
    if a.size != size:
        raise EstimationError(f"{what}: expected {size} values, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise EstimationError(f"{what}: expected finite values, got {a.tolist()}")
    return a


def _noise_matrix(value: ArrayLike | None, default: Sequence[float], what: str) -> FloatArray:
    n = len(default)
    if value is None:
        return np.diag(np.asarray(default, dtype=np.float64))
    a = np.array(value, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.ndim == 1:
        if a.size != n:
            raise EstimationError(f"{what}: expected {n} diagonal values, got {a.size}")
        a = np.diag(a)
    if a.shape != (n, n):
        raise EstimationError(f"{what}: expected shape ({n}, {n}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise EstimationError(f"{what}: expected finite values")
    a = 0.5 * (a + a.T)
    if np.linalg.eigvalsh(a).min() < 0.0:
        raise EstimationError(f"{what}: expected a positive semi-definite matrix")
    return np.ascontiguousarray(a)


class MotionModel:
    """Base of every motion model: configuration of one kernel of :mod:`vind.models.kernels`.

    Attributes:
        name: registry name.
        kernel_id: ``MOTION_*`` id dispatched inside the numba kernels.
        state_names: names of the entries of x, shape (dim_x,).
        error_names: names of the covariance components, shape (dim_dx,); equal to
            ``state_names`` except for a manifold state (quaternion → 3 rotation errors).
        angle_indices: indices in x (and δx) of the wrapped angle components.
        input_names: names of the entries of u (empty: the model takes no input).
        kinematics: which of :data:`KINEMATIC_QUANTITIES` a measurement model can read.
        params: float parameters of the kernel.
        Qc: process noise: continuous-time density (Q = Q_c dt) for the vector models, per-step
            Q for ``linear``, unused by ``imu3d`` (which builds Q from its noise densities).
    """

    name: str = ""
    kernel_id: int = -1
    state_names: tuple[str, ...] = ()
    error_names: tuple[str, ...] = ()
    angle_indices: tuple[int, ...] = ()
    input_names: tuple[str, ...] = ()
    kinematics: frozenset[str] = frozenset()
    #: the table's layout of a built-in model (None for ``linear`` and models without one)
    layout: MotionLayout | None = None

    def __init_subclass__(cls, layout: MotionLayout | None = None, **kwargs: Any) -> None:
        """``class M(MotionModel, layout=MOTION_LAYOUTS["m"])`` takes its names, kernel id,
        angles, inputs and kinematics from the layout table."""
        super().__init_subclass__(**kwargs)
        if layout is None:
            return
        cls.layout = layout
        cls.name = layout.name
        cls.kernel_id = layout.kernel_id
        cls.state_names = layout.states
        cls.error_names = layout.error_states
        cls.angle_indices = layout.angle_indices
        cls.input_names = layout.inputs
        cls.kinematics = layout.kinematics

    def __init__(self, params: FloatArray, Qc: FloatArray) -> None:
        self.params: FloatArray = np.ascontiguousarray(params, dtype=np.float64)
        self.Qc: FloatArray = np.ascontiguousarray(Qc, dtype=np.float64)
        #: size of the state vector x
        self.dim_x: int = len(self.state_names)
        #: size of the error state δx (and of P)
        self.dim_dx: int = len(self.error_names)
        self._u0 = np.zeros(max(len(self.input_names), 1))
        self._u_shape = (len(self.input_names),)

    @property
    def dim_u(self) -> int:
        return len(self.input_names)

    def index(self, name: str) -> int:
        """Index of a state component by name (``EstimationError`` naming the choices)."""
        try:
            return self.state_names.index(name)
        except ValueError:
            raise EstimationError(
                f"{self.name}: no state named {name!r}; states are {', '.join(self.state_names)}"
            ) from None

    # -- argument coercion shared with the filters -------------------------------------------

    def input_array(self, u: ArrayLike | None) -> FloatArray:
        """u as the float64 vector the kernels take (zeros if the model has no input)."""
        if u is None:
            if self.dim_u:
                raise EstimationError(
                    f"{self.name}: needs an input u = [{', '.join(self.input_names)}]"
                )
            return self._u0
        if type(u) is np.ndarray and u.dtype is _F64 and u.shape == self._u_shape:
            return u
        a = np.array(u, dtype=np.float64).reshape(-1)
        if a.size != self.dim_u:
            if self.dim_u == 0:
                return self._u0
            raise EstimationError(
                f"{self.name}: expected u with {self.dim_u} entries "
                f"[{', '.join(self.input_names)}], got {a.size}"
            )
        return a

    # -- single evaluations (the filters call the kernels directly) --------------------------

    def transition(
        self, x: ArrayLike, u: ArrayLike | None, dt_s: float
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """x' = f(x, u, dt), F = ∂(f(x ⊞ δx) ⊟ f(x))/∂δx and the discrete Q of the step."""
        xa = _vector(x, self.dim_x, "x")
        ua = self.input_array(u)
        xn, F = _k.motion_f(self.kernel_id, self.params, xa, ua, float(dt_s), True)
        Q = _k.motion_Q(self.kernel_id, self.params, self.Qc, xa, ua, float(dt_s))
        return xn, F, Q

    def f(self, x: ArrayLike, u: ArrayLike | None, dt_s: float) -> FloatArray:
        """x' = f(x, u, dt), shape (dim_x,)."""
        return self.transition(x, u, dt_s)[0]

    def F(self, x: ArrayLike, u: ArrayLike | None, dt_s: float) -> FloatArray:
        """F = ∂(f(x ⊞ δx) ⊟ f(x))/∂δx, shape (dim_dx, dim_dx)."""
        return self.transition(x, u, dt_s)[1]

    def Q(self, x: ArrayLike, u: ArrayLike | None, dt_s: float) -> FloatArray:
        """Discrete process noise of one step, shape (dim_dx, dim_dx)."""
        return self.transition(x, u, dt_s)[2]

    def boxplus(self, x: ArrayLike, dx: ArrayLike) -> FloatArray:
        """x ⊞ δx (angles wrapped, quaternion q ⊗ Exp(δθ))."""
        xa = _vector(x, self.dim_x, "x")
        return _k.boxplus(self.kernel_id, xa, _vector(dx, self.dim_dx, "dx"))

    def boxminus(self, x1: ArrayLike, x2: ArrayLike) -> FloatArray:
        """x1 ⊟ x2, shape (dim_dx,)."""
        x1a = _vector(x1, self.dim_x, "x1")
        return _k.boxminus(self.kernel_id, x1a, _vector(x2, self.dim_x, "x2"))

    def body_kinematics(
        self, x: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """What a rigid-body sensor sees of state x, with its Jacobian.

        Returns p_world (3), R_world_body (3, 3), v_body (3), ω_body (3), a_body (3) and
        J = ∂(p, δθ, v_b, ω_b, a_b)/∂δx of shape (15, dim_dx) (rows ``K_P``, ``K_TH``, ``K_V``,
        ``K_W``, ``K_A`` of :mod:`vind.models.kernels`). Quantities the model does not hold
        (see ``kinematics``) are zero with zero rows.
        """
        p, R, vb, wb, ab, J = _k.kinematics(
            self.kernel_id, _vector(x, self.dim_x, "x"), self.dim_dx
        )
        return p, R, vb, wb, ab, J

    def initial_state(self) -> FloatArray:
        """A neutral state: zeros (identity quaternion for ``imu3d``)."""
        return np.zeros(self.dim_x)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(name={self.name!r}, dim_x={self.dim_x}, dim_dx={self.dim_dx})"
        )


class PlanarImu(MotionModel, layout=MOTION_LAYOUTS["planar_imu"]):
    """Planar IMU-driven model (x, y, velocity and heading driven by a body-frame IMU).

    Time update for one step with inputs held constant, heading taken at mid-interval
    (second-order accurate in dt):

        ψ̇ = ω_z − b_r,   ψ_m = ψ + ½ ψ̇ dt,   a_w = R(ψ_m) (a − b_acc)
        p' = p + v dt + ½ a_w dt²,   v' = v + a_w dt,   ψ' = wrap(ψ + ψ̇ dt),   b' = b

    Process noise Q = Q_c dt with Q_c diagonal (8) [units²/s of each state], default 10⁻² I.
    """

    def __init__(self, Qc: ArrayLike | None = None) -> None:
        super().__init__(np.zeros(1), _noise_matrix(Qc, [1e-2] * 8, "planar_imu.Qc"))


class Imu3D(MotionModel, layout=MOTION_LAYOUTS["imu3d"]):
    """3D IMU-driven strapdown model with a quaternion and a 15-dim error state.

    x = [p (3), v_world (3), q_wxyz (4), b_a (3), b_g (3)], δx = [δp, δv, δθ, δb_a, δb_g] with the
    orientation error in the body frame (q_true = q ⊗ Exp(δθ)): no gimbal lock.
    u = [a_m (3), ω_m (3)] accelerometer (specific force) and gyro readings, body frame.

        a = a_m − b_a,   ω = ω_m − b_g,   a_w = R(q) a + g_w,   g_w = (0, 0, −g)
        p' = p + v dt + ½ a_w dt²,   v' = v + a_w dt,   q' = q ⊗ Exp(ω dt),   b' = b

    Process noise from the noise densities (continuous white noise integrated over dt):
    Q_pp = σ_a² dt³/3, Q_pv = σ_a² dt²/2, Q_vv = σ_a² dt, Q_θθ = σ_g² dt, Q_ba = σ_ba² dt,
    Q_bg = σ_bg² dt (each times I₃).

    Args:
        accel_noise_density: σ_a [m/s²/√Hz].
        gyro_noise_density: σ_g [rad/s/√Hz].
        accel_bias_random_walk: σ_ba [m/s³/√Hz].
        gyro_bias_random_walk: σ_bg [rad/s²/√Hz].
        gravity_m_s2: g [m/s²].
    """

    def __init__(
        self,
        accel_noise_density: float = 2e-3,
        gyro_noise_density: float = 2e-4,
        accel_bias_random_walk: float = 3e-4,
        gyro_bias_random_walk: float = 2e-5,
        gravity_m_s2: float = 9.80665,
    ) -> None:
        prm = _vector(
            [
                gravity_m_s2,
                accel_noise_density,
                gyro_noise_density,
                accel_bias_random_walk,
                gyro_bias_random_walk,
            ],
            5,
            "imu3d parameters",
        )
        if np.any(prm < 0.0):
            raise EstimationError(f"imu3d: noise densities and gravity must be ≥ 0, got {prm}")
        super().__init__(prm, np.zeros((15, 15)))

    @property
    def gravity_m_s2(self) -> float:
        return float(self.params[0])

    def initial_state(self) -> FloatArray:
        x = np.zeros(16)
        x[6] = 1.0
        return x


_OMNI_DEFAULT_Q = (
    0.05, 0.05, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025, 0.04, 0.01, 0.01, 0.02, 0.01, 0.01, 0.015,
)  # fmt: skip


class Omni3D(MotionModel, layout=MOTION_LAYOUTS["omni3d"]):
    """robot_localization's omnidirectional 15-state model (constant body acceleration).

    x = [x y z, roll pitch yaw, vx vy vz, vroll vpitch vyaw, ax ay az]; velocities, angular rates
    and accelerations in the body frame, R = Rz(yaw) Ry(pitch) Rx(roll):

        p' = p + R (v dt + ½ a dt²),   rpy' = wrap(rpy + T(roll, pitch) ω dt),   v' = v + a dt

    with T the body-rate → Euler-rate matrix. Process noise Q = Q_c dt (robot_localization's
    default Q_c if not given). ``two_d`` holds z, roll, pitch, vz, vroll, vpitch and az at zero
    (their F rows are zero and their variance is held at 10⁻⁹, so P stays definite), as
    robot_localization's two_d_mode.
    """

    def __init__(self, Qc: ArrayLike | None = None, two_d: bool = False) -> None:
        super().__init__(
            np.array([1.0 if two_d else 0.0]), _noise_matrix(Qc, _OMNI_DEFAULT_Q, "omni3d.Qc")
        )
        self.two_d = bool(two_d)


class Cv2D(MotionModel, layout=MOTION_LAYOUTS["cv2d"]):
    """Planar constant velocity with the velocity in the body frame (omni model in 2D).

    p' = p + R(ψ) v_b dt,   ψ' = wrap(ψ + ψ̇ dt),   v_b' = v_b,   ψ̇' = ψ̇;   Q = Q_c dt
    """

    def __init__(self, Qc: ArrayLike | None = None) -> None:
        super().__init__(
            np.zeros(1), _noise_matrix(Qc, (0.05, 0.05, 0.06, 0.025, 0.025, 0.02), "cv2d.Qc")
        )


class Unicycle2D(MotionModel, layout=MOTION_LAYOUTS["unicycle2d"]):
    """Unicycle: forward speed v and yaw rate, heading at mid-interval.

    x' = x + v cos(ψ + ½ψ̇dt) dt,   y' = y + v sin(ψ + ½ψ̇dt) dt,   ψ' = wrap(ψ + ψ̇ dt)
    """

    def __init__(self, Qc: ArrayLike | None = None) -> None:
        super().__init__(
            np.zeros(1), _noise_matrix(Qc, (0.05, 0.05, 0.06, 0.05, 0.02), "unicycle2d.Qc")
        )


class PointMass(MotionModel):
    """Point mass with constant velocity or acceleration, world frame: truly linear.

    x = [p, v] (constant velocity) or [p, v, a] (constant acceleration), one entry per axis.
    The transition is exact for any dt, x' = Φ(dt) x with Φ = exp(A dt) (A shifts each
    derivative onto the one below it), and so is the noise: Q = ∫₀^dt Φ(s) Q_c Φ(s)ᵀ ds with Q_c
    the white-noise densities of the states, by default on the highest derivative alone (the
    continuous white-noise acceleration or jerk model). It has no orientation: the velocities
    and accelerations its sensors measure are world-frame ones.
    """

    dim = 0
    order = 0

    def __init__(self, Qc: ArrayLike | None = None) -> None:
        n = self.dim * self.order
        default = [0.0] * (n - self.dim) + [1.0] * self.dim
        super().__init__(
            np.array([float(self.dim), float(self.order)]),
            _noise_matrix(Qc, default, f"{self.name}.Qc"),
        )

    def transition_matrix(self, dt_s: float) -> FloatArray:
        """Φ(dt) (the state does not enter: the model is linear)."""
        return self.F(np.zeros(self.dim_x), None, dt_s)


class PointCv2D(PointMass, layout=MOTION_LAYOUTS["point_cv2d"]):
    """Planar point mass, constant velocity: x = [x, y, vx, vy] (world frame)."""

    dim = 2
    order = 2


class PointCa2D(PointMass, layout=MOTION_LAYOUTS["point_ca2d"]):
    """Planar point mass, constant acceleration: x = [x, y, vx, vy, ax, ay] (world frame)."""

    dim = 2
    order = 3


class PointCv3D(PointMass, layout=MOTION_LAYOUTS["point_cv3d"]):
    """Point mass in 3D, constant velocity: x = [x, y, z, vx, vy, vz] (world frame)."""

    dim = 3
    order = 2


class PointCa3D(PointMass, layout=MOTION_LAYOUTS["point_ca3d"]):
    """Point mass in 3D, constant acceleration: x = [p, v, a] (world frame, 9 states)."""

    dim = 3
    order = 3


class LinearMotionModel(MotionModel):
    """Linear discrete-time model x' = F x + B u with per-step noise Q (dt_s is not used)."""

    name = "linear"
    kernel_id = _k.MOTION_LINEAR

    def __init__(
        self,
        F: ArrayLike,
        Q: ArrayLike,
        B: ArrayLike | None = None,
        state_names: Sequence[str] | None = None,
    ) -> None:
        Fm = np.array(F, dtype=np.float64)
        if Fm.ndim != 2 or Fm.shape[0] != Fm.shape[1]:
            raise EstimationError(f"linear: F must be square, got shape {Fm.shape}")
        n = Fm.shape[0]
        Bm = np.zeros((n, 0)) if B is None else np.array(B, dtype=np.float64).reshape(n, -1)
        self.state_names = tuple(state_names) if state_names else tuple(f"x{i}" for i in range(n))
        if len(self.state_names) != n:
            raise EstimationError(f"linear: {len(self.state_names)} state names for {n} states")
        self.error_names = self.state_names
        self.input_names = tuple(f"u{i}" for i in range(Bm.shape[1]))
        self.F_matrix: FloatArray = np.ascontiguousarray(Fm)
        self.B_matrix: FloatArray = np.ascontiguousarray(Bm)
        prm = np.concatenate([[n, Bm.shape[1]], Fm.reshape(-1), Bm.reshape(-1)])
        super().__init__(prm, _noise_matrix(Q, [0.0] * n, "linear.Q"))


class Augmented(MotionModel):
    """A motion model with k random-walk states appended (calibration states).

    x = [x_base, c₁ … c_k], δx = [δx_base, δc₁ … δc_k]; the base model's time update, inputs,
    kinematics and angles apply to the head, the extra states follow a random walk:

        c' = c,   F = blockdiag(F_base, I_k),   Q = blockdiag(Q_base, diag(σ² dt))

    with σ the random-walk density of each extra state [unit/√s]. Measurement models read the
    extra states by index (e.g. :class:`~vind.models.RangeMeasurement`'s scale and bias); the
    kernels see the base's id plus ``MOTION_AUGMENTED``.

    Args:
        base: the motion model to extend (not itself augmented).
        extra_names: names of the extra states, e.g. ``("radio.range_scale",
            "radio.range_bias_m")``; they must differ from the base's state names.
        random_walk: σ of each extra state [unit/√s], ≥ 0.
        initial: neutral value of each extra state (``initial_state``), default 0.
    """

    def __init__(
        self,
        base: MotionModel,
        extra_names: Sequence[str],
        random_walk: ArrayLike,
        initial: ArrayLike | None = None,
    ) -> None:
        if isinstance(base, Augmented) or base.kernel_id >= _k.MOTION_AUGMENTED:
            raise EstimationError("Augmented: the base model is already augmented")
        names = tuple(str(n) for n in extra_names)
        k = len(names)
        if k == 0:
            raise EstimationError("Augmented: expected at least one extra state")
        clash = sorted(
            set(names) & set(base.state_names) | {n for n in names if names.count(n) > 1}
        )
        if clash:
            raise EstimationError(f"Augmented: state names must be unique, repeated: {clash}")
        sigma = _vector(random_walk, k, "Augmented.random_walk")
        if np.any(sigma < 0.0):
            raise EstimationError(
                f"Augmented.random_walk: expected densities ≥ 0, got {sigma.tolist()}"
            )
        self.base = base
        self.extra_names = names
        self.random_walk: FloatArray = sigma
        self.extra_initial: FloatArray = (
            np.zeros(k) if initial is None else _vector(initial, k, "Augmented.initial")
        )
        self.name = base.name
        self.kernel_id = base.kernel_id + _k.MOTION_AUGMENTED
        self.state_names = base.state_names + names
        self.error_names = base.error_names + names
        self.angle_indices = base.angle_indices
        self.input_names = base.input_names
        self.kinematics = base.kinematics
        self.two_d = bool(getattr(base, "two_d", False))
        prm = np.concatenate([base.params, sigma, [base.dim_x, base.dim_dx, k]])
        super().__init__(prm, base.Qc)

    def extra_index(self, name: str) -> tuple[int, int]:
        """(index in x, index in δx) of an extra state."""
        if name not in self.extra_names:
            raise EstimationError(
                f"Augmented: no extra state {name!r}; extra states are "
                + ", ".join(self.extra_names)
            )
        i = self.extra_names.index(name)
        return self.base.dim_x + i, self.base.dim_dx + i

    def initial_state(self) -> FloatArray:
        return np.concatenate([self.base.initial_state(), self.extra_initial])

    def __repr__(self) -> str:
        return (
            f"Augmented({self.base!r}, extra={list(self.extra_names)}, "
            f"random_walk={self.random_walk.tolist()})"
        )
