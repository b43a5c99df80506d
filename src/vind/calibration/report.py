"""What ``vind calibrate`` writes: the result as a filter-configuration fragment (YAML, with the
uncertainties as comments), a JSON sidecar with everything, and the report folder (report.txt,
cross_validation.png, raw_vs_calibrated.png).

The fragment is ``parameters: {sensors: {<name>: {extrinsic: {translation, rotation_wxyz},
time_offset_s}}}``, which a filter configuration accepts as it is (``extends:`` it, or merge
it); biases, standard deviations, the knot spacing, residual statistics and warnings are YAML
comments beside the values, since the filter configuration has no fields for them.

Figures follow :mod:`vind.tools.plot` (Agg canvas, no pyplot): the cross-validation curve with
the calibration of each fit against the model size (the paper's Figure 3), and each sensor's
measured signals against those predicted from the fitted trajectory, with the calibration
ignored (identity extrinsic, zero offset and biases) and applied (the paper's Figure 4).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from vind.calibration.result import CalibrationResult, ResidualStats, SensorCalibration
from vind.calibration.series import Modality
from vind.calibration.setup import BoundSetup
from vind.geometry import FloatArray, euler_zyx_from_matrix, matrix_from_quat, so3_log

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "RunInfo",
    "fragment_yaml",
    "plot_cross_validation",
    "plot_raw_vs_calibrated",
    "report_text",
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
    lines += [
        "Extend this file from a filter configuration (extends: [...]) or merge it: the values",
        "are parameters.sensors.<name>.extrinsic and time_offset_s. Standard deviations (1σ, from",
        "the Fisher information under the configured noise: see the whitened RMS), biases and",
        "residuals are comments: the filter configuration has no fields for them. Everything is",
        "also in the .json file beside this one.",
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


def write_result(
    result: CalibrationResult, bound: BoundSetup, output: Path, info: RunInfo | None = None
) -> tuple[Path, Path]:
    """Write the fragment to ``output`` and the sidecar beside it (``.json``)."""
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(fragment_yaml(result, bound, info), encoding="utf-8")
    sidecar = output.with_suffix(".json")
    sidecar.write_text(
        json.dumps(result_record(result, bound, info), indent=2, allow_nan=False) + "\n",
        encoding="utf-8",
    )
    return output, sidecar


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


# --- figures ----------------------------------------------------------------------------------


def plot_cross_validation(result: CalibrationResult, bound: BoundSetup) -> Figure:
    """The paper's Figure 3: identification and validation cost, and the calibration of each
    fit, against the model size (spline parameters; knot spacing on the top axis).

    Axes: cost; time offsets [ms]; lever arms [mm]; rotation change from the final fit [deg].
    The final estimate ± 1σ (of the fit on all data) is drawn at the chosen model size.
    """
    from vind.tools.plot import _figure, _style

    cv = result.cross_validation
    leaders = [
        n
        for n in bound.setup.sensors
        if n != bound.setup.reference and bound.core_of(n) == result.sensors[bound.core_of(n)].group
    ]
    with _style():
        fig = _figure(7.0, 8.5)
        axes = fig.subplots(4, 1, sharex=True)
        if not cv:
            for ax in axes:
                ax.text(0.5, 0.5, "one knot spacing: no cross-validation", ha="center",
                        va="center", transform=ax.transAxes)  # fmt: skip
            axes[0].set_title(f"knot spacing {result.knot_spacing_s:g} s (no model selection)")
            return fig
        size = np.array([p.n_parameters for p in cv], dtype=float)
        chosen = next((i for i, p in enumerate(cv) if p.knot_spacing_s == result.knot_spacing_s), 0)
        ax = axes[0]
        ax.plot(size, [p.identification_cost for p in cv], "o-", label="identification")
        ax.plot(size, [p.validation_cost for p in cv], "s-", label="validation")
        ax.axvline(size[chosen], color="0.5", linestyle=":", linewidth=1.0)
        ax.set_yscale("log")
        ax.set_xscale("log")
        ax.set_ylabel("objective Σ mean ‖Wr‖²")
        ax.set_title("cross-validation: cost and calibration against model size")
        ax.legend()
        top = ax.secondary_xaxis("top")
        top.set_xticks(size, labels=[f"{p.knot_spacing_s:g}" for p in cv])
        top.set_xticks([], minor=True)
        top.set_xlabel("knot spacing Δt [s]")
        k = 0
        for n in leaders:
            core = bound.core_of(n)
            final = result.sensors[core]
            pts = [p.calibration.get(core) for p in cv]
            if any(q is None for q in pts):
                continue
            color = f"C{k % 10}"
            k += 1
            tau = np.array([float(q["time_offset_s"]) for q in pts if q is not None])
            axes[1].plot(size, 1e3 * tau, "o-", color=color, label=n)
            axes[1].errorbar(
                [size[chosen]], [1e3 * final.time_offset_s], yerr=[1e3 * final.time_offset_std_s],
                fmt="k_", capsize=4, markersize=12,
            )  # fmt: skip
            t = np.array([q["translation"] for q in pts if q is not None], dtype=float)
            t = t - np.array(final.translation)
            for j, (axis, style) in enumerate(zip("xyz", ("o-", "s--", "^:"), strict=True)):
                axes[2].plot(
                    size,
                    1e3 * t[:, j],
                    style,
                    color=color,
                    label=f"{n} {axis} ({1e3 * final.translation[j]:+.1f} mm)",
                )
                axes[2].errorbar(
                    [size[chosen]], [0.0], yerr=[1e3 * final.translation_std[j]], fmt="k_",
                    capsize=4, markersize=12,
                )  # fmt: skip
            Rf = matrix_from_quat(final.rotation_wxyz)
            ang = [
                math.degrees(
                    float(
                        np.linalg.norm(
                            so3_log(Rf.T @ matrix_from_quat(q["rotation_wxyz"]), atol=None)
                        )
                    )
                )
                for q in pts
                if q is not None
            ]
            axes[3].plot(size, ang, "o-", color=color, label=n)
            axes[3].errorbar(
                [size[chosen]], [0.0],
                yerr=[math.degrees(max(final.rotation_std_rad))], fmt="k_", capsize=4,
                markersize=12,
            )  # fmt: skip
        axes[1].set_ylabel("time offset [ms]")
        axes[2].set_ylabel("lever arm vs final [mm]")
        axes[3].set_ylabel("rotation vs final [deg]")
        axes[3].set_xlabel("model size (spline parameters); black: final estimate ± 1σ")
        for a in axes[1:]:
            a.axvline(size[chosen], color="0.5", linestyle=":", linewidth=1.0)
            if a.get_legend_handles_labels()[0]:
                a.legend(ncol=3)
    return fig


@dataclass(frozen=True)
class _Signal:
    label: str
    unit: str
    names: tuple[str, ...]
    t: FloatArray
    measured: FloatArray
    before: FloatArray
    after: FloatArray
    angles: bool = False


def _predict(
    result: CalibrationResult,
    modality: Modality,
    t_s: FloatArray,
    R_e: FloatArray,
    t_e: FloatArray,
    bias: FloatArray,
    world: tuple[FloatArray, FloatArray] | None,
    gravity: FloatArray,
) -> tuple[FloatArray, FloatArray | None]:
    """(values, rotation matrices for pose3d) predicted from the trajectory (docs table)."""
    ev = result.trajectory.evaluate(t_s, deriv=2)
    R, p = ev.R, ev.p
    if modality in (Modality.POSE3D, Modality.POSITION):
        pos = p + np.einsum("nij,j->ni", R, t_e)
        Rs = R @ R_e
        if world is not None:
            Ra, ta = world
            pos = (pos - ta) @ Ra
            Rs = Ra.T @ Rs
        return pos, Rs
    assert ev.w is not None and ev.a is not None and ev.alpha is not None and ev.v is not None
    w = ev.w
    if modality is Modality.GYRO:
        return w @ R_e + bias, None
    if modality is Modality.ACCEL:
        f = np.einsum("nji,nj->ni", R, ev.a - gravity)
        f = f + np.cross(ev.alpha, t_e) + np.cross(w, np.cross(w, t_e))
        return f @ R_e + bias, None
    vb = np.einsum("nji,nj->ni", R, ev.v) + np.cross(w, t_e)
    out = np.concatenate([vb @ R_e, w @ R_e], axis=1) + bias
    return out, None


def _signals(
    result: CalibrationResult, bound: BoundSetup, window_s: tuple[float, float]
) -> list[_Signal]:
    grid = result.trajectory.grid
    t_lo, t_hi = grid.t0_s, grid.t_end_s
    g = np.array(result.gravity_m_s2) if result.gravity_m_s2 is not None else np.zeros(3)
    out: list[_Signal] = []
    for name in bound.setup.sensors:
        for core in bound.parts[name]:
            s = result.sensors[core]
            ser = bound.series[core]
            stamps = ser.stamps_ns - round(bound.shifts_s.get(core, 0.0) * 1e9)
            t_raw = (stamps - result.t0_ns).astype(np.float64) * 1e-9
            t_cal = t_raw + s.time_offset_s
            keep = (t_raw >= window_s[0]) & (t_raw <= window_s[1])
            keep &= (t_raw >= t_lo) & (t_raw <= t_hi) & (t_cal >= t_lo) & (t_cal <= t_hi)
            if keep.sum() < 2:
                continue
            z = ser.values[keep]
            mod = s.modality
            nb = len(s.bias)
            world = None
            if s.world_rotation_wxyz is not None and s.world_translation is not None:
                world = (matrix_from_quat(s.world_rotation_wxyz), np.array(s.world_translation))
            eye = np.eye(3)
            before, Rb = _predict(result, mod, t_raw[keep], eye, np.zeros(3), np.zeros(nb), None, g)
            after, Ra = _predict(
                result, mod, t_cal[keep], matrix_from_quat(s.rotation_wxyz),
                np.array(s.translation), np.array(s.bias) if nb else np.zeros(nb), world, g,
            )  # fmt: skip
            tt = t_raw[keep]
            if mod in (Modality.POSE3D, Modality.POSITION):
                out.append(
                    _Signal(f"{name} position", "m", ("x", "y", "z"), tt, z[:, :3], before, after)
                )
                if mod is Modality.POSE3D and Rb is not None and Ra is not None:
                    Rz = matrix_from_quat(z[:, 3:7])

                    def ypr(Rm: FloatArray) -> FloatArray:
                        y, p, r = euler_zyx_from_matrix(Rm, atol=None)
                        return np.degrees(np.stack([r, p, y], axis=1))

                    out.append(
                        _Signal(
                            f"{name} orientation", "deg", ("roll", "pitch", "yaw"), tt, ypr(Rz),
                            ypr(Rb), ypr(Ra), angles=True,
                        )
                    )  # fmt: skip
            elif mod is Modality.TWIST:
                out.append(_Signal(f"{name} velocity", "m/s", ("vx", "vy", "vz"), tt, z[:, :3],
                                   before[:, :3], after[:, :3]))  # fmt: skip
                out.append(_Signal(f"{name} angular rate", "rad/s", ("wx", "wy", "wz"), tt,
                                   z[:, 3:], before[:, 3:], after[:, 3:]))  # fmt: skip
            else:
                label = "angular rate" if mod is Modality.GYRO else "specific force"
                unit = "rad/s" if mod is Modality.GYRO else "m/s²"
                short = core if core.startswith(name) else f"{name} {core}"
                out.append(_Signal(f"{short} {label}", unit, ("x", "y", "z"), tt, z, before, after))
    return out


def default_report_window(result: CalibrationResult) -> tuple[float, float]:
    """5 s in the middle of the fitted trajectory (s from ``result.t0_ns``)."""
    grid = result.trajectory.grid
    mid = 0.5 * (grid.t0_s + grid.t_end_s)
    half = min(2.5, 0.5 * (grid.t_end_s - grid.t0_s))
    return mid - half, mid + half


def plot_raw_vs_calibrated(
    result: CalibrationResult, bound: BoundSetup, window_s: tuple[float, float] | None = None
) -> Figure:
    """The paper's Figure 4: per sensor signal, the measurements (solid) against the values
    predicted from the fitted trajectory (dashed), left with the calibration ignored (identity
    extrinsic, zero time offset and biases), right with it applied, over a time window
    (s from the reference's first sample)."""
    from vind.tools.plot import _figure, _style, _with_breaks

    window = window_s or default_report_window(result)
    signals = _signals(result, bound, window)
    with _style():
        fig = _figure(10.0, 1.9 * max(len(signals), 1) + 0.6)
        if not signals:
            ax = fig.subplots()
            ax.text(0.5, 0.5, "no samples in the window", ha="center", transform=ax.transAxes)
            return fig
        axes = fig.subplots(len(signals), 2, sharex=True, squeeze=False)
        for row, sig in enumerate(signals):
            for col, (pred, title) in enumerate(
                ((sig.before, "calibration ignored"), (sig.after, "calibrated"))
            ):
                ax = axes[row][col]
                for j, comp in enumerate(sig.names):
                    color = f"C{j}"
                    tm, ym = sig.t, sig.measured[:, j]
                    tp, yp = sig.t, pred[:, j]
                    if sig.angles:
                        tm, ym = _with_breaks(tm, ym, 180.0)
                        tp, yp = _with_breaks(tp, yp, 180.0)
                    ax.plot(tm, ym, color=color, linewidth=0.8, alpha=0.55,
                            label=f"{comp} measured")  # fmt: skip
                    ax.plot(tp, yp, color=color, linestyle="--", linewidth=1.5, zorder=3,
                            label=f"{comp} predicted")  # fmt: skip
                rms = float(np.sqrt(np.mean((sig.measured - pred) ** 2)))
                if sig.angles:
                    d = (sig.measured - pred + 180.0) % 360.0 - 180.0
                    rms = float(np.sqrt(np.mean(d**2)))
                ax.set_title(f"{sig.label}, {title}: RMS diff. {rms:.3g} {sig.unit}", fontsize=9)
                ax.set_ylabel(f"[{sig.unit}]")
        for col in range(2):
            axes[-1][col].set_xlabel("sensor stamp − reference's first stamp [s]")
        handles, labels = axes[0][0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncol=6)
    return fig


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
    files = [
        folder / "report.txt",
        folder / "cross_validation.png",
        folder / "raw_vs_calibrated.png",
    ]
    files[0].write_text(report_text(result, bound, info), encoding="utf-8")
    save_figure(plot_cross_validation(result, bound), files[1])
    if window_s is None and bound.setup.report.window_s is not None:
        lo, hi = bound.setup.report.window_s
        window_s = (lo, hi)
    save_figure(plot_raw_vs_calibrated(result, bound, window_s), files[2])
    return files
