"""What a calibration returns: per-sensor estimates with standard deviations, the model-selection
curve, residual statistics and warnings; and the configuration fragment of the filter."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vind.calibration.bias_spline import BiasSpline
from vind.calibration.series import Modality
from vind.calibration.trajectory import SplineTrajectory

__all__ = [
    "BiasCurve",
    "CalibrationResult",
    "CrossValidationPoint",
    "ResidualStats",
    "SensorCalibration",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ResidualStats:
    """Residual statistics of one sensor (prediction - measurement).

    Attributes:
        count: number of samples.
        rms: per component RMS in the measurement's units (pose3d: m then rad).
        mean: per component mean.
        whitened_rms: sqrt(mean ‖W r‖² / d): about 1 when the noise model is right.
    """

    count: int
    rms: tuple[float, ...]
    mean: tuple[float, ...]
    whitened_rms: float


@dataclass(frozen=True, eq=False)
class BiasCurve:
    """A time-varying bias as estimated: its spline and control points.

    Attributes:
        spline: knots (s on the sensor's clock from the result's ``t0_ns``), prior.
        control: (n_control, d) control points.
    """

    spline: BiasSpline
    control: FloatArray

    def at(self, t_s: FloatArray) -> FloatArray:
        """(N, d) bias at the sensor's stamps ``t_s`` (s from the result's ``t0_ns``)."""
        return self.spline.values(self.control, np.asarray(t_s, dtype=np.float64))


@dataclass(frozen=True)
class SensorCalibration:
    """Estimated calibration of one sensor.

    Standard deviations come from the inverse of the Fisher information of the calibration
    parameters with the trajectory marginalised out (Schur complement), assuming the given
    noise covariances; 0 for fixed quantities.

    Attributes:
        name, modality: the sensor.
        group: the sensor whose extrinsic and clock this one shares (itself if none).
        translation: t of T_body_sensor (m); translation_std: (m).
        rotation_wxyz: R of T_body_sensor; rotation_std_rad: std of δ in R = R̂ exp(δ) (sensor
            frame, rad).
        time_offset_s, time_offset_std_s: added to the sensor's stamps (s).
        bias, bias_std: additive bias (empty if none); for a time-varying bias its mean over
            the recording and that mean's std (``bias_curve`` holds the curve).
        estimated: which of "rotation", "translation", "time_offset", "bias" were estimated.
        residuals_before: after initialisation, before optimisation; residuals_after: final.
        world_translation, world_rotation_wxyz: ``T_world_reference`` of a sensor that reports
            in its own frame (None otherwise); world_translation_std (m),
            world_rotation_std_rad (rad, right perturbation).
        noise_inflation: per whitened residual component, the variance factor κ = ŝ² τ the
            residuals showed (mean squared whitened residual times its autocorrelation time;
            1 when the configured noise is right and white); empty when not computed.
        fisher_std: the Fisher (configured-noise) standard deviations, by "translation",
            "rotation", "time_offset", "bias", when ``uncertainty="residuals"`` reported the
            others; empty otherwise.
        bias_curve: the time-varying bias (``SensorSpec.bias_random_walk``), else None.
    """

    name: str
    modality: Modality
    group: str
    translation: tuple[float, float, float]
    translation_std: tuple[float, float, float]
    rotation_wxyz: tuple[float, float, float, float]
    rotation_std_rad: tuple[float, float, float]
    time_offset_s: float
    time_offset_std_s: float
    bias: tuple[float, ...]
    bias_std: tuple[float, ...]
    estimated: tuple[str, ...]
    residuals_before: ResidualStats
    residuals_after: ResidualStats
    world_translation: tuple[float, float, float] | None = None
    world_rotation_wxyz: tuple[float, float, float, float] | None = None
    world_translation_std: tuple[float, float, float] | None = None
    world_rotation_std_rad: tuple[float, float, float] | None = None
    noise_inflation: tuple[float, ...] = ()
    fisher_std: dict[str, tuple[float, ...]] = field(default_factory=dict)
    bias_curve: BiasCurve | None = None

    def bias_dict(self) -> dict[str, list[float]]:
        """Bias by name and unit, as the filter configuration takes it."""
        b = list(self.bias)
        if not b:
            return {}
        if self.modality is Modality.GYRO:
            return {"gyro_rad_s": b}
        if self.modality is Modality.ACCEL:
            return {"accel_m_s2": b}
        return {"linear_m_s": b[:3], "angular_rad_s": b[3:]}


@dataclass(frozen=True)
class CrossValidationPoint:
    """One knot spacing of the cross-validation.

    Attributes:
        knot_spacing_s: Δt (s).
        n_parameters: spline parameters (6 per control point): the model size.
        identification_cost: objective on the identification blocks (Σ_s mean ‖W r‖²).
        validation_cost: the same on the held-out blocks.
        iterations: LM iterations of the fit.
        calibration: sensor → {translation, rotation_wxyz, time_offset_s, bias} of this fit
            (to plot calibration error against model size when the truth is known).
    """

    knot_spacing_s: float
    n_parameters: int
    identification_cost: float
    validation_cost: float
    iterations: int
    calibration: dict[str, dict[str, Any]]


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """Everything a calibration found.

    Attributes:
        sensors: name → :class:`SensorCalibration`.
        reference: the reference sensor.
        gravity_m_s2: (3,) gravity in the world frame of the pose sensors (None without accel).
        gravity_std_rad: std of the gravity direction's two tilt angles (rad).
        knot_spacing_s: the chosen Δt.
        cross_validation: the curve, coarse to fine (empty when a single spacing was given).
        cost_before, cost_after: objective before/after the final fit.
        iterations: LM iterations, all fits together.
        elapsed_s: wall time.
        warnings: observability and convergence warnings, one line each.
        trajectory: the fitted body trajectory (times relative to ``t0_ns``, seconds).
        t0_ns: time origin of ``trajectory`` (reference clock).
    """

    sensors: dict[str, SensorCalibration]
    reference: str
    gravity_m_s2: tuple[float, float, float] | None
    gravity_std_rad: tuple[float, float] | None
    knot_spacing_s: float
    cross_validation: tuple[CrossValidationPoint, ...]
    cost_before: float
    cost_after: float
    iterations: int
    elapsed_s: float
    warnings: tuple[str, ...]
    trajectory: SplineTrajectory = field(repr=False)
    t0_ns: int = 0

    def report(self) -> str:
        """A plain-text summary for people: estimates ± std per sensor, residuals before and
        after, the cross-validation curve and the warnings."""
        lines = [
            f"calibration: reference {self.reference!r}, knot spacing {self.knot_spacing_s:g} s, "
            f"{self.iterations} iterations, {self.elapsed_s:.1f} s",
            f"objective {self.cost_before:.6g} -> {self.cost_after:.6g}",
        ]
        for name, s in self.sensors.items():
            est = ", ".join(s.estimated) or "nothing"
            lines.append(f"{name} ({s.modality.value}; estimated: {est}):")
            if s.group != name:
                lines.append(f"  frame and clock of {s.group!r}")
            t = ", ".join(
                f"{x:+.4f}±{e:.1g}" for x, e in zip(s.translation, s.translation_std, strict=True)
            )
            lines.append(f"  translation [m]      {t}")
            q = ", ".join(f"{x:+.6f}" for x in s.rotation_wxyz)
            rs = ", ".join(f"{math.degrees(e):.2g}" for e in s.rotation_std_rad)
            lines.append(f"  rotation (w,x,y,z)   {q}  (std {rs} deg)")
            lines.append(f"  time offset [s]      {s.time_offset_s:+.6f}±{s.time_offset_std_s:.1g}")
            if s.bias:
                b = ", ".join(f"{x:+.5f}±{e:.1g}" for x, e in zip(s.bias, s.bias_std, strict=True))
                lines.append(f"  bias                 {b}")
            if s.world_translation is not None and s.world_rotation_wxyz is not None:
                wt = ", ".join(f"{x:+.4f}" for x in s.world_translation)
                wq = ", ".join(f"{x:+.6f}" for x in s.world_rotation_wxyz)
                lines.append(f"  own frame in world   t = {wt}, q = {wq}")
            lines.append(
                f"  residuals            whitened RMS {s.residuals_before.whitened_rms:.3g} -> "
                f"{s.residuals_after.whitened_rms:.3g} ({s.residuals_after.count} samples)"
            )
        if self.gravity_m_s2 is not None:
            g = ", ".join(f"{x:+.4f}" for x in self.gravity_m_s2)
            lines.append(f"gravity [m/s²]         {g}")
        if self.cross_validation:
            lines.append("cross-validation (Δt s, parameters, identification, validation):")
            for p in self.cross_validation:
                mark = "  <- chosen" if p.knot_spacing_s == self.knot_spacing_s else ""
                lines.append(
                    f"  {p.knot_spacing_s:8.4f} {p.n_parameters:7d} "
                    f"{p.identification_cost:12.5g} {p.validation_cost:12.5g}{mark}"
                )
        lines.extend(f"warning: {w}" for w in self.warnings)
        return "\n".join(lines)

    def to_config_fragment(self) -> dict[str, Any]:
        """The estimates shaped as the filter configuration takes them (a plain dict)::

        {"sensors": {name: {"extrinsic": {"translation": [...], "rotation_wxyz": [...]},
                            "time_offset_s": ..., "biases": {...},
                            "world_frame": {...}}},  # only if estimated
         "knot_spacing_s": ..., "gravity_m_s2": [...]}
        """
        sensors: dict[str, Any] = {}
        for name, s in self.sensors.items():
            entry: dict[str, Any] = {
                "extrinsic": {
                    "translation": [float(x) for x in s.translation],
                    "rotation_wxyz": [float(x) for x in s.rotation_wxyz],
                },
                "time_offset_s": float(s.time_offset_s),
            }
            biases = s.bias_dict()
            if biases:
                entry["biases"] = biases
            if s.world_translation is not None and s.world_rotation_wxyz is not None:
                entry["world_frame"] = {
                    "translation": [float(x) for x in s.world_translation],
                    "rotation_wxyz": [float(x) for x in s.world_rotation_wxyz],
                }
            sensors[name] = entry
        out: dict[str, Any] = {"sensors": sensors, "knot_spacing_s": float(self.knot_spacing_s)}
        if self.gravity_m_s2 is not None:
            out["gravity_m_s2"] = [float(x) for x in self.gravity_m_s2]
        return out
