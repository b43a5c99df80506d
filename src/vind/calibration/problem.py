"""What to calibrate: sensors, what to estimate or fix, initial guesses and solver options.

Plain frozen dataclasses; the YAML configuration is mapped onto them elsewhere.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from vind.calibration.series import Modality
from vind.errors import CalibrationError

__all__ = ["CalibrationOptions", "CalibrationProblem", "InitialGuess", "SensorSpec"]


@dataclass(frozen=True)
class InitialGuess:
    """Known or guessed calibration of one sensor; ``None`` = unknown (initialised from data).

    Attributes:
        translation: lever arm t of T_body_sensor (m), body frame.
        rotation_wxyz: rotation R of T_body_sensor, (w, x, y, z).
        time_offset_s: added to the sensor's stamps to put them on the reference clock (s).
        bias: additive bias in the sensor's value units (gyro/accel: 3, twist: 6).
        world_translation, world_rotation_wxyz: ``T_world_reference`` of a pose/position
            sensor that reports in its own frame (see ``SensorSpec.estimate_world_frame``).
    """

    translation: tuple[float, float, float] | None = None
    rotation_wxyz: tuple[float, float, float, float] | None = None
    time_offset_s: float | None = None
    bias: tuple[float, ...] | None = None
    world_translation: tuple[float, float, float] | None = None
    world_rotation_wxyz: tuple[float, float, float, float] | None = None


@dataclass(frozen=True)
class SensorSpec:
    """One sensor of the problem.

    Attributes:
        modality: what the series measures.
        rigid_with: name of another sensor whose frame and clock this one shares (the
            accelerometer of an IMU with its gyro): it then uses that sensor's extrinsic and
            time offset, and its own ``estimate_*`` flags for them are ignored.
        estimate_rotation, estimate_translation, estimate_time_offset: estimate (True) or keep
            fixed at the initial guess (False). Quantities the modality cannot observe
            (a gyro's lever arm, a position sensor's rotation) are never estimated.
        estimate_bias: estimate a constant additive bias (gyro, accel, twist). None = yes for
            gyro and accel, no for twist.
        initial: initial guess; unknown parts are initialised from the data.
        noise_std: per-component noise standard deviation replacing the series' covariance
            (for data whose covariance is missing or wrong), in residual order.
        estimate_world_frame: a pose3d/position sensor that reports in its own frame (VIO, a
            second motion-capture system): estimate that frame's pose ``T_world_reference`` in
            the world (the frame of the pose/position sensors that do not set this).
        bias_random_walk: when set, the bias is time-varying: a cubic B-spline of the
            sensor's clock with knots ``bias_knot_spacing_s`` apart, under the random-walk
            prior ``(1/T) ∫ ‖ḃ‖²_{Q⁻¹} dt`` with ``Q = diag(bias_random_walk²)`` (one density,
            or one per component; bias unit per √s, e.g. an ASL sensor.yaml's
            ``gyroscope_random_walk``). See :mod:`vind.calibration.bias_spline`.
        bias_knot_spacing_s: knot spacing of a time-varying bias (s).
        known_translation_axes: lever-arm components (0 = x, 1 = y, 2 = z of the body frame)
            held at the initial guess (0 without one) while the others are estimated: what a
            tape measure gives and the motion cannot (the height of a sensor on a robot that
            only drives on a floor and turns about the vertical).
    """

    modality: Modality
    rigid_with: str | None = None
    estimate_rotation: bool = True
    estimate_translation: bool = True
    estimate_time_offset: bool = True
    estimate_bias: bool | None = None
    initial: InitialGuess = field(default_factory=InitialGuess)
    noise_std: tuple[float, ...] | None = None
    estimate_world_frame: bool = False
    bias_random_walk: tuple[float, ...] | None = None
    bias_knot_spacing_s: float = 5.0
    known_translation_axes: tuple[int, ...] = ()

    @property
    def bias_size(self) -> int:
        return {Modality.GYRO: 3, Modality.ACCEL: 3, Modality.TWIST: 6}.get(self.modality, 0)

    @property
    def has_bias(self) -> bool:
        if self.bias_size == 0:
            return False
        if self.estimate_bias is None:
            return self.modality in (Modality.GYRO, Modality.ACCEL)
        return self.estimate_bias


@dataclass(frozen=True)
class CalibrationOptions:
    """Solver, initialisation and model-selection options.

    Attributes:
        spline_order: B-spline order k (4 = cubic; 3 … 6).
        knot_spacings_s: candidate knot spacings Δt (s) for cross-validation, any order; a
            single value skips the cross-validation.
        cv_block_s: length of the interleaved cross-validation time blocks (s); None = half
            the finest candidate spacing, so that every control point keeps identification
            data around it and the validation scores prediction between samples, not
            extrapolation over gaps.
        cv_rel_tol: a finer spacing must lower the validation cost by more than this fraction
            to be preferred.
        cv_exhaustive: evaluate every candidate (True) or stop at the first that does not
            improve (False, faster).
        max_iterations: LM iterations per fit.
        cv_max_iterations: LM iterations per cross-validation fit.
        rel_tolerance: stop when the relative cost decrease of an accepted step is below this.
        cv_rel_tolerance: the same for the cross-validation fits (they only rank spacings).
        cal_step_tolerance: also stop when the cost decrease is below 100 × the tolerance and
            no calibration parameter moved by more than this (rad, m, s, bias units).
        gravity_m_s2: gravity magnitude (m/s²); its direction is estimated when an
            accelerometer is present.
        estimate_gravity: estimate the 2-DoF gravity direction (else fixed to -z of the world).
        max_time_offset_s: search range of the cross-correlation (s).
        init_time_offsets: find unknown time offsets by cross-correlating angular-rate
            magnitudes (or speeds / specific-force magnitudes for sensors without rotation).
        xcorr_dt_s: grid step of the cross-correlation (s).
        warn_rotation_std_deg, warn_translation_std_m, warn_time_offset_std_s: warn when the
            standard deviation of an estimate along its worst direction exceeds these.
        warn_rotation_rate_rad_s: warn when the RMS body rotation rate about some axis is
            below this (the lever arms and rotations are then poorly excited).
        warn_gyro_bias_std_rad_s, warn_accel_bias_std_m_s2: warn when a bias component's std
            exceeds these (twists: the accel limit for the linear, the gyro limit for the
            angular components).
        threads: evaluate the sensors' residuals and Jacobians on this many threads.
        uncertainty: how the reported standard deviations are computed: ``"residuals"``
            (default) the sandwich covariance of the estimator with each sensor's noise
            scaled by its own whitened residuals and their autocorrelation time
            (:mod:`vind.calibration.uncertainty`), which holds when the configured noise is
            wrong or coloured; ``"fisher"`` the Cramér–Rao figure of the configured noise
            (too optimistic whenever that noise is).
    """

    spline_order: int = 4
    knot_spacings_s: tuple[float, ...] = (0.2, 0.1, 0.05, 0.025)
    cv_block_s: float | None = None
    cv_rel_tol: float = 0.02
    cv_exhaustive: bool = False
    max_iterations: int = 30
    cv_max_iterations: int = 12
    rel_tolerance: float = 1e-7
    cv_rel_tolerance: float = 1e-5
    cal_step_tolerance: float = 1e-5
    gravity_m_s2: float = 9.80665
    estimate_gravity: bool = True
    max_time_offset_s: float = 5.0
    init_time_offsets: bool = True
    xcorr_dt_s: float = 0.005
    warn_rotation_std_deg: float = 0.5
    warn_translation_std_m: float = 0.01
    warn_time_offset_std_s: float = 0.002
    warn_rotation_rate_rad_s: float = 0.1
    warn_gyro_bias_std_rad_s: float = 0.005
    warn_accel_bias_std_m_s2: float = 0.05
    threads: int = 2
    uncertainty: str = "residuals"

    def __post_init__(self) -> None:
        if self.uncertainty not in ("residuals", "fisher"):
            raise CalibrationError(
                f"uncertainty: expected 'residuals' or 'fisher', got {self.uncertainty!r}"
            )
        if not 3 <= self.spline_order <= 6:
            raise CalibrationError(
                f"spline_order: expected 3 … 6 (4 = cubic), got {self.spline_order}"
            )
        if not self.knot_spacings_s or any(not s > 0 for s in self.knot_spacings_s):
            raise CalibrationError(
                f"knot_spacings_s: expected positive spacings (s), got {self.knot_spacings_s}"
            )
        if self.cv_block_s is not None and not self.cv_block_s > 0:
            raise CalibrationError(f"cv_block_s: expected a positive time, got {self.cv_block_s}")
        if self.threads < 1:
            raise CalibrationError(f"threads: expected ≥ 1, got {self.threads}")
        if self.max_iterations < 1 or self.cv_max_iterations < 1:
            raise CalibrationError("max_iterations, cv_max_iterations: expected ≥ 1")


@dataclass(frozen=True)
class CalibrationProblem:
    """A calibration problem: sensors, the reference, and options.

    Attributes:
        reference: the sensor that defines the body frame and the reference clock: its
            extrinsic is fixed at its initial guess (identity by default) and its time offset at
            its initial guess (0 by default). Must see rotation (pose3d, twist, gyro, or be
            rigid with such a sensor).
        sensors: name → spec; the names match the series passed to ``calibrate``.
        options: solver options.
    """

    reference: str
    sensors: Mapping[str, SensorSpec]
    options: CalibrationOptions = field(default_factory=CalibrationOptions)

    def group_of(self, name: str) -> str:
        """Name of the sensor whose extrinsic and clock ``name`` uses (itself by default)."""
        seen = {name}
        g = name
        while (nxt := self.sensors[g].rigid_with) is not None:
            if nxt not in self.sensors:
                raise CalibrationError(
                    f"sensor {g!r}: rigid_with names {nxt!r}, which is not a sensor of the problem"
                )
            if nxt in seen:
                raise CalibrationError(f"sensor {name!r}: rigid_with forms a cycle")
            seen.add(nxt)
            g = nxt
        return g

    def validate(self) -> None:
        """Check names, references and the problem's structure.

        Raises:
            CalibrationError: one line naming the sensor and the problem.
        """
        if self.reference not in self.sensors:
            raise CalibrationError(
                f"reference: expected one of the sensors ({', '.join(sorted(self.sensors))}), "
                f"got {self.reference!r}"
            )
        for name, spec in self.sensors.items():
            self.group_of(name)
            g = spec.initial
            if g.rotation_wxyz is not None and abs(np.linalg.norm(g.rotation_wxyz) - 1) > 1e-3:
                raise CalibrationError(
                    f"sensor {name!r}: initial.rotation_wxyz: expected a unit quaternion, got "
                    f"{g.rotation_wxyz}"
                )
            if g.bias is not None and len(g.bias) != spec.bias_size:
                raise CalibrationError(
                    f"sensor {name!r}: initial.bias: expected {spec.bias_size} values, "
                    f"got {len(g.bias)}"
                )
            if spec.noise_std is not None and (
                len(spec.noise_std) != spec.modality.dim or min(spec.noise_std) <= 0
            ):
                raise CalibrationError(
                    f"sensor {name!r}: noise_std: expected {spec.modality.dim} positive values, "
                    f"got {spec.noise_std}"
                )
        for name, spec in self.sensors.items():
            bad_axes = [a for a in spec.known_translation_axes if a not in (0, 1, 2)]
            if bad_axes:
                raise CalibrationError(
                    f"sensor {name!r}: known_translation_axes: expected axes 0, 1, 2 (x, y, z), "
                    f"got {bad_axes}"
                )
            if spec.bias_random_walk is None:
                continue
            if not spec.has_bias:
                raise CalibrationError(
                    f"sensor {name!r}: bias_random_walk: the sensor has no estimated bias "
                    f"({spec.modality.value}"
                    + (", estimate_bias is off)" if spec.bias_size else ")")
                )
            if (
                len(spec.bias_random_walk) not in (1, spec.bias_size)
                or min(spec.bias_random_walk) <= 0
            ):
                raise CalibrationError(
                    f"sensor {name!r}: bias_random_walk: expected 1 or {spec.bias_size} "
                    f"positive densities, got {spec.bias_random_walk}"
                )
            if not spec.bias_knot_spacing_s > 0:
                raise CalibrationError(
                    f"sensor {name!r}: bias_knot_spacing_s: expected a positive time, got "
                    f"{spec.bias_knot_spacing_s}"
                )
        absolute = (Modality.POSE3D, Modality.POSITION)
        for name, spec in self.sensors.items():
            if spec.estimate_world_frame and spec.modality not in absolute:
                raise CalibrationError(
                    f"sensor {name!r}: estimate_world_frame applies to pose3d and position "
                    f"sensors, not to {spec.modality.value}"
                )
        if any(s.estimate_world_frame for s in self.sensors.values()) and not any(
            s.modality in absolute and not s.estimate_world_frame for s in self.sensors.values()
        ):
            raise CalibrationError(
                "estimate_world_frame: expected at least one pose3d or position sensor that "
                "defines the world frame (without estimate_world_frame), got none"
            )
        ref_group = self.group_of(self.reference)
        members = [n for n in self.sensors if self.group_of(n) == ref_group]
        if not any(self.sensors[n].modality.senses_rotation_rate for n in members):
            raise CalibrationError(
                f"reference {self.reference!r}: expected a sensor that sees rotation (pose3d, "
                "twist, gyro, or rigid_with one), got "
                + ", ".join(self.sensors[n].modality.value for n in members)
            )
        has_pose = any(
            s.modality is Modality.POSE3D and not s.estimate_world_frame
            for s in self.sensors.values()
        )
        ref_mods = {self.sensors[n].modality for n in members}
        if not has_pose and not {Modality.GYRO, Modality.ACCEL} <= ref_mods:
            raise CalibrationError(
                "expected a pose3d sensor, or an IMU (a gyro and an accel rigid_with it) as the "
                "reference, to initialise the trajectory; got neither"
            )
