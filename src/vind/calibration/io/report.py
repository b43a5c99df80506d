"""What ``vind calibrate`` writes: the result as a filter-configuration fragment (YAML, with the
uncertainties as comments), a JSON sidecar with everything, and the report folder (report.txt,
cross_validation.png, raw_vs_calibrated.png).

The fragment is ``parameters: {sensors: {<name>: {extrinsic: {translation, rotation_wxyz},
time_offset_s}}}``, which a filter configuration accepts as it is (``extends:`` it, or merge
it); biases, standard deviations, the knot spacing, residual statistics and warnings are YAML
comments beside the values, since the filter configuration has no fields for them.

The figures are drawn by :mod:`vind.calibration.io.figures`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vind.calibration.io.binding import BoundSetup
from vind.calibration.io.figures import plot_cross_validation, plot_raw_vs_calibrated
from vind.calibration.result import CalibrationResult, ResidualStats, SensorCalibration
from vind.calibration.series import Modality

if TYPE_CHECKING:
    pass

__all__ = [
    "RunInfo",
    "fragment_yaml",
    "report_paths",
    "report_text",
    "result_paths",
    "result_record",
    "write_report",
    "write_result",
]

#: Residual component names and units per modality.
_COMPONENTS: dict[Modality, tuple[tuple[str, str], ...]] = {
    Modality.POSE3D: (
        ("x", "m"),
        ("y", "m"),
        ("z", "m"),
        ("rot x", "rad"),
        ("rot y", "rad"),
        ("rot z", "rad"),
    ),
    Modality.POSITION: (("x", "m"), ("y", "m"), ("z", "m")),
    Modality.TWIST: (
        ("vx", "m/s"),
        ("vy", "m/s"),
        ("vz", "m/s"),
        ("wx", "rad/s"),
        ("wy", "rad/s"),
        ("wz", "rad/s"),
    ),
    Modality.GYRO: (("x", "rad/s"), ("y", "rad/s"), ("z", "rad/s")),
    Modality.ACCEL: (("x", "m/s²"), ("y", "m/s²"), ("z", "m/s²")),
}
_BIAS_LABEL = {
    Modality.GYRO: ("gyro bias", "rad/s"),
    Modality.ACCEL: ("accel bias", "m/s²"),
    Modality.TWIST: ("twist bias (v, ω)", "m/s, rad/s"),
}


@dataclass(frozen=True)
class RunInfo:
    """Where a result came from (for headers and the sidecar)."""

    config: str = ""
    recording: str = ""
    command: str = ""
    elapsed_s: float = math.nan
    extra: dict[str, Any] = field(default_factory=dict)


# --- numbers as text --------------------------------------------------------------------------


def _num(x: float, digits: int = 9) -> str:
    """A float YAML reads back as a float (always a '.', an exponent or inf/nan)."""
    if not math.isfinite(x):
        return ".inf" if x > 0 else "-.inf" if x < 0 else ".nan"
    s = f"{x:.{digits}g}"
    if s == "-0":
        s = "0"
    if not any(c in s for c in ".en"):
        s += ".0"
    return s


def _list(xs: Sequence[float], digits: int = 9) -> str:
    return "[" + ", ".join(_num(float(x), digits) for x in xs) + "]"


def _std(xs: Sequence[float], scale: float = 1.0) -> str:
    return "[" + ", ".join(f"{x * scale:.2g}" if math.isfinite(x) else "inf" for x in xs) + "]"


def _stats_line(stats: ResidualStats, modality: Modality) -> str:
    if not stats.count:
        return "no samples"
    comps = _COMPONENTS[modality]
    rms = ", ".join(f"{v:.3g}" for v in stats.rms)
    units = sorted({u for _, u in comps}, key=[u for _, u in comps].index)
    return f"whitened RMS {stats.whitened_rms:.3g}, RMS [{rms}] ({', '.join(units)})"


# --- the fragment -----------------------------------------------------------------------------


def _header(result: CalibrationResult, bound: BoundSetup, info: RunInfo) -> list[str]:
    setup = bound.setup
    t0 = bound.reference_start_ns
    lo, hi = bound.window_ns
    spacings = ", ".join(f"{s:g}" for s in setup.options.knot_spacings_s)
    how = (
        f"chosen by cross-validation among {spacings} s"
        if result.cross_validation
        else "the only candidate"
    )
    lines = [
        "Calibration by vind calibrate.",
        f"  configuration: {info.config}",
        f"  recording:     {info.recording} (data used: {1e-9 * (lo - t0):.2f} … "
        f"{1e-9 * (hi - t0):.2f} s from the reference's first sample, {1e-9 * (hi - lo):.1f} s)",
        f"  reference:     {setup.reference} (the body frame is its frame, the reference clock "
        "its clock)",
        f"  knot spacing:  {result.knot_spacing_s:g} s, {how}",
        f"  objective:     {result.cost_before:.6g} -> {result.cost_after:.6g} "
        f"({result.iterations} iterations, {result.elapsed_s:.1f} s)",
    ]
    if result.gravity_m_s2 is not None:
        g = ", ".join(f"{x:+.4f}" for x in result.gravity_m_s2)
        tilt = _std(result.gravity_std_rad or (math.nan, math.nan))
        lines.append(f"  gravity:       [{g}] m/s² in the world frame (tilt std {tilt} rad)")
    if any(s.fisher_std for s in result.sensors.values()):
        source = [
            "the residuals: the sandwich covariance with each sensor's noise scaled by its",
            "whitened residuals and their autocorrelation; the Fisher σ are in the .json file),",
        ]
    else:
        source = ["the Fisher information under the configured noise: see the whitened RMS),"]
    lines += [
        "Extend this file from a filter configuration (extends: [...]) or merge it: the values",
        "are parameters.sensors.<name>.extrinsic and time_offset_s. Standard deviations (1σ, from",
        *source,
        "biases and residuals are comments: the filter configuration has no fields for them.",
        "Everything is also in the .json file beside this one.",
    ]
    if result.warnings:
        lines.append("WARNINGS:")
        lines += [f"  - {w}" for w in result.warnings]
    else:
        lines.append("warnings: none")
    return lines


def fragment_yaml(result: CalibrationResult, bound: BoundSetup, info: RunInfo | None = None) -> str:
    """The result as a filter-configuration fragment with comments (YAML text)."""
    info = info or RunInfo()
    out = [f"# {line}".rstrip() for line in _header(result, bound, info)]
    out += ["parameters:", "  sensors:"]
    for name in bound.setup.sensors:
        parts = [result.sensors[c] for c in bound.parts[name]]
        lead = parts[0]
        out.append(f"    {name}:")
        if name == bound.setup.reference:
            out.append(
                "      # the reference: extrinsic and clock fixed (they define the body frame)"
            )
        elif lead.group != lead.name:
            grp = next(n for n in bound.parts if bound.parts[n][0] == lead.group)
            out.append(f"      # rigid with {grp}: its frame and clock")
        for s in parts:
            what = s.modality.value
            if s.bias:
                label, unit = _BIAS_LABEL[s.modality]
                out.append(
                    f"      # {label} [{unit}]: {_list(s.bias, 5)} ± {_std(s.bias_std)}"
                    + ("" if "bias" in s.estimated else " (fixed)")
                )
            out.append(f"      # residuals ({what}, before -> after):")
            out.append(f"      #   {_stats_line(s.residuals_before, s.modality)}")
            out.append(
                f"      #   {_stats_line(s.residuals_after, s.modality)}, "
                f"{s.residuals_after.count} samples"
            )
        est = set().union(*(set(s.estimated) for s in parts))
        fixed = " (fixed)"
        out.append("      extrinsic:")
        out.append(
            f"        translation: {_list(lead.translation)}  # ± {_std(lead.translation_std)} m"
            + ("" if "translation" in est else fixed)
        )
        out.append(
            f"        rotation_wxyz: {_list(lead.rotation_wxyz)}  # ± "
            f"{_std(lead.rotation_std_rad, 180 / math.pi)} deg about the sensor's x, y, z"
            + ("" if "rotation" in est else fixed)
        )
        out.append(
            f"      time_offset_s: {_num(lead.time_offset_s)}  # ± "
            f"{lead.time_offset_std_s:.2g} s" + ("" if "time_offset" in est else fixed)
        )
        for s in parts:
            if s.world_translation is not None and s.world_rotation_wxyz is not None:
                out.append(
                    f"      # its own world frame T_world_{s.name}: translation "
                    f"{_list(s.world_translation, 6)} ± {_std(s.world_translation_std or ())} m, "
                    f"rotation_wxyz {_list(s.world_rotation_wxyz, 6)}"
                )
    return "\n".join(out) + "\n"


# --- the sidecar ------------------------------------------------------------------------------


def _finite(x: Any) -> Any:
    """JSON-safe: non-finite floats become null."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {str(k): _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    return x


def _stats_record(s: ResidualStats) -> dict[str, Any]:
    return {
        "count": s.count,
        "rms": list(s.rms),
        "mean": list(s.mean),
        "whitened_rms": s.whitened_rms,
    }


def _sensor_record(s: SensorCalibration) -> dict[str, Any]:
    rec: dict[str, Any] = {
        "modality": s.modality.value,
        "group": s.group,
        "estimated": list(s.estimated),
        "translation_m": list(s.translation),
        "translation_std_m": list(s.translation_std),
        "rotation_wxyz": list(s.rotation_wxyz),
        "rotation_std_rad": list(s.rotation_std_rad),
        "time_offset_s": s.time_offset_s,
        "time_offset_std_s": s.time_offset_std_s,
        "bias": list(s.bias),
        "bias_std": list(s.bias_std),
        "residuals_before": _stats_record(s.residuals_before),
        "residuals_after": _stats_record(s.residuals_after),
        "noise_inflation": list(s.noise_inflation),
        "fisher_std": {k: list(v) for k, v in s.fisher_std.items()},
    }
    if s.bias_curve is not None:
        grid = s.bias_curve.spline.grid
        rec["bias_curve"] = {
            "t0_s": grid.t0_s,
            "knot_spacing_s": grid.dt_s,
            "order": grid.order,
            "control": s.bias_curve.control.tolist(),
        }
    if s.world_translation is not None:
        rec["world_translation_m"] = list(s.world_translation)
        rec["world_rotation_wxyz"] = list(s.world_rotation_wxyz or ())
        rec["world_translation_std_m"] = list(s.world_translation_std or ())
        rec["world_rotation_std_rad"] = list(s.world_rotation_std_rad or ())
    return rec


def result_record(
    result: CalibrationResult, bound: BoundSetup, info: RunInfo | None = None
) -> dict[str, Any]:
    """Everything of a result as plain JSON-ready data (non-finite numbers → null)."""
    info = info or RunInfo()
    setup = bound.setup
    lo, hi = bound.window_ns
    rec: dict[str, Any] = {
        "format": "vind.calibration.result/1",
        "configuration": info.config,
        "recording": info.recording,
        "command": info.command,
        "reference": setup.reference,
        "window_ns": [lo, hi],
        "t0_ns": result.t0_ns,
        "knot_spacing_s": result.knot_spacing_s,
        "spline_order": setup.options.spline_order,
        "cost_before": result.cost_before,
        "cost_after": result.cost_after,
        "iterations": result.iterations,
        "calibration_time_s": result.elapsed_s,
        "total_time_s": info.elapsed_s,
        "gravity_m_s2": list(result.gravity_m_s2) if result.gravity_m_s2 else None,
        "gravity_tilt_std_rad": list(result.gravity_std_rad) if result.gravity_std_rad else None,
        "warnings": list(result.warnings),
        "config_fragment": {
            "parameters": {
                "sensors": {
                    n: {
                        "extrinsic": {
                            "translation": list(result.sensors[bound.core_of(n)].translation),
                            "rotation_wxyz": list(result.sensors[bound.core_of(n)].rotation_wxyz),
                        },
                        "time_offset_s": result.sensors[bound.core_of(n)].time_offset_s,
                    }
                    for n in setup.sensors
                }
            }
        },
        "sensors": {
            n: {
                "modality": s.modality,
                "streams": [bound.streams[c] for c in bound.parts[n]],
                "noise": bound.noise_notes.get(n, ""),
                "parts": {c: _sensor_record(result.sensors[c]) for c in bound.parts[n]},
            }
            for n, s in setup.sensors.items()
        },
        "cross_validation": [
            {
                "knot_spacing_s": p.knot_spacing_s,
                "n_parameters": p.n_parameters,
                "identification_cost": p.identification_cost,
                "validation_cost": p.validation_cost,
                "iterations": p.iterations,
                "chosen": p.knot_spacing_s == result.knot_spacing_s,
                "calibration": p.calibration,
            }
            for p in result.cross_validation
        ],
        "time_offset_search_centre_s": dict(bound.shifts_s),
        **info.extra,
    }
    return dict(_finite(rec))


def result_paths(output: Path) -> tuple[Path, Path]:
    """The fragment (YAML) and the sidecar (JSON) that ``--output output`` names.

    ``res.yaml`` gives ``res.yaml`` and ``res.json``; ``res.json`` gives ``res.yaml`` and
    ``res.json`` too, since the sidecar "beside" a ``.json`` output would otherwise be the
    output itself and the fragment would be lost under it.
    """
    if output.suffix.lower() == ".json":
        return output.with_suffix(".yaml"), output
    return output, output.with_suffix(".json")


def write_result(
    result: CalibrationResult, bound: BoundSetup, output: Path, info: RunInfo | None = None
) -> tuple[Path, Path]:
    """Write the fragment and the sidecar that ``output`` names (:func:`result_paths`)."""
    fragment, sidecar = result_paths(output)
    fragment.parent.mkdir(parents=True, exist_ok=True)
    fragment.write_text(fragment_yaml(result, bound, info), encoding="utf-8")
    sidecar.write_text(
        json.dumps(result_record(result, bound, info), indent=2, allow_nan=False) + "\n",
        encoding="utf-8",
    )
    return fragment, sidecar


# --- report.txt -------------------------------------------------------------------------------


def report_text(result: CalibrationResult, bound: BoundSetup, info: RunInfo | None = None) -> str:
    """``result.report()`` framed by the run's header, with residual statistics per sensor
    before and after calibration."""
    info = info or RunInfo()
    lines = [*_header(result, bound, info)[:7], ""]
    lines.append("sensors and streams:")
    for n, spec in bound.setup.sensors.items():
        streams = ", ".join(bound.streams[c] for c in bound.parts[n])
        note = bound.noise_notes.get(n, "")
        lines.append(f"  {n:12s} {spec.modality:9s} {streams}; noise: {note}")
    lines += ["", result.report(), "", "residual statistics (prediction - measurement):"]
    for n in bound.setup.sensors:
        for c in bound.parts[n]:
            s = result.sensors[c]
            comps = _COMPONENTS[s.modality]
            lines.append(
                f"  {c} ({s.modality.value}, {s.residuals_after.count} samples): whitened RMS "
                f"{s.residuals_before.whitened_rms:.3g} before, "
                f"{s.residuals_after.whitened_rms:.3g} after"
            )
            lines.append(
                f"    {'component':10s} {'RMS before':>12s} {'RMS after':>12s} "
                f"{'mean before':>12s} {'mean after':>12s}"
            )
            b, a = s.residuals_before, s.residuals_after
            for i, (label, unit) in enumerate(comps):
                if i >= len(a.rms) or i >= len(b.rms):
                    continue
                lines.append(
                    f"    {label + ' [' + unit + ']':14s} {b.rms[i]:10.4g} {a.rms[i]:12.4g} "
                    f"{b.mean[i]:12.4g} {a.mean[i]:12.4g}"
                )
    lines.append("")
    if result.warnings:
        lines.append(f"{len(result.warnings)} warning(s):")
        lines += [f"  - {w}" for w in result.warnings]
    else:
        lines.append("no warnings: every estimated quantity is within the warning limits")
    return "\n".join(lines) + "\n"


def report_paths(folder: Path) -> list[Path]:
    """The files :func:`write_report` writes in ``folder``."""
    return [
        folder / "report.txt",
        folder / "cross_validation.png",
        folder / "raw_vs_calibrated.png",
    ]


def write_report(
    result: CalibrationResult,
    bound: BoundSetup,
    folder: Path,
    info: RunInfo | None = None,
    window_s: tuple[float, float] | None = None,
) -> list[Path]:
    """report.txt, cross_validation.png and raw_vs_calibrated.png in ``folder``."""
    from vind.tools.plot import save_figure

    folder.mkdir(parents=True, exist_ok=True)
    files = report_paths(folder)
    files[0].write_text(report_text(result, bound, info), encoding="utf-8")
    save_figure(plot_cross_validation(result, bound), files[1])
    if window_s is None and bound.setup.report.window_s is not None:
        lo, hi = bound.setup.report.window_s
        window_s = (lo, hi)
    save_figure(plot_raw_vs_calibrated(result, bound, window_s), files[2])
    return files
