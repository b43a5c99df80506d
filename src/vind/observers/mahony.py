"""Mahony's explicit complementary filter: attitude and gyro bias from gyro + accelerometer (+ mag).

Reference: R. Mahony, T. Hamel, J.-M. Pflimlin, "Nonlinear complementary filters on the special
orthogonal group", IEEE TAC 53(5), 2008, eqs. (32) and (48).

Frames and conventions:

- The attitude is ``q_world_body`` (w, x, y, z): it rotates body-frame vectors into the world
  frame, which is ENU (z up; with a magnetometer, y towards magnetic north). This matches the
  ``ahrs`` package and the BROAD dataset's reference (``opt_quat``, IMU → ENU).
- ``gyro_rad_s`` is the body angular rate; ``accel_m_s2`` is the specific force in the body frame
  (at rest it points up, ``+9.81`` on a level IMU's z axis); ``mag`` is the magnetic field in the
  body frame in any unit (only its direction is used).
- Bias convention: ``gyro = ω + bias``; the observer's ``bias_rad_s`` estimates it.

One step with ``v̂_a = R̂ᵀ e_z`` the predicted gravity direction (and ``v̂_m`` the predicted
magnetic direction, when a magnetometer is used)::

    ω_mes = â × v̂_a (+ m̂ × v̂_m)          # innovation, â = a/|a|, m̂ = m/|m|
    b ← b - k_I ω_mes dt                  # bias integrator (updated before use)
    Ω = gyro - b + k_P ω_mes              # corrected rate
    q ← q ⊗ exp(Ω dt)                     # mode "exact"
    q ← normalise(q + ½ q ⊗ (0, Ω) dt)    # mode "ahrs"

Two modes:

``"ahrs"``
    Reproduces ``ahrs.filters.Mahony`` (ahrs 0.4) step for step: explicit Euler integration
    followed by normalisation; a sample whose gyro reads exactly zero leaves the state unchanged;
    without a usable accelerometer sample the gyro is integrated *without* bias compensation.
``"exact"`` (default)
    The better-behaved variant: exact integration of a constant rate over the step
    (``q ⊗ exp(Ω dt)``), bias compensation whether or not the accelerometer is usable, a zero
    gyro reading is an ordinary measurement (so a perfectly static IMU still converges), and
    non-finite samples are dropped instead of turning the state into NaN (a non-finite gyro
    skips the step; a non-finite or zero accelerometer / magnetometer skips that correction).

Row ``k`` of a batch result is the attitude at sample ``k``. Sample 0 only sets the initial
attitude (from ``config.q0_wxyz`` or, if that is ``None``, from sample 0's accelerometer and
magnetometer); sample ``k >= 1`` is integrated over the interval ``dt_s[k]`` that ends at it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from vind.errors import ConfigError, GeometryError
from vind.geometry import FloatArray, as_vectors, quat_from_euler_zyx, quat_from_matrix
from vind.geometry.checks import as_float_array
from vind.observers._jit import jit

__all__ = [
    "MahonyConfig",
    "MahonyMode",
    "MahonyState",
    "MahonyTrajectory",
    "attitude_from_accel",
    "attitude_from_accel_mag",
    "mahony_batch",
    "mahony_initial_state",
    "mahony_run",
    "mahony_update",
]

MahonyMode = Literal["exact", "ahrs"]
"""Discretisation and sample-handling variant; see the module docstring."""


def _frozen_vector(x: ArrayLike, n: int, name: str) -> FloatArray:
    v = as_vectors(x, n, name)
    if v.shape != (n,):
        raise GeometryError(f"{name}: expected shape ({n},), got {v.shape}")
    out = v.copy()
    out.flags.writeable = False
    return out


@dataclass(frozen=True, slots=True)
class MahonyConfig:
    """Gains, initial state and sampling of a Mahony observer.

    Attributes:
        kp: Proportional gain ``k_P`` (rad/s per unit of innovation), ``>= 0``.
        ki: Integral gain ``k_I`` (rad/s² per unit of innovation), ``>= 0``.
        q0_wxyz: Initial attitude ``q_world_body`` (w, x, y, z), normalised on use; ``None``
            estimates it from the first accelerometer (+ magnetometer) sample.
        bias0_rad_s: Initial gyro-bias estimate (rad/s), shape ``(3,)``.
        dt_s: Sample period (s) used when a call gives no ``dt_s``; ``None`` requires one.
        mode: ``"exact"`` (default) or ``"ahrs"``; see the module docstring.
    """

    kp: float = 1.0
    ki: float = 0.3
    q0_wxyz: tuple[float, float, float, float] | None = None
    bias0_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    dt_s: float | None = None
    mode: MahonyMode = "exact"

    def __post_init__(self) -> None:
        problems: list[str] = []
        for name in ("kp", "ki"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
                problems.append(
                    f"MahonyConfig.{name}: expected a finite number >= 0, got {value!r}"
                )
        if self.dt_s is not None and not (math.isfinite(self.dt_s) and self.dt_s > 0.0):
            problems.append(f"MahonyConfig.dt_s: expected a positive period (s), got {self.dt_s!r}")
        if self.mode not in ("exact", "ahrs"):
            problems.append(f"MahonyConfig.mode: expected 'exact' or 'ahrs', got {self.mode!r}")
        if self.q0_wxyz is not None:
            q = np.asarray(self.q0_wxyz, dtype=np.float64)
            if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-12:
                problems.append(
                    "MahonyConfig.q0_wxyz: expected 4 finite numbers (w, x, y, z) of non-zero "
                    f"norm, got {self.q0_wxyz!r}"
                )
        b = np.asarray(self.bias0_rad_s, dtype=np.float64)
        if b.shape != (3,) or not np.all(np.isfinite(b)):
            problems.append(
                f"MahonyConfig.bias0_rad_s: expected 3 finite numbers, got {self.bias0_rad_s!r}"
            )
        if problems:
            raise ConfigError("; ".join(problems), problems)

    @property
    def exact(self) -> bool:
        """Whether the ``"exact"`` mode is selected."""
        return self.mode == "exact"


@dataclass(frozen=True, slots=True)
class MahonyState:
    """The observer's state after a sample.

    Attributes:
        q_wxyz: Attitude ``q_world_body`` (w, x, y, z), unit, shape ``(4,)``.
        bias_rad_s: Gyro-bias estimate (rad/s), shape ``(3,)``.
    """

    q_wxyz: FloatArray
    bias_rad_s: FloatArray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        q = _frozen_vector(self.q_wxyz, 4, "q_wxyz")
        n = float(np.linalg.norm(q))
        if n < 1e-12:
            raise GeometryError("q_wxyz: expected a non-zero quaternion (w, x, y, z), got 0")
        if abs(n - 1.0) > 1e-12:
            q = _frozen_vector(q / n, 4, "q_wxyz")
        object.__setattr__(self, "q_wxyz", q)
        object.__setattr__(self, "bias_rad_s", _frozen_vector(self.bias_rad_s, 3, "bias_rad_s"))


@dataclass(frozen=True, slots=True)
class MahonyTrajectory:
    """Result of :func:`mahony_run`.

    Attributes:
        q_wxyz: Attitudes ``q_world_body``, shape ``(N, 4)``; row k is the state at sample k.
        bias_rad_s: Gyro-bias estimates (rad/s), shape ``(N, 3)``.
    """

    q_wxyz: FloatArray
    bias_rad_s: FloatArray

    @property
    def final_state(self) -> MahonyState:
        """The state after the last sample, to continue with :func:`mahony_update`."""
        return MahonyState(self.q_wxyz[-1], self.bias_rad_s[-1])


# --- initial attitude -------------------------------------------------------------------------


def attitude_from_accel(accel_m_s2: ArrayLike) -> FloatArray:
    """Attitude ``q_world_body`` with zero yaw that makes a resting IMU read ``accel_m_s2``.

    Roll ``= atan2(a_y, a_z)``, pitch ``= atan2(-a_x, √(a_y² + a_z²))``, yaw = 0; equal to
    ``ahrs.common.orientation.acc2q``.

    Args:
        accel_m_s2: Specific force in the body frame (m/s²), shape ``(..., 3)``, non-zero.

    Returns:
        Unit quaternion(s) (w, x, y, z), shape ``(..., 4)``.

    Raises:
        GeometryError: Wrong shape, non-finite values or a zero vector.
    """
    a = as_vectors(accel_m_s2, 3, "accel_m_s2")
    if np.any(np.linalg.norm(a, axis=-1) == 0.0):
        raise GeometryError("accel_m_s2: expected a non-zero specific force, got (0, 0, 0)")
    roll = np.arctan2(a[..., 1], a[..., 2])
    pitch = np.arctan2(-a[..., 0], np.hypot(a[..., 1], a[..., 2]))
    return quat_from_euler_zyx(np.zeros_like(roll), pitch, roll)


def attitude_from_accel_mag(accel_m_s2: ArrayLike, mag: ArrayLike) -> FloatArray:
    """Attitude ``q_world_body`` (world ENU) from one accelerometer and magnetometer sample.

    East is ``m × a``, up is ``a``, north is ``up × east`` (all in the body frame); these are
    the rows of ``R_world_body``. Same result as ``ahrs.common.orientation.am2q`` (frame ENU),
    computed with Shepperd's method so it stays accurate at every attitude.

    Args:
        accel_m_s2: Specific force in the body frame (m/s²), shape ``(..., 3)``.
        mag: Magnetic field in the body frame (any unit), shape ``(..., 3)``, not parallel to
            ``accel_m_s2``.

    Returns:
        Unit quaternion(s) (w, x, y, z), ``w >= 0``, shape ``(..., 4)``.

    Raises:
        GeometryError: Wrong shapes, non-finite values, or parallel/zero vectors.
    """
    a = as_vectors(accel_m_s2, 3, "accel_m_s2")
    m = as_vectors(mag, 3, "mag")
    east = np.cross(m, a)
    n_east = np.linalg.norm(east, axis=-1, keepdims=True)
    n_a = np.linalg.norm(a, axis=-1, keepdims=True)
    if np.any(n_east <= 1e-12 * n_a * np.linalg.norm(m, axis=-1, keepdims=True)) or np.any(
        n_a == 0.0
    ):
        raise GeometryError(
            "accel_m_s2, mag: expected non-zero, non-parallel vectors (heading is undefined "
            "when the magnetic field is parallel to gravity)"
        )
    east = east / n_east
    up = a / n_a
    north = np.cross(up, east)
    R_world_body = np.stack([east, north, up], axis=-2)
    return quat_from_matrix(R_world_body, atol=None)


# --- the kernel -------------------------------------------------------------------------------


@jit
def _step(
    q: FloatArray,
    b: FloatArray,
    g: FloatArray,
    a: FloatArray,
    m: FloatArray,
    use_mag: bool,
    dt: float,
    kp: float,
    ki: float,
    exact: bool,
) -> None:
    """One observer step; updates ``q`` (4,) and ``b`` (3,) in place."""
    gx, gy, gz = g[0], g[1], g[2]
    if exact:
        if not (math.isfinite(gx) and math.isfinite(gy) and math.isfinite(gz)) or dt <= 0.0:
            return
    elif gx * gx + gy * gy + gz * gz == 0.0:
        return
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    ox, oy, oz = gx, gy, gz
    ax, ay, az = a[0], a[1], a[2]
    a_norm = math.sqrt(ax * ax + ay * ay + az * az)
    if a_norm > 0.0 and (not exact or math.isfinite(a_norm)):
        ax /= a_norm
        ay /= a_norm
        az /= a_norm
        # R = R_world_body(q); v̂_a = Rᵀ e_z is R's last row.
        r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
        r01 = 2.0 * (qx * qy - qw * qz)
        r02 = 2.0 * (qx * qz + qw * qy)
        r10 = 2.0 * (qx * qy + qw * qz)
        r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
        r12 = 2.0 * (qy * qz - qw * qx)
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qw * qx + qy * qz)
        r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
        # ω_mes = â × v̂_a
        ex = ay * r22 - az * r21
        ey = az * r20 - ax * r22
        ez = ax * r21 - ay * r20
        if use_mag:
            mx, my, mz = m[0], m[1], m[2]
            m_norm = math.sqrt(mx * mx + my * my + mz * mz)
            if m_norm > 0.0 and (not exact or math.isfinite(m_norm)):
                mx /= m_norm
                my /= m_norm
                mz /= m_norm
                # h = R m (field in the world frame); reference (0, |h_xy|, h_z) points north.
                hx = r00 * mx + r01 * my + r02 * mz
                hy = r10 * mx + r11 * my + r12 * mz
                hz = r20 * mx + r21 * my + r22 * mz
                by = math.sqrt(hx * hx + hy * hy)
                bz = hz
                # v̂_m = Rᵀ (0, by, bz), normalised
                vx = r10 * by + r20 * bz
                vy = r11 * by + r21 * bz
                vz = r12 * by + r22 * bz
                v_norm = math.sqrt(vx * vx + vy * vy + vz * vz)
                vx /= v_norm
                vy /= v_norm
                vz /= v_norm
                # ω_mes += m̂ × v̂_m
                ex += my * vz - mz * vy
                ey += mz * vx - mx * vz
                ez += mx * vy - my * vx
        # b ← b - k_I ω_mes dt;  Ω = gyro - b + k_P ω_mes
        b[0] += -ki * ex * dt
        b[1] += -ki * ey * dt
        b[2] += -ki * ez * dt
        ox = gx - b[0] + kp * ex
        oy = gy - b[1] + kp * ey
        oz = gz - b[2] + kp * ez
    elif exact:
        ox = gx - b[0]
        oy = gy - b[1]
        oz = gz - b[2]
    if exact:
        # q ← q ⊗ exp(Ω dt): rotation by angle |Ω| dt about Ω.
        rx, ry, rz = ox * dt, oy * dt, oz * dt
        theta = math.sqrt(rx * rx + ry * ry + rz * rz)
        if theta < 1e-4:
            t2 = theta * theta
            k = 0.5 - t2 / 48.0 + t2 * t2 / 3840.0
        else:
            k = math.sin(0.5 * theta) / theta
        dw = math.cos(0.5 * theta)
        dx, dy, dz = k * rx, k * ry, k * rz
        nw = qw * dw - qx * dx - qy * dy - qz * dz
        nx = qw * dx + qx * dw + qy * dz - qz * dy
        ny = qw * dy - qx * dz + qy * dw + qz * dx
        nz = qw * dz + qx * dy - qy * dx + qz * dw
    else:
        # q ← q + ½ q ⊗ (0, Ω) dt
        h = 0.5 * dt
        nw = qw + h * (-qx * ox - qy * oy - qz * oz)
        nx = qx + h * (qw * ox + qy * oz - qz * oy)
        ny = qy + h * (qw * oy - qx * oz + qz * ox)
        nz = qz + h * (qw * oz + qx * oy - qy * ox)
    n = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    q[0] = nw / n
    q[1] = nx / n
    q[2] = ny / n
    q[3] = nz / n


@jit
def _run(
    q0: FloatArray,
    b0: FloatArray,
    gyr: FloatArray,
    acc: FloatArray,
    mag: FloatArray,
    use_mag: bool,
    dts: FloatArray,
    kp: float,
    ki: float,
    exact: bool,
    Q: FloatArray,
    B: FloatArray,
) -> None:
    """Runs the observer over all samples, writing ``Q`` (N, 4) and ``B`` (N, 3)."""
    q = q0.copy()
    b = b0.copy()
    n = gyr.shape[0]
    Q[0, :] = q
    B[0, :] = b
    for k in range(1, n):
        _step(q, b, gyr[k], acc[k], mag[k], use_mag, dts[k], kp, ki, exact)
        Q[k, :] = q
        B[k, :] = b


# --- the public functions ---------------------------------------------------------------------


def _sensor_rows(x: ArrayLike, name: str, allow_non_finite: bool) -> FloatArray:
    try:
        arr = np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise GeometryError(f"{name}: expected an (N, 3) array of real numbers") from err
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise GeometryError(f"{name}: expected shape (N, 3), got {arr.shape}")
    if not allow_non_finite and not np.all(np.isfinite(arr)):
        raise GeometryError(
            f"{name}: expected finite values in mode 'ahrs' (mode 'exact' skips non-finite "
            f"samples), got {int(np.count_nonzero(~np.isfinite(arr)))} non-finite"
        )
    return arr


def _intervals(
    n: int,
    dt_s: float | ArrayLike | None,
    stamp_ns: ArrayLike | None,
    default_dt_s: float | None = None,
    default_name: str = "",
) -> FloatArray:
    """Per-sample intervals ``dts[k]`` (s) ending at sample k; ``dts[0]`` is unused.
    ``default_dt_s`` (named ``default_name`` in errors) stands in when neither is given."""
    if dt_s is not None and stamp_ns is not None:
        raise GeometryError("dt_s, stamp_ns: expected at most one of them, got both")
    if stamp_ns is not None:
        stamps = np.asarray(stamp_ns)
        if stamps.shape != (n,) or not np.issubdtype(stamps.dtype, np.integer):
            raise GeometryError(
                f"stamp_ns: expected ({n},) integer nanoseconds, got {stamps.shape} "
                f"of {stamps.dtype}"
            )
        d = np.diff(stamps.astype(np.int64))
        if np.any(d < 0):
            i = int(np.argmax(d < 0)) + 1
            raise GeometryError(
                f"stamp_ns: expected non-decreasing stamps, got stamp_ns[{i}] = {stamps[i]} "
                f"< stamp_ns[{i - 1}] = {stamps[i - 1]}"
            )
        return np.concatenate([[0.0], d.astype(np.float64) * 1e-9])
    if dt_s is None:
        if default_dt_s is None:
            also = f" (and {default_name} is None)" if default_name else ""
            raise GeometryError(
                f"dt_s: expected a sample period, per-sample intervals or stamp_ns, got none{also}"
            )
        dt_s = default_dt_s
    d_arr = as_float_array(dt_s, "dt_s")
    if d_arr.ndim == 0:
        if d_arr <= 0.0:
            raise GeometryError(f"dt_s: expected a positive period (s), got {float(d_arr)}")
        return np.full(n, float(d_arr))
    if d_arr.shape != (n,):
        raise GeometryError(f"dt_s: expected a scalar or shape ({n},), got {d_arr.shape}")
    if np.any(d_arr[1:] < 0.0):
        raise GeometryError("dt_s: expected non-negative intervals, got a negative one")
    return np.ascontiguousarray(d_arr)


def mahony_initial_state(
    config: MahonyConfig, accel_m_s2: ArrayLike | None = None, mag: ArrayLike | None = None
) -> MahonyState:
    """The state before the first update: ``config.q0_wxyz`` or the attitude of one sample.

    Args:
        config: Observer configuration.
        accel_m_s2: First accelerometer sample (m/s², (3,)), used when ``config.q0_wxyz`` is
            ``None``.
        mag: First magnetometer sample ((3,), any unit); with it the yaw is magnetic, without
            it the yaw is zero.

    Returns:
        The initial state with ``config.bias0_rad_s``.

    Raises:
        GeometryError: No initial attitude can be formed from the arguments.
    """
    if config.q0_wxyz is not None:
        q = np.asarray(config.q0_wxyz, dtype=np.float64)
    elif accel_m_s2 is None:
        raise GeometryError(
            "accel_m_s2: expected a first accelerometer sample when MahonyConfig.q0_wxyz is None"
        )
    elif mag is None:
        q = attitude_from_accel(accel_m_s2)
    else:
        q = attitude_from_accel_mag(accel_m_s2, mag)
    return MahonyState(q, np.asarray(config.bias0_rad_s, dtype=np.float64))


def mahony_update(
    state: MahonyState,
    gyro_rad_s: ArrayLike,
    accel_m_s2: ArrayLike,
    dt_s: float | None = None,
    *,
    mag: ArrayLike | None = None,
    config: MahonyConfig = MahonyConfig(),
) -> MahonyState:
    """One observer step: the state after a sample taken ``dt_s`` after the previous one.

    Args:
        state: State after the previous sample.
        gyro_rad_s: Body angular rate (rad/s), shape ``(3,)``.
        accel_m_s2: Specific force in the body frame (m/s²), shape ``(3,)``.
        dt_s: Interval since the previous sample (s); ``None`` uses ``config.dt_s``.
        mag: Magnetic field in the body frame ((3,), any unit) or ``None`` for gyro + accel only.
        config: Gains and mode (``q0_wxyz``/``bias0_rad_s`` are not used here).

    Returns:
        The new state.

    Raises:
        GeometryError: Wrong shapes, or no interval given.
    """
    dt = dt_s if dt_s is not None else config.dt_s
    if dt is None or not math.isfinite(dt) or dt < 0.0:
        raise GeometryError(f"dt_s: expected a non-negative interval (s), got {dt!r}")
    finite_ok = config.exact
    g = _sensor_rows(
        np.reshape(np.asarray(gyro_rad_s, dtype=np.float64), (1, -1)), "gyro_rad_s", finite_ok
    )
    a = _sensor_rows(
        np.reshape(np.asarray(accel_m_s2, dtype=np.float64), (1, -1)), "accel_m_s2", finite_ok
    )
    use_mag = mag is not None
    m = (
        _sensor_rows(np.reshape(np.asarray(mag, dtype=np.float64), (1, -1)), "mag", finite_ok)
        if use_mag
        else np.zeros((1, 3))
    )
    q = np.array(state.q_wxyz, dtype=np.float64)
    b = np.array(state.bias_rad_s, dtype=np.float64)
    _step(q, b, g[0], a[0], m[0], use_mag, float(dt), config.kp, config.ki, config.exact)
    return MahonyState(q, b)


def mahony_run(
    gyro_rad_s: ArrayLike,
    accel_m_s2: ArrayLike,
    dt_s: float | ArrayLike | None = None,
    *,
    mag: ArrayLike | None = None,
    config: MahonyConfig = MahonyConfig(),
    stamp_ns: ArrayLike | None = None,
) -> MahonyTrajectory:
    """Runs the observer over N samples (compiled with numba); attitudes and biases.

    Args:
        gyro_rad_s: Body angular rates (rad/s), shape ``(N, 3)``.
        accel_m_s2: Specific forces in the body frame (m/s²), shape ``(N, 3)``.
        dt_s: Sample period (s), or per-sample intervals of shape ``(N,)`` where ``dt_s[k]``
            ends at sample k (``dt_s[0]`` unused); ``None`` uses ``stamp_ns`` or
            ``config.dt_s``.
        mag: Magnetic field in the body frame, shape ``(N, 3)`` (any unit), or ``None``.
        config: Gains, initial state and mode.
        stamp_ns: Sample stamps (int nanoseconds, non-decreasing), shape ``(N,)``, instead of
            ``dt_s``.

    Returns:
        ``q_wxyz`` (N, 4) and ``bias_rad_s`` (N, 3); row 0 is the initial state.

    Raises:
        GeometryError: Inconsistent shapes, bad intervals, or (mode ``"ahrs"``) non-finite data.
    """
    finite_ok = config.exact
    gyr = _sensor_rows(gyro_rad_s, "gyro_rad_s", finite_ok)
    acc = _sensor_rows(accel_m_s2, "accel_m_s2", finite_ok)
    n = gyr.shape[0]
    if acc.shape[0] != n:
        raise GeometryError(f"accel_m_s2: expected {n} rows like gyro_rad_s, got {acc.shape[0]}")
    if n == 0:
        raise GeometryError("gyro_rad_s: expected at least one sample, got 0")
    use_mag = mag is not None
    if mag is not None:
        mg = _sensor_rows(mag, "mag", finite_ok)
        if mg.shape[0] != n:
            raise GeometryError(f"mag: expected {n} rows like gyro_rad_s, got {mg.shape[0]}")
    else:
        mg = np.zeros((n, 3))
    dts = _intervals(n, dt_s, stamp_ns, config.dt_s, "MahonyConfig.dt_s")
    state0 = mahony_initial_state(config, acc[0], mg[0] if use_mag else None)
    Q = np.empty((n, 4))
    B = np.empty((n, 3))
    _run(
        np.array(state0.q_wxyz),
        np.array(state0.bias_rad_s),
        gyr,
        acc,
        mg,
        use_mag,
        dts,
        float(config.kp),
        float(config.ki),
        config.exact,
        Q,
        B,
    )
    return MahonyTrajectory(Q, B)


def mahony_batch(
    gyro_rad_s: ArrayLike,
    accel_m_s2: ArrayLike,
    dt_s: float | ArrayLike | None = None,
    *,
    mag: ArrayLike | None = None,
    config: MahonyConfig = MahonyConfig(),
    stamp_ns: ArrayLike | None = None,
) -> FloatArray:
    """Attitudes ``q_world_body`` (N, 4) over N samples; :func:`mahony_run` without biases.

    With ``config = MahonyConfig(kp, ki, mode="ahrs")`` and a constant ``dt_s`` the result equals
    ``ahrs.filters.Mahony(gyr, acc, mag, Dt=dt_s, k_P=kp, k_I=ki).Q`` to rounding.

    Args:
        gyro_rad_s: Body angular rates (rad/s), shape ``(N, 3)``.
        accel_m_s2: Specific forces (m/s²), shape ``(N, 3)``.
        dt_s: Sample period (s) or per-sample intervals ``(N,)``; see :func:`mahony_run`.
        mag: Magnetic field, shape ``(N, 3)``, or ``None``.
        config: Gains, initial state and mode.
        stamp_ns: Sample stamps (int ns), shape ``(N,)``, instead of ``dt_s``.

    Returns:
        Unit quaternions (w, x, y, z), shape ``(N, 4)``.
    """
    return mahony_run(
        gyro_rad_s, accel_m_s2, dt_s, mag=mag, config=config, stamp_ns=stamp_ns
    ).q_wxyz
