"""Figures of trajectories, their errors and their covariances (matplotlib, the ``plot`` extra).

matplotlib is imported only inside these functions; without it they raise
:class:`~vind.tools.errors.PlotUnavailable`. Figures are built on matplotlib's Agg canvas
directly (``Figure`` + ``FigureCanvasAgg``), never through ``pyplot``: no window, no global
backend switch in the caller's process, no figure registry to leak. Save them with
:func:`save_figure`; in a notebook, display the returned ``Figure``.

Every function returns the ``matplotlib.figure.Figure``; its axes are ``fig.axes`` in the order
each docstring gives.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from vind.errors import InteropError
from vind.geometry import FloatArray
from vind.tools.errors import EvaluationError, PlotUnavailable
from vind.tools.evaluate import Evaluation
from vind.tools.trajectory import PoseTrajectory

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "STYLE",
    "new_figure",
    "plot_covariance_ellipses",
    "plot_errors",
    "plot_style",
    "plot_trajectories",
    "save_figure",
    "with_breaks",
]

#: rc parameters of the figures: small serif-free type, light grid, no top/right spines.
STYLE: dict[str, Any] = {
    "font.size": 9.0,
    "axes.titlesize": 10.0,
    "axes.labelsize": 9.0,
    "legend.fontsize": 8.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": False,
    "lines.linewidth": 1.2,
    "figure.dpi": 100.0,
}

_REFERENCE_STYLE: dict[str, Any] = {
    "color": "0.15",
    "linestyle": "--",
    "linewidth": 1.0,
    "zorder": 1,
}


@contextmanager
def plot_style() -> Iterator[None]:
    """The figures' rc parameters (:data:`STYLE`) for the ``with`` block.

    Raises:
        PlotUnavailable: matplotlib is not installed.
    """
    try:
        import matplotlib as mpl
    except ImportError as err:
        raise PlotUnavailable(
            "plotting needs matplotlib: install vind[plot] (pip install 'vind[plot]')"
        ) from err
    rc: Any = STYLE  # matplotlib's stubs type the keys as a Literal of every rc name
    with mpl.rc_context(rc):
        yield


def new_figure(width_in: float, height_in: float) -> Figure:
    """A constrained-layout figure on its own Agg canvas (no pyplot, no global state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _time_origin(trajs: Sequence[PoseTrajectory], origin_ns: int | None) -> int:
    if origin_ns is not None:
        return int(origin_ns)
    firsts = [int(t.stamps_ns[0]) for t in trajs if len(t)]
    return min(firsts) if firsts else 0


def _seconds(stamps_ns: ArrayLike, origin_ns: int) -> FloatArray:
    out: FloatArray = (np.asarray(stamps_ns, dtype=np.int64) - origin_ns).astype(np.float64) * 1e-9
    return out


def with_breaks(t: FloatArray, y: FloatArray, jump: float) -> tuple[FloatArray, FloatArray]:
    """Inserts NaN between samples whose values jump by more than ``jump`` (angle wraps)."""
    if y.size < 2:
        return t, y
    cut = np.flatnonzero(np.abs(np.diff(y)) > jump) + 1
    return np.insert(t, cut, np.nan), np.insert(y, cut, np.nan)


def _label(t: PoseTrajectory, k: int) -> str:
    return t.name or f"trajectory {k + 1}"


def plot_trajectories(
    trajectories: Sequence[PoseTrajectory],
    reference: PoseTrajectory | None = None,
    *,
    title: str | None = None,
    time_origin_ns: int | None = None,
) -> Figure:
    """Top view and per-axis time series of one or more trajectories, with an optional reference.

    The trajectories are drawn as given: align them first (``align_trajectory``) to compare
    them with the reference in its frame.

    Axes: ``[top view (x–y, equal aspect), x(t), y(t), z(t), yaw(t)]``; one line per trajectory
    (the reference first, dashed) in each; the yaw panel skips trajectories without orientation
    and breaks the line where the yaw wraps.

    Args:
        trajectories: the trajectories (at least one).
        reference: drawn dashed under them.
        title: figure title.
        time_origin_ns: t = 0 of the time axes (default: the earliest first stamp).

    Raises:
        PlotUnavailable: no matplotlib.
        EvaluationError: no trajectory given.
    """
    if not trajectories:
        raise EvaluationError("plot_trajectories: expected at least one trajectory")
    every = ([reference] if reference is not None else []) + list(trajectories)
    t0 = _time_origin(every, time_origin_ns)
    with plot_style():
        fig = new_figure(11.0, 6.5)
        gs = fig.add_gridspec(4, 2, width_ratios=(1.25, 1.0))
        top: Axes = fig.add_subplot(gs[:, 0])
        series: list[Axes] = [fig.add_subplot(gs[0, 1])]
        series += [fig.add_subplot(gs[k, 1], sharex=series[0]) for k in (1, 2, 3)]
        lines: list[tuple[PoseTrajectory, str, dict[str, Any]]] = []
        if reference is not None:
            lines.append((reference, f"reference ({reference.name})" if reference.name else
                          "reference", dict(_REFERENCE_STYLE)))  # fmt: skip
        for k, tr in enumerate(trajectories):
            lines.append((tr, _label(tr, k), {"color": f"C{k % 10}", "zorder": 2}))
        for tr, label, style in lines:
            p = tr.position_m
            top.plot(p[:, 0], p[:, 1], label=label, **style)
            ts = _seconds(tr.stamps_ns, t0)
            for ax, col in zip(series[:3], range(3), strict=True):
                ax.plot(ts, p[:, col], **style)
            if tr.has_orientation:
                tt, yaw = with_breaks(ts, np.degrees(tr.yaw_rad), 180.0)
                series[3].plot(tt, yaw, **style)
        top.set_aspect("equal", adjustable="datalim")
        top.set_xlabel("x [m]")
        top.set_ylabel("y [m]")
        top.set_title("top view")
        top.legend(loc="best")
        for ax, name in zip(series, ("x [m]", "y [m]", "z [m]", "yaw [deg]"), strict=True):
            ax.set_ylabel(name)
        for ax in series[:3]:
            ax.tick_params(labelbottom=False)
        series[3].set_xlabel("time [s]")
        series[3].set_ylim(-185.0, 185.0)
        series[3].set_yticks([-180, -90, 0, 90, 180])
        if title:
            fig.suptitle(title)
    return fig


def plot_errors(
    evaluations: Sequence[Evaluation],
    *,
    title: str | None = None,
    time_origin_ns: int | None = None,
) -> Figure:
    """Position error (and heading error, when known) over time of evaluated estimates.

    Axes: ``[|p_est - p_ref| (m)]``, plus ``[heading error (deg)]`` if any evaluation has one;
    one line per evaluation, labelled with its ATE RMSE.

    Raises:
        PlotUnavailable: no matplotlib.
        EvaluationError: no evaluation given.
    """
    if not evaluations:
        raise EvaluationError("plot_errors: expected at least one evaluation")
    t0 = _time_origin([e.association.estimate for e in evaluations], time_origin_ns)
    with_heading = any(e.heading is not None for e in evaluations)
    with plot_style():
        fig = new_figure(9.0, 5.5 if with_heading else 3.5)
        axes: list[Axes] = [fig.add_subplot(2 if with_heading else 1, 1, 1)]
        if with_heading:
            axes.append(fig.add_subplot(2, 1, 2, sharex=axes[0]))
        for k, ev in enumerate(evaluations):
            ts = _seconds(ev.ate.stamps_ns, t0)
            name = ev.name or f"estimate {k + 1}"
            color = f"C{k % 10}"
            axes[0].plot(
                ts,
                ev.ate.errors_m,
                color=color,
                label=f"{name} (ATE RMSE {ev.ate.translation.rmse:.3g} m)",
            )
            if ev.heading is not None:
                axes[1].plot(
                    ts,
                    np.degrees(ev.heading.errors_rad),
                    color=color,
                    label=f"{name} (RMSE {math.degrees(ev.heading.stats.rmse):.3g} deg)",
                )
        axes[0].set_ylabel("position error [m]")
        axes[0].set_ylim(bottom=0.0)
        axes[0].legend(loc="best")
        if with_heading:
            axes[0].tick_params(labelbottom=False)
            axes[1].set_ylabel("heading error [deg]")
            axes[1].axhline(0.0, color="0.5", linewidth=0.6, zorder=0)
            axes[1].legend(loc="best")
        axes[-1].set_xlabel("time [s]")
        a = evaluations[0].alignment
        axes[0].set_title(f"errors after {a.method} alignment" if a.method != "none" else "errors")
        if title:
            fig.suptitle(title)
    return fig


def _covariances_xy(covariance: ArrayLike, n: int) -> FloatArray:
    P = np.asarray(covariance, dtype=np.float64)
    if P.ndim != 3 or P.shape[0] != n or P.shape[1] != P.shape[2] or P.shape[1] < 2:
        raise EvaluationError(
            f"covariance ellipses: expected ({n}, d, d) position covariances with d ≥ 2 for "
            f"{n} poses, got shape {P.shape}"
        )
    out: FloatArray = P[:, :2, :2]
    return out


def plot_covariance_ellipses(
    trajectory: PoseTrajectory,
    covariance: ArrayLike,
    *,
    every: int = 10,
    n_sigma: float = 2.0,
    reference: PoseTrajectory | None = None,
    title: str | None = None,
) -> Figure:
    """Top view of a trajectory with the ``n_sigma`` ellipses of its x–y covariance.

    The ellipse at pose i is ``{p : (p - pᵢ)ᵀ Pᵢ⁻¹ (p - pᵢ) = n_sigma²}`` with ``Pᵢ`` the x–y
    block of ``covariance[i]``, drawn at samples 0, ``every``, 2 ``every``, …. The ellipses are
    ``fig.axes[0].patches``.

    Args:
        trajectory: the estimate.
        covariance: (N, d, d) position covariances (m²), d ≥ 2, x and y first (e.g.
            ``StateTable.position_covariance()``).
        every: draw every k-th ellipse (k ≥ 1).
        n_sigma: the ellipses' size in standard deviations (2: about 86 % of a 2-D Gaussian).
        reference: drawn dashed under the trajectory.
        title: figure title.

    Raises:
        PlotUnavailable: no matplotlib.
        EvaluationError: shapes, ``every < 1``, ``n_sigma ≤ 0``, a covariance with a negative
            eigenvalue.
    """
    n = len(trajectory)
    P = _covariances_xy(covariance, n)
    if every < 1:
        raise EvaluationError(f"covariance ellipses: every: expected ≥ 1, got {every}")
    if not n_sigma > 0.0:
        raise EvaluationError(f"covariance ellipses: n_sigma: expected > 0, got {n_sigma}")
    idx = np.arange(0, n, every)
    lam, vec = np.linalg.eigh(P[idx])  # ascending eigenvalues, eigenvectors in columns
    if np.any(lam < -1e-12 * np.maximum(1.0, np.abs(lam).max(initial=0.0))):
        raise EvaluationError("covariance ellipses: a covariance has a negative eigenvalue")
    lam = np.maximum(lam, 0.0)
    major = vec[:, :, 1]
    angle_deg = np.degrees(np.arctan2(major[:, 1], major[:, 0]))
    with plot_style():
        from matplotlib.patches import Ellipse

        fig = new_figure(7.0, 6.0)
        ax: Axes = fig.add_subplot(1, 1, 1)
        if reference is not None:
            label = f"reference ({reference.name})" if reference.name else "reference"
            ax.plot(reference.position_m[:, 0], reference.position_m[:, 1], label=label,
                    **_REFERENCE_STYLE)  # fmt: skip
        p = trajectory.position_m
        ax.plot(p[:, 0], p[:, 1], color="C0", label=trajectory.name or "estimate", zorder=2)
        for k, i in enumerate(idx.tolist()):
            ax.add_patch(
                Ellipse(
                    (float(p[i, 0]), float(p[i, 1])),
                    width=2.0 * n_sigma * math.sqrt(float(lam[k, 1])),
                    height=2.0 * n_sigma * math.sqrt(float(lam[k, 0])),
                    angle=float(angle_deg[k]),
                    facecolor="C0",
                    edgecolor="C0",
                    alpha=0.25,
                    linewidth=0.6,
                    zorder=1,
                    label=f"{n_sigma:g}σ ellipses (every {every})" if k == 0 else None,
                )
            )
        ax.set_aspect("equal", adjustable="datalim")
        ax.autoscale_view()
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.legend(loc="best")
        ax.set_title(title or "position covariance (top view)")
    return fig


def save_figure(fig: Figure, path: str | Path, *, dpi: float = 150.0) -> Path:
    """Write a figure (format from the suffix: .png, .pdf, .svg; .png added to a name without
    one) and return the path written.

    Raises:
        InteropError: the file cannot be written.
    """
    out = Path(path)
    if out.is_dir():
        raise InteropError(f"{out}: is a directory; expected a figure file (.png, .pdf, .svg)")
    if not out.suffix:
        # matplotlib appends its default format's suffix to such a name: the path returned
        # (and the one `vind plot` prints) must be the file written
        out = out.with_name(f"{out.name}.png")
    try:
        fig.savefig(out, dpi=dpi)
    except (OSError, ValueError) as err:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise InteropError(f"{out}: cannot write the figure: {reason}") from err
    return out
