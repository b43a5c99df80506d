"""Ground-truth trajectories with exact derivatives.

A :class:`Trajectory` is a rigid body's motion, defined for every real time ``t_s`` (float
seconds on the reference clock; :meth:`Trajectory.evaluate_ns` takes integer nanoseconds). It is
built from smooth scalar :class:`Signal` primitives whose derivatives are analytic, so that
velocity, acceleration, angular velocity and angular acceleration are exact (no finite
differences) and the IMU signals derived from them are consistent with the pose.

Frames (docs/conventions.md): world ``map`` is z up; the body ``base_link`` is x forward, y
left, z up; ``q_wxyz`` is ``q_world_body`` (rotates body vectors into the world). Gravity is
``g_w = (0, 0, -9.80665)`` m/s², so an accelerometer at rest reads ``+9.80665`` along body z.

Two generators reproduce the design paper's settings:

- :func:`pioneer_lab_path`: a differential-drive robot (velocity along body x only, yaw rate)
  driving a rounded rectangle of about 6 m x 4 m at 0.3-0.5 m/s on a lab floor (planar).
- :func:`drone_path_3d`: a 3D motion rotating about all axes, for calibration.

Both start at rest at ``t = 0``, ramp up smoothly, move, ramp down and are at rest again at
``t = duration_s``; they are at rest (constant pose) outside ``[0, duration_s]``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.sim._rotation import matrix_from_quat, quat_from_euler_zyx, yaw_from_quat

FloatArray = NDArray[np.float64]

__all__ = [
    "GRAVITY_M_S2",
    "GRAVITY_W_M_S2",
    "Composite",
    "EulerTrajectory",
    "Harmonics",
    "PlanarCurveTrajectory",
    "Signal",
    "SmoothRamp",
    "Trajectory",
    "TrajectoryState",
    "drone_path_3d",
    "pioneer_lab_path",
]

#: Standard gravity [m/s²].
GRAVITY_M_S2 = 9.80665
#: Gravity in the world frame (z up) [m/s²].
GRAVITY_W_M_S2: FloatArray = np.array([0.0, 0.0, -GRAVITY_M_S2])
GRAVITY_W_M_S2.flags.writeable = False


# --- scalar signals with analytic derivatives ------------------------------------------------


class Signal(ABC):
    """A scalar C³ function of one variable with analytic derivatives up to the third."""

    @abstractmethod
    def derivatives(self, x: FloatArray) -> FloatArray:
        """Value and derivatives at ``x``.

        Args:
            x: points, shape (N,).

        Returns:
            Shape (4, N): f, f', f'', f''' at each point.
        """

    def __call__(self, x: ArrayLike) -> FloatArray:
        out: FloatArray = self.derivatives(np.atleast_1d(np.asarray(x, dtype=np.float64)))[0]
        return out

    def of(self, inner: Signal) -> Composite:
        """The composition ``self ∘ inner`` (``x ↦ self(inner(x))``)."""
        return Composite(self, inner)


@dataclass(frozen=True)
class Harmonics(Signal):
    """``f(x) = offset + slope·x + Σₖ aₖ sin(ωₖ x + φₖ)``.

    Attributes:
        offset: constant term.
        slope: linear term.
        amplitudes: aₖ.
        frequencies: ωₖ (rad per unit of x).
        phases_rad: φₖ.
    """

    offset: float = 0.0
    slope: float = 0.0
    amplitudes: tuple[float, ...] = ()
    frequencies: tuple[float, ...] = ()
    phases_rad: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not len(self.amplitudes) == len(self.frequencies) == len(self.phases_rad):
            raise ValueError(
                "Harmonics: expected as many amplitudes, frequencies and phases, got "
                f"{len(self.amplitudes)}, {len(self.frequencies)}, {len(self.phases_rad)}"
            )

    def derivatives(self, x: FloatArray) -> FloatArray:
        out = np.zeros((4, x.shape[0]))
        out[0] = self.offset + self.slope * x
        out[1] = self.slope
        if self.amplitudes:
            a = np.asarray(self.amplitudes)[:, None]
            w = np.asarray(self.frequencies)[:, None]
            arg = w * x[None, :] + np.asarray(self.phases_rad)[:, None]
            s, c = np.sin(arg), np.cos(arg)
            out[0] += (a * s).sum(axis=0)
            out[1] += (a * w * c).sum(axis=0)
            out[2] = -(a * w**2 * s).sum(axis=0)
            out[3] = -(a * w**3 * c).sum(axis=0)
        return out


@dataclass(frozen=True)
class SmoothRamp(Signal):
    """A time warp τ(t) that starts and stops motion smoothly.

    τ̇ rises from 0 to 1 over ``[start_s, start_s + ramp_s]`` along the smootherstep
    ``g(u) = 6u⁵ − 15u⁴ + 10u³``, stays 1, and falls back to 0 over
    ``[end_s − ramp_s, end_s]``; τ is constant outside ``[start_s, end_s]`` (τ(start_s) = 0).
    τ, τ̇, τ̈ and τ⃛ are continuous, so a signal composed with it keeps its C³ smoothness.

    Attributes:
        start_s: motion starts [s].
        end_s: motion stops [s]; ``end_s − start_s ≥ 2 ramp_s``.
        ramp_s: length of each ramp [s] (> 0).
    """

    start_s: float
    end_s: float
    ramp_s: float

    def __post_init__(self) -> None:
        if not self.ramp_s > 0.0:
            raise ValueError(f"SmoothRamp.ramp_s: expected > 0 s, got {self.ramp_s}")
        if self.end_s - self.start_s < 2.0 * self.ramp_s:
            raise ValueError(
                f"SmoothRamp: expected end_s - start_s ≥ 2 ramp_s = {2.0 * self.ramp_s} s, "
                f"got {self.end_s - self.start_s} s"
            )

    @staticmethod
    def _up(u: FloatArray, r: float) -> FloatArray:
        """τ and derivatives on the rising ramp, u ∈ [0, 1]; τ = r ∫₀ᵘ g."""
        out = np.empty((4, u.shape[0]))
        out[0] = r * u**4 * (u * u - 3.0 * u + 2.5)
        out[1] = u**3 * (6.0 * u * u - 15.0 * u + 10.0)
        out[2] = 30.0 * u**2 * (u - 1.0) ** 2 / r
        out[3] = 60.0 * u * (2.0 * u - 1.0) * (u - 1.0) / r**2
        return out

    def derivatives(self, x: FloatArray) -> FloatArray:
        r = self.ramp_s
        t0, t1 = self.start_s, self.end_s
        cruise_end = t1 - r
        tau_cruise_end = 0.5 * r + (cruise_end - t0 - r)
        out = np.zeros((4, x.shape[0]))
        up = (x > t0) & (x < t0 + r)
        mid = (x >= t0 + r) & (x <= cruise_end)
        down = (x > cruise_end) & (x < t1)
        after = x >= t1
        if up.any():
            out[:, up] = self._up((x[up] - t0) / r, r)
        out[0, mid] = 0.5 * r + (x[mid] - t0 - r)
        out[1, mid] = 1.0
        if down.any():
            u = (x[down] - cruise_end) / r
            g = self._up(u, r)
            out[0, down] = tau_cruise_end + r * u - g[0]  # r ∫₀ᵘ (1 − g)
            out[1, down] = 1.0 - g[1]
            out[2, down] = -g[2]
            out[3, down] = -g[3]
        out[0, after] = tau_cruise_end + 0.5 * r
        return out


@dataclass(frozen=True)
class Composite(Signal):
    """``outer ∘ inner`` by the chain rule (Faà di Bruno to the third order)."""

    outer: Signal
    inner: Signal

    def derivatives(self, x: FloatArray) -> FloatArray:
        g = self.inner.derivatives(x)
        f = self.outer.derivatives(g[0])
        out = np.empty_like(g)
        out[0] = f[0]
        out[1] = f[1] * g[1]  # (f∘g)' = f'(g) g'
        out[2] = f[2] * g[1] ** 2 + f[1] * g[2]  # (f∘g)'' = f'' g'² + f' g''
        out[3] = f[3] * g[1] ** 3 + 3.0 * f[2] * g[1] * g[2] + f[1] * g[3]
        return out


# --- trajectories ----------------------------------------------------------------------------


def _frozen(a: FloatArray) -> FloatArray:
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class TrajectoryState:
    """The true kinematic state of the body at N instants (read-only arrays).

    Attributes:
        t_s: times on the reference clock [s], shape (N,).
        position_m: body origin in the world frame [m], (N, 3).
        velocity_m_s: its velocity in the world frame [m/s], (N, 3).
        accel_m_s2: its acceleration in the world frame (gravity not included) [m/s²], (N, 3).
        q_wxyz: orientation ``q_world_body`` (w, x, y, z), w ≥ 0, (N, 4).
        omega_rad_s: angular velocity of the body in the body frame [rad/s], (N, 3).
        alpha_rad_s2: angular acceleration in the body frame [rad/s²], (N, 3)
            (``d/dt ω_body``; the world-frame one is ``R α``).
    """

    t_s: FloatArray
    position_m: FloatArray
    velocity_m_s: FloatArray
    accel_m_s2: FloatArray
    q_wxyz: FloatArray
    omega_rad_s: FloatArray
    alpha_rad_s2: FloatArray

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def R_world_body(self) -> FloatArray:
        """Rotation matrices ``R_world_body``, (N, 3, 3)."""
        return matrix_from_quat(self.q_wxyz)

    @property
    def yaw_rad(self) -> FloatArray:
        """Heading (ZYX yaw) [rad] in (−π, π], (N,)."""
        return yaw_from_quat(self.q_wxyz)

    @property
    def velocity_body_m_s(self) -> FloatArray:
        """Velocity of the body origin in the body frame ``Rᵀ v`` [m/s], (N, 3)."""
        return np.asarray(np.einsum("nji,nj->ni", self.R_world_body, self.velocity_m_s))

    @property
    def specific_force_m_s2(self) -> FloatArray:
        """What an ideal accelerometer at the body origin reads, ``Rᵀ (a − g)`` [m/s²], (N, 3)."""
        f = np.einsum("nji,nj->ni", self.R_world_body, self.accel_m_s2 - GRAVITY_W_M_S2)
        return np.asarray(f)

    def point(self, r_body_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position, velocity and acceleration (world frame) of a point fixed on the body.

        ``p = p₀ + R r``, ``v = v₀ + R (ω × r)``, ``a = a₀ + R (α × r + ω × (ω × r))``.

        Args:
            r_body_m: the point in the body frame [m], (3,).

        Returns:
            (position_m, velocity_m_s, accel_m_s2), each (N, 3), world frame.
        """
        r = np.asarray(r_body_m, dtype=np.float64).reshape(3)
        R = self.R_world_body
        w, al = self.omega_rad_s, self.alpha_rad_s2
        w_x_r = np.cross(w, r)
        p = self.position_m + R @ r
        v = self.velocity_m_s + np.einsum("nij,nj->ni", R, w_x_r)
        a_b = np.cross(al, r) + np.cross(w, w_x_r)
        a = self.accel_m_s2 + np.einsum("nij,nj->ni", R, a_b)
        return p, v, a


class Trajectory(ABC):
    """A rigid-body motion defined for every time; see the module docstring for frames.

    Subclasses implement :meth:`evaluate`; ``t_start_s`` / ``t_end_s`` is the span that
    scenarios sample (the motion is defined, and smooth, outside it too).
    """

    t_start_s: float
    t_end_s: float

    @abstractmethod
    def evaluate(self, t_s: ArrayLike) -> TrajectoryState:
        """The state at times ``t_s`` [s] (scalar or (N,)); always returns N ≥ 1 rows."""

    def evaluate_ns(self, stamp_ns: ArrayLike) -> TrajectoryState:
        """The state at integer-nanosecond times (reference clock)."""
        ns = np.atleast_1d(np.asarray(stamp_ns))
        if not np.issubdtype(ns.dtype, np.integer):
            raise TypeError(f"evaluate_ns: expected integer nanoseconds, got dtype {ns.dtype}")
        return self.evaluate(ns.astype(np.float64) * 1e-9)

    @property
    def duration_s(self) -> float:
        return self.t_end_s - self.t_start_s

    def sample(self, rate_hz: float) -> TrajectoryState:
        """The state on a regular grid ``t_start_s + k / rate_hz`` over the span (end included
        when it falls on the grid)."""
        n = int(np.floor(self.duration_s * rate_hz + 1e-9)) + 1
        return self.evaluate(self.t_start_s + np.arange(n) / rate_hz)


def _as_times(t_s: ArrayLike) -> FloatArray:
    return np.atleast_1d(np.asarray(t_s, dtype=np.float64)).reshape(-1)


@dataclass(frozen=True, eq=False)
class EulerTrajectory(Trajectory):
    """Position and ZYX Euler angles, each a :class:`Signal` of time.

    ``R_world_body = Rz(yaw) Ry(pitch) Rx(roll)``; the body rates follow analytically:
    ``ω = (φ̇ − sθ ψ̇,  cφ θ̇ + sφ cθ ψ̇,  −sφ θ̇ + cφ cθ ψ̇)`` and its time derivative. Keep
    |pitch| well below π/2.

    Attributes:
        x, y, z: position of the body origin in the world frame [m] as functions of t [s].
        yaw, pitch, roll: Euler angles [rad] as functions of t [s].
        t_start_s, t_end_s: the span.
    """

    x: Signal
    y: Signal
    z: Signal
    yaw: Signal
    pitch: Signal
    roll: Signal
    t_start_s: float = 0.0
    t_end_s: float = 0.0

    def evaluate(self, t_s: ArrayLike) -> TrajectoryState:
        t = _as_times(t_s)
        pos = np.stack([s.derivatives(t) for s in (self.x, self.y, self.z)], axis=-1)  # (4,N,3)
        psi, th, ph = (s.derivatives(t) for s in (self.yaw, self.pitch, self.roll))
        sth, cth = np.sin(th[0]), np.cos(th[0])
        sph, cph = np.sin(ph[0]), np.cos(ph[0])
        dpsi, dth, dph = psi[1], th[1], ph[1]
        ddpsi, ddth, ddph = psi[2], th[2], ph[2]
        omega = np.stack(
            [
                dph - sth * dpsi,
                cph * dth + sph * cth * dpsi,
                -sph * dth + cph * cth * dpsi,
            ],
            axis=-1,
        )
        alpha = np.stack(
            [
                ddph - cth * dth * dpsi - sth * ddpsi,
                -sph * dph * dth
                + cph * ddth
                + (cph * dph * cth - sph * sth * dth) * dpsi
                + sph * cth * ddpsi,
                -cph * dph * dth
                - sph * ddth
                + (-sph * dph * cth - cph * sth * dth) * dpsi
                + cph * cth * ddpsi,
            ],
            axis=-1,
        )
        q = quat_from_euler_zyx(psi[0], th[0], ph[0]).reshape(-1, 4)
        return TrajectoryState(
            _frozen(t.copy()),
            _frozen(pos[0]),
            _frozen(pos[1]),
            _frozen(pos[2]),
            _frozen(q),
            _frozen(omega),
            _frozen(alpha),
        )


@dataclass(frozen=True, eq=False)
class PlanarCurveTrajectory(Trajectory):
    """A non-holonomic planar motion: the body follows a curve c(s) with its x axis tangent.

    ``p(t) = (cx(s(t)), cy(s(t)), z_m)``; heading ``ψ = atan2(cy'(s), cx'(s))``, roll = pitch
    = 0. The velocity is ``c'(s) ṡ``, always along body x (no lateral slip), and the yaw rate is
    ``κₛ(s) ṡ`` with ``κₛ = (cx' cy'' − cy' cx'') / |c'|²``. Requires ``|c'(s)| > 0`` and
    ``ṡ ≥ 0``.

    Attributes:
        cx, cy: the curve in the world plane [m] as functions of the parameter s.
        progress: s as a function of t [s].
        z_m: constant height of the body origin [m].
        t_start_s, t_end_s: the span.
    """

    cx: Signal
    cy: Signal
    progress: Signal
    z_m: float = 0.0
    t_start_s: float = 0.0
    t_end_s: float = 0.0

    def evaluate(self, t_s: ArrayLike) -> TrajectoryState:
        t = _as_times(t_s)
        n = t.shape[0]
        sd = self.progress.derivatives(t)
        cx = Composite(self.cx, self.progress).derivatives(t)
        cy = Composite(self.cy, self.progress).derivatives(t)
        # heading from the curve's own derivatives in s
        xs = self.cx.derivatives(sd[0])
        ys = self.cy.derivatives(sd[0])
        n2 = xs[1] ** 2 + ys[1] ** 2
        cross = xs[1] * ys[2] - ys[1] * xs[2]
        dpsi_ds = cross / n2
        d2psi_ds2 = (xs[1] * ys[3] - ys[1] * xs[3]) / n2 - 2.0 * cross * (
            xs[1] * xs[2] + ys[1] * ys[2]
        ) / n2**2
        psi = np.arctan2(ys[1], xs[1])
        yaw_rate = dpsi_ds * sd[1]
        yaw_accel = d2psi_ds2 * sd[1] ** 2 + dpsi_ds * sd[2]
        zeros = np.zeros(n)
        pos = np.stack([cx[0], cy[0], np.full(n, self.z_m)], axis=-1)
        vel = np.stack([cx[1], cy[1], zeros], axis=-1)
        acc = np.stack([cx[2], cy[2], zeros], axis=-1)
        half = 0.5 * psi
        q = np.stack([np.cos(half), zeros, zeros, np.sin(half)], axis=-1)
        q = np.where(q[:, :1] < 0.0, -q, q)
        omega = np.stack([zeros, zeros, yaw_rate], axis=-1)
        alpha = np.stack([zeros, zeros, yaw_accel], axis=-1)
        return TrajectoryState(
            _frozen(t.copy()),
            _frozen(pos),
            _frozen(vel),
            _frozen(acc),
            _frozen(q),
            _frozen(omega),
            _frozen(alpha),
        )


# --- the two generators ----------------------------------------------------------------------


def _default_ramp_s(duration_s: float, ramp_s: float | None, preferred: float) -> float:
    if not duration_s > 0.0:
        raise ValueError(f"duration_s: expected > 0 s, got {duration_s}")
    return min(preferred, duration_s / 4.0) if ramp_s is None else ramp_s


def pioneer_lab_path(
    duration_s: float = 90.0,
    seed: int = 0,
    *,
    ramp_s: float | None = None,
    z_m: float = 0.0,
) -> PlanarCurveTrajectory:
    """A Pioneer-like differential-drive robot looping a rounded rectangle on a lab floor.

    The curve is ``cx = a (cos s − β cos 3s) / (1 − β)``, ``cy = ± b (sin s + β sin 3s) /
    (1 − β)``: a rounded rectangle spanning ``2a × 2b ≈ 6 m × 4 m`` (corner radius ≈ 0.9 m),
    rotated by a small angle about its centre near the origin. Progress along it is
    ``s = S(s₀ + ω₀ τ(t))`` with ``S(σ) = σ + ε₂ sin 2σ + ε₄ sin 4σ + δ sin(νσ + φ)``, which
    evens the speed between the long and short sides, slows it slightly into the corners and
    adds a slow irregular variation: the cruise speed stays within about 0.3-0.5 m/s (mean
    ≈ 0.4 m/s, yaw rate up to ≈ 0.35 rad/s). τ(t) is a :class:`SmoothRamp`: the robot starts
    from rest at t = 0 and stops at ``duration_s``. Planar: z constant, roll = pitch = 0, the
    velocity is along body x (non-holonomic).

    Args:
        duration_s: length of the run [s] (span ``[0, duration_s]``).
        seed: draws the dimensions, direction (clockwise or not), start point, rotation and
            speed variation.
        ramp_s: length of the start and stop ramps [s]; default ``min(2.5, duration_s / 4)``.
        z_m: height of the body origin [m].
    """
    ramp = _default_ramp_s(duration_s, ramp_s, 2.5)
    rng = np.random.default_rng(seed)
    a = 3.0 + rng.uniform(-0.15, 0.15)
    b = 2.0 + rng.uniform(-0.15, 0.15)
    beta = rng.uniform(0.06, 0.09)
    direction = 1.0 if rng.random() < 0.5 else -1.0
    rot = rng.uniform(-0.1, 0.1)
    cx0, cy0 = rng.uniform(-0.2, 0.2, size=2)
    s0 = rng.uniform(0.0, 2.0 * np.pi)
    eps2 = rng.uniform(0.08, 0.11)
    eps4 = rng.uniform(-0.025, -0.005)
    delta = rng.uniform(0.02, 0.05)
    nu = rng.uniform(0.6, 0.9)
    phi = rng.uniform(0.0, 2.0 * np.pi)
    speed_mps = rng.uniform(0.37, 0.41)
    # ω₀ from the mean of |c'(S(σ))| S'(σ) over one loop, for the drawn mean speed
    grid = np.linspace(0.0, 2.0 * np.pi, 4001)[:-1]
    k = 1.0 / (1.0 - beta)
    # the curve before rotation, then rotated by `rot` about the origin and shifted
    ux = Harmonics(0.0, 0.0, (a * k, -a * beta * k), (1.0, 3.0), (np.pi / 2, np.pi / 2))
    uy = Harmonics(0.0, 0.0, (direction * b * k, direction * b * beta * k), (1.0, 3.0), (0, 0))
    warp = Harmonics(0.0, 1.0, (eps2, eps4, delta), (2.0, 4.0, nu), (0.0, 0.0, phi))
    w = warp.derivatives(grid)
    dx, dy = ux.derivatives(w[0])[1], uy.derivatives(w[0])[1]
    omega0 = speed_mps / float(np.mean(np.hypot(dx, dy) * w[1]))
    cr, sr = np.cos(rot), np.sin(rot)
    cx = Harmonics(
        cx0,
        0.0,
        (cr * a * k, -cr * a * beta * k, -sr * direction * b * k, -sr * direction * b * beta * k),
        (1.0, 3.0, 1.0, 3.0),
        (np.pi / 2, np.pi / 2, 0.0, 0.0),
    )
    cy = Harmonics(
        cy0,
        0.0,
        (sr * a * k, -sr * a * beta * k, cr * direction * b * k, cr * direction * b * beta * k),
        (1.0, 3.0, 1.0, 3.0),
        (np.pi / 2, np.pi / 2, 0.0, 0.0),
    )
    # cos(x) = sin(x + π/2): the cosine terms are phase-shifted sines
    sigma = Harmonics(s0, omega0).of(SmoothRamp(0.0, duration_s, ramp))
    return PlanarCurveTrajectory(
        cx, cy, warp.of(sigma), z_m=z_m, t_start_s=0.0, t_end_s=float(duration_s)
    )


def drone_path_3d(
    duration_s: float = 30.0,
    seed: int = 0,
    *,
    ramp_s: float | None = None,
) -> EulerTrajectory:
    """A smooth 3D motion with rotation about every axis, for calibration.

    Position and ZYX Euler angles are each a sum of two sinusoids with seeded amplitudes,
    frequencies and phases, composed with a :class:`SmoothRamp` (at rest at 0 and
    ``duration_s``). Figures (cruise): position within about ±1.5 m in x, y and 1.5 ± 0.6 m
    in z; accelerations of 2-6 m/s² peak on every axis; roll and pitch within ±0.8 rad, yaw
    ±1.6 rad about a random heading; body rates of 2-4 rad/s peak on every axis.

    Args:
        duration_s: length of the run [s] (span ``[0, duration_s]``).
        seed: draws the amplitudes, frequencies and phases.
        ramp_s: length of the start and stop ramps [s]; default ``min(2.0, duration_s / 4)``.
    """
    ramp = _default_ramp_s(duration_s, ramp_s, 2.0)
    rng = np.random.default_rng(seed)
    tau = SmoothRamp(0.0, duration_s, ramp)

    def harmonics(
        offset: float, amps: tuple[tuple[float, float], ...], freqs: tuple[tuple[float, float], ...]
    ) -> Signal:
        a = tuple(float(rng.uniform(lo, hi)) for lo, hi in amps)
        w = tuple(float(rng.uniform(lo, hi)) for lo, hi in freqs)
        ph = tuple(float(p) for p in rng.uniform(0.0, 2.0 * np.pi, size=len(a)))
        return Harmonics(offset, 0.0, a, w, ph).of(tau)

    x = harmonics(0.0, ((0.8, 1.1), (0.2, 0.35)), ((1.3, 1.9), (2.8, 3.6)))
    y = harmonics(0.0, ((0.8, 1.1), (0.2, 0.35)), ((1.1, 1.7), (3.0, 4.0)))
    z = harmonics(1.5, ((0.25, 0.4), (0.1, 0.2)), ((2.0, 2.8), (3.5, 4.5)))
    yaw = harmonics(
        float(rng.uniform(-np.pi, np.pi)), ((0.9, 1.2), (0.25, 0.4)), ((1.5, 2.2), (3.5, 5.0))
    )
    pitch = harmonics(0.0, ((0.35, 0.5), (0.1, 0.2)), ((2.5, 3.5), (4.5, 6.0)))
    roll = harmonics(0.0, ((0.4, 0.55), (0.1, 0.2)), ((2.8, 3.6), (5.0, 6.5)))
    return EulerTrajectory(x, y, z, yaw, pitch, roll, t_start_s=0.0, t_end_s=float(duration_s))
