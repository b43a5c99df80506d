"""The report's figures, in the style of :mod:`vind.tools.plot` (Agg canvas, no pyplot).

The cross-validation curve with the calibration of each fit against the model size (the paper's
Figure 3), and each sensor's measured signals against those predicted from the fitted
trajectory, with the calibration ignored (identity extrinsic, zero offset and biases) and
applied (the paper's Figure 4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from vind.calibration.io.binding import BoundSetup
from vind.calibration.result import CalibrationResult
from vind.calibration.series import Modality
from vind.geometry import FloatArray, euler_zyx_from_matrix, matrix_from_quat, so3_log

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["default_report_window", "plot_cross_validation", "plot_raw_vs_calibrated"]

# --- figures ----------------------------------------------------------------------------------


def plot_cross_validation(result: CalibrationResult, bound: BoundSetup) -> Figure:
    """The paper's Figure 3: identification and validation cost, and the calibration of each
    fit, against the model size (spline parameters; knot spacing on the top axis).

    Axes: cost; time offsets [ms]; lever arms [mm]; rotation change from the final fit [deg].
    The final estimate ± 1σ (of the fit on all data) is drawn at the chosen model size.
    """
    from vind.tools.plot import new_figure, plot_style

    cv = result.cross_validation
    leaders = [
        n
        for n in bound.setup.sensors
        if n != bound.setup.reference and bound.core_of(n) == result.sensors[bound.core_of(n)].group
    ]
    with plot_style():
        fig = new_figure(7.0, 8.5)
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
    from vind.tools.plot import new_figure, plot_style, with_breaks

    window = window_s or default_report_window(result)
    signals = _signals(result, bound, window)
    with plot_style():
        fig = new_figure(10.0, 1.9 * max(len(signals), 1) + 0.6)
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
                        tm, ym = with_breaks(tm, ym, 180.0)
                        tp, yp = with_breaks(tp, yp, 180.0)
                    ax.plot(tm, ym, color=color, linewidth=0.8, alpha=0.55,
                            label=f"{comp} measured")  # fmt: skip
                    ax.plot(tp, yp, color=color, linestyle="--", linewidth=1.5, zorder=3,
                            label=f"{comp} predicted")  # fmt: skip
                # nan-aware: a position sensor may leave a component out (z of a planar fix)
                rms = float(np.sqrt(np.nanmean((sig.measured - pred) ** 2)))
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
