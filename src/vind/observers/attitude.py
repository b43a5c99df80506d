"""An inertial-frame complementary attitude filter (gyro + accelerometer [+ magnetometer]).

Vind's own attitude estimator, built on the ideas VQF published (D. Laidig, T. Seel, "VQF:
Highly accurate IMU orientation estimation with bias estimation and magnetic disturbance
rejection", Information Fusion 91, 2023) and written anew for numba:

1. **Strapdown.** The bias-corrected gyro is integrated exactly into ``q_I_body``, the attitude
   relative to an almost inertial frame I (it drifts only with the gyro's errors).
2. **Inclination.** The accelerometer, rotated into I, passes a second-order Butterworth
   low-pass of time constant ``tau_acc_s``. In I, linear accelerations average out (their
   integral is a velocity change) while gravity stays, so the filtered vector is the up
   direction of I, with little of the motion in it. The inclination correction ``q_E'_I`` is
   the full rotation that takes it to the world's up: the low-pass is the only time constant.
   ``acc_dist_ref_m2_s4`` optionally lengthens the low-pass while ``|a|`` departs from ``g``
   (accelerometer disturbance gating; off by default: tuning on BROAD trial 21 chose off).
3. **Heading.** The magnetometer, levelled by the first two steps, gives the heading offset δ
   about the vertical, low-passed with ``tau_mag_s`` (a fast start averages the first samples).
   Magnetic disturbance rejection: the field's norm and dip angle are compared with a reference
   learnt while undisturbed; beyond ``mag_norm_rel_th`` / ``mag_dip_th_rad`` the magnetometer is
   not used; a different field that stays steady for ``mag_new_s`` becomes the new reference.
4. **Gyro bias.** At rest (gyro and accelerometer within ``rest_gyr_rad_s`` /
   ``rest_acc_m_s2`` of their own 0.5 s low-pass for ``rest_s``) the gyro's low-pass is the
   bias, filtered with ``tau_rest_bias_s``. In motion the inclination (``k_bias_1_s``) and the
   heading (``k_bias_mag_1_s``) corrections are integrated into it, as Mahony's integral term
   does, and it is clipped to ``bias_max_rad_s``.

The attitude is ``q_world_body = q_z(δ) ⊗ q_E'_I ⊗ q_I_body`` (w, x, y, z), world ENU (z up; with
a magnetometer, y towards magnetic north; without, the heading starts at zero and is the gyro's
integral). Conventions of sensors and bias as :mod:`vind.observers.mahony`.

The defaults are the gains tuned on BROAD trial 21 (undisturbed fast combined motion) by a grid
search of total 9D error + 6D inclination error; the other BROAD trials were not used to tune
them (``docs/results.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike

from vind.errors import ConfigError, GeometryError
from vind.geometry import FloatArray
from vind.observers import _attitude_kernel as _k
from vind.observers.mahony import _intervals, _sensor_rows

__all__ = [
    "AttitudeFilter",
    "AttitudeFilterConfig",
    "AttitudeTrajectory",
    "attitude_filter_run",
    "inclination_covariance",
]


@dataclass(frozen=True, slots=True)
class AttitudeFilterConfig:
    """Time constants, gains and thresholds of :class:`AttitudeFilter` (see the module text).

    Attributes:
        tau_acc_s: Accelerometer low-pass time constant in the inertial frame (s).
        tau_mag_s: Heading correction time constant (s).
        k_bias_1_s: Bias integrator gain on the inclination correction (1/s), in motion.
        k_bias_mag_1_s: Bias integrator gain on the heading correction (1/s), in motion.
        bias_max_rad_s: Largest bias magnitude the estimate may take (rad/s).
        rest_gyr_rad_s: Rest threshold on the gyro's deviation from its low-pass (rad/s).
        rest_acc_m_s2: Rest threshold on the accelerometer's deviation (m/s²).
        rest_s: How long both must hold for rest (s).
        tau_rest_bias_s: Time constant of the bias estimate at rest (s).
        mag_norm_rel_th: Relative field-norm deviation that counts as disturbed.
        mag_dip_th_rad: Dip-angle deviation that counts as disturbed (rad).
        mag_new_s: A steady new field becomes the reference after this long (s).
        tau_mag_ref_s: Time constant of the reference field's update (s).
        tau_rest_lp_s: Time constant of the rest detection's low-pass filters (s).
        gravity_m_s2: Local gravity, for the accelerometer disturbance (m/s²).
        tau_acc_var_s: Time constant of the disturbance estimate ``(|a| - g)²`` (s).
        acc_dist_ref_m2_s4: Disturbance at which the accelerometer low-pass's time constant
            doubles (m²/s⁴); ``inf`` (the default) turns the gating off.
    """

    tau_acc_s: float = 2.0
    tau_mag_s: float = 30.0
    k_bias_1_s: float = 0.0
    k_bias_mag_1_s: float = 0.0
    bias_max_rad_s: float = math.radians(2.0)
    rest_gyr_rad_s: float = math.radians(2.0)
    rest_acc_m_s2: float = 0.5
    rest_s: float = 1.5
    tau_rest_bias_s: float = 2.0
    mag_norm_rel_th: float = 0.1
    mag_dip_th_rad: float = math.radians(10.0)
    mag_new_s: float = 20.0
    tau_mag_ref_s: float = 30.0
    tau_rest_lp_s: float = 0.5
    gravity_m_s2: float = 9.81
    tau_acc_var_s: float = 1.0
    acc_dist_ref_m2_s4: float = math.inf

    def __post_init__(self) -> None:
        problems: list[str] = []
        for f in fields(self):
            value = getattr(self, f.name)
            ok = isinstance(value, int | float) and not math.isnan(value)
            if f.name == "acc_dist_ref_m2_s4":
                ok = ok and value > 0.0
            elif f.name.startswith(("k_bias", "bias_max")):
                ok = ok and math.isfinite(value) and value >= 0.0
            else:
                ok = ok and math.isfinite(value) and value > 0.0
            if not ok:
                want = ">= 0" if f.name.startswith(("k_bias", "bias_max")) else "> 0"
                problems.append(
                    f"AttitudeFilterConfig.{f.name}: expected a finite number {want}, got {value!r}"
                )
        if problems:
            raise ConfigError("; ".join(problems), problems)

    def parameters(self, use_mag: bool) -> FloatArray:
        """The kernel's parameter vector."""
        p = np.empty(_k.PARAM_SIZE)
        p[_k.P_TAU_ACC] = self.tau_acc_s
        p[_k.P_TAU_MAG] = self.tau_mag_s
        p[_k.P_K_BIAS] = self.k_bias_1_s
        p[_k.P_K_BIAS_MAG] = self.k_bias_mag_1_s
        p[_k.P_BIAS_MAX] = self.bias_max_rad_s
        p[_k.P_REST_GYR] = self.rest_gyr_rad_s
        p[_k.P_REST_ACC] = self.rest_acc_m_s2
        p[_k.P_REST_T] = self.rest_s
        p[_k.P_TAU_REST_BIAS] = self.tau_rest_bias_s
        p[_k.P_MAG_NORM_TH] = self.mag_norm_rel_th
        p[_k.P_MAG_DIP_TH] = self.mag_dip_th_rad
        p[_k.P_MAG_NEW_T] = self.mag_new_s
        p[_k.P_TAU_MAG_REF] = self.tau_mag_ref_s
        p[_k.P_TAU_REST_LP] = self.tau_rest_lp_s
        p[_k.P_USE_MAG] = 1.0 if use_mag else 0.0
        p[_k.P_GRAVITY] = self.gravity_m_s2
        p[_k.P_TAU_ACC_VAR] = self.tau_acc_var_s
        p[_k.P_ACC_DIST_REF] = self.acc_dist_ref_m2_s4
        return p


@dataclass(frozen=True, slots=True)
class AttitudeTrajectory:
    """Result of :func:`attitude_filter_run`.

    Attributes:
        q_wxyz: Attitudes ``q_world_body`` (N, 4); row k is the estimate after sample k.
        bias_rad_s: Gyro-bias estimates (N, 3).
        accel_disturbance_m2_s4: The low-pass of ``(|a| - g)²`` after each sample (N,).
    """

    q_wxyz: FloatArray
    bias_rad_s: FloatArray
    accel_disturbance_m2_s4: FloatArray


def inclination_covariance(
    k_1_s: float,
    gyro_noise_rad_s_sqrt_hz: float,
    accel_disturbance_m2_s4: ArrayLike,
    dt_s: float,
    gravity_m_s2: float = 9.81,
) -> FloatArray:
    """Steady-state variance of a first-order complementary filter's roll/pitch error (rad²).

    The error obeys ``ė = -k e + w_g + k v``: gyro white noise ``w_g`` of density σ_g and the
    accelerometer's direction noise ``v``, white at the sample rate with variance
    ``σ_a² / g²`` (σ_a² the disturbance ``(|a| - g)²``), hence
    ``σ_e² = σ_g² / (2k) + k σ_a² dt / (2 g²)``. It is what a Mahony observer's proportional
    gain (``k = k_P``) or :class:`AttitudeFilter`'s low-pass (``k ≈ 1 / τ_acc``) implies.

    Args:
        k_1_s: The correction gain (1/s), > 0.
        gyro_noise_rad_s_sqrt_hz: The gyro's white-noise density (rad/s/√Hz).
        accel_disturbance_m2_s4: ``(|a| - g)²`` (m²/s⁴), any shape.
        dt_s: Sample period (s).
        gravity_m_s2: Local gravity (m/s²).

    Returns:
        Variances (rad²), the shape of ``accel_disturbance_m2_s4``.
    """
    if not (k_1_s > 0.0 and dt_s > 0.0):
        raise GeometryError(f"k_1_s, dt_s: expected positive numbers, got {k_1_s!r}, {dt_s!r}")
    var_a = np.asarray(accel_disturbance_m2_s4, dtype=np.float64)
    out: FloatArray = gyro_noise_rad_s_sqrt_hz**2 / (2.0 * k_1_s) + k_1_s * var_a * dt_s / (
        2.0 * gravity_m_s2**2
    )
    return out


class AttitudeFilter:
    """The filter's state between samples, for live use (one :meth:`update` per sample).

    The state is a flat float64 vector stepped by a compiled kernel: ~1-2 µs per sample from
    the batch function, a few µs from Python through :meth:`update`.
    """

    def __init__(self, config: AttitudeFilterConfig = AttitudeFilterConfig(), *, use_mag: bool):
        self.config = config
        self.use_mag = use_mag
        self._p = config.parameters(use_mag)
        self._s = np.zeros(_k.STATE_SIZE)
        self._q = np.array([1.0, 0.0, 0.0, 0.0])
        self._g = np.zeros(3)
        self._a = np.zeros(3)
        self._m = np.full(3, np.nan)

    @property
    def initialised(self) -> bool:
        """Whether a usable sample has set the attitude."""
        return bool(self._s[_k.S_INIT] > 0.5)

    @property
    def q_wxyz(self) -> FloatArray:
        """The current attitude ``q_world_body`` (a copy)."""
        return self._q.copy()

    @property
    def bias_rad_s(self) -> FloatArray:
        """The current gyro-bias estimate (rad/s)."""
        return self._s[_k.S_BIAS : _k.S_BIAS + 3].copy()

    @property
    def accel_disturbance_m2_s4(self) -> float:
        """The low-pass of ``(|a| - g)²`` (m²/s⁴)."""
        return float(self._s[_k.S_ACC_VAR])

    @property
    def at_rest(self) -> bool:
        """Whether rest is detected."""
        return bool(self._s[_k.S_REST] > 0.5)

    @property
    def mag_disturbed(self) -> bool:
        """Whether the magnetometer is currently rejected as disturbed."""
        return bool(self._s[_k.S_MAG_DIST] > 0.5)

    def update(
        self,
        gyro_rad_s: ArrayLike,
        accel_m_s2: ArrayLike,
        dt_s: float,
        mag: ArrayLike | None = None,
    ) -> FloatArray:
        """One sample, ``dt_s`` after the previous one; returns the new attitude (a copy).

        Raises:
            GeometryError: Wrong shapes or a negative interval.
        """
        if not (dt_s >= 0.0 and math.isfinite(dt_s)):
            raise GeometryError(f"dt_s: expected a non-negative interval (s), got {dt_s!r}")
        # copied into preallocated buffers: the per-call cost is the kernel's dispatch, not
        # array creation and validation (a live producer calls this at the IMU's rate)
        try:
            self._g[:] = gyro_rad_s
            self._a[:] = accel_m_s2
            if mag is None:
                self._m[:] = np.nan
            else:
                self._m[:] = mag
        except (ValueError, TypeError) as err:
            raise GeometryError(
                f"gyro_rad_s, accel_m_s2, mag: expected 3 real numbers each: {err}"
            ) from err
        _k.attitude_update(self._s, self._p, self._g, self._a, self._m, float(dt_s), self._q)
        return self._q.copy()


def attitude_filter_run(
    gyro_rad_s: ArrayLike,
    accel_m_s2: ArrayLike,
    dt_s: float | ArrayLike | None = None,
    *,
    mag: ArrayLike | None = None,
    config: AttitudeFilterConfig = AttitudeFilterConfig(),
    stamp_ns: ArrayLike | None = None,
) -> AttitudeTrajectory:
    """Runs the filter over N samples (compiled); attitudes, biases and disturbances.

    Args:
        gyro_rad_s: Body angular rates (rad/s), shape ``(N, 3)``; non-finite rows are skipped.
        accel_m_s2: Specific forces in the body frame (m/s²), shape ``(N, 3)``.
        dt_s: Sample period (s) or per-sample intervals ``(N,)`` (``dt_s[k]`` ends at sample k);
            ``None`` requires ``stamp_ns``.
        mag: Magnetic field in the body frame, ``(N, 3)`` (any unit), or ``None`` for 6D.
        config: Time constants and gains.
        stamp_ns: Sample stamps (int ns, non-decreasing), ``(N,)``, instead of ``dt_s``.

    Returns:
        The trajectory; row 0 is the attitude the first sample sets.

    Raises:
        GeometryError: Inconsistent shapes or bad intervals.
    """
    gyr = _sensor_rows(gyro_rad_s, "gyro_rad_s", True)
    acc = _sensor_rows(accel_m_s2, "accel_m_s2", True)
    n = gyr.shape[0]
    if acc.shape[0] != n:
        raise GeometryError(f"accel_m_s2: expected {n} rows like gyro_rad_s, got {acc.shape[0]}")
    if n == 0:
        raise GeometryError("gyro_rad_s: expected at least one sample, got 0")
    if mag is not None:
        mg = _sensor_rows(mag, "mag", True)
        if mg.shape[0] != n:
            raise GeometryError(f"mag: expected {n} rows like gyro_rad_s, got {mg.shape[0]}")
    else:
        mg = np.full((n, 3), np.nan)
    dts = _intervals(n, dt_s, stamp_ns)
    s = np.zeros(_k.STATE_SIZE)
    Q = np.empty((n, 4))
    B = np.empty((n, 3))
    V = np.empty(n)
    _k.attitude_batch(s, config.parameters(mag is not None), gyr, acc, mg, dts, Q, B, V)
    return AttitudeTrajectory(Q, B, V)
