"""vind.tools.plot: figures written as PNGs with the expected artists."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vind.errors import InteropError
from vind.geometry import quat_from_euler_zyx
from vind.tools import (
    EvaluationError,
    PlotUnavailable,
    PoseTrajectory,
    align_trajectory,
    covariance_from_sigmas,
    evaluate,
)
from vind.tools.plot import (
    plot_covariance_ellipses,
    plot_errors,
    plot_trajectories,
    save_figure,
)

from ._helpers import estimate_of, helix

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def _noisy(ref: PoseTrajectory, seed: int, name: str) -> PoseTrajectory:
    rng = np.random.default_rng(seed)
    drift = np.cumsum(rng.normal(0.0, 0.003, (len(ref), 3)), axis=0)
    est = estimate_of(ref)
    return PoseTrajectory(est.stamps_ns, est.position_m + drift, est.q_wxyz, name)


def test_trajectories_figure(tmp_path: Path) -> None:
    ref = helix(800)
    ests = [align_trajectory(_noisy(ref, k, f"f{k}"), ref)[0] for k in range(2)]
    fig = plot_trajectories(ests, ref, title="two filters")
    top, x, y, z, yaw = fig.axes
    assert len(fig.axes) == 5
    for ax in (top, x, y, z, yaw):
        assert len(ax.get_lines()) == 3  # reference + 2 estimates
    assert top.get_aspect() == 1.0
    assert top.get_xlabel() == "x [m]" and top.get_ylabel() == "y [m]"
    assert yaw.get_ylabel() == "yaw [deg]" and yaw.get_xlabel() == "time [s]"
    legend = top.get_legend()
    assert legend is not None
    assert [t.get_text() for t in legend.get_texts()] == ["reference (ref)", "f0", "f1"]
    # the reference is dashed, the yaw line breaks at the wraps (NaN), time starts at 0
    assert top.get_lines()[0].get_linestyle() == "--"
    yaw_y = np.asarray(yaw.get_lines()[1].get_ydata(), dtype=float)
    assert np.isnan(yaw_y).any() and np.nanmax(np.abs(np.diff(yaw_y))) < 180.0
    assert float(np.asarray(x.get_lines()[0].get_xdata())[0]) == 0.0
    out = save_figure(fig, tmp_path / "traj.png", dpi=100)
    w, h = _png_size(out)
    assert (w, h) == (1100, 650)
    assert out.stat().st_size > 20_000


def test_trajectories_without_reference_or_orientation(tmp_path: Path) -> None:
    ref = helix(100)
    pos_only = PoseTrajectory(ref.stamps_ns, ref.position_m, name="gps")
    fig = plot_trajectories([pos_only, ref])
    assert [len(ax.get_lines()) for ax in fig.axes] == [2, 2, 2, 2, 1]
    legend = fig.axes[0].get_legend()
    assert legend is not None
    assert [t.get_text() for t in legend.get_texts()] == ["gps", "ref"]
    save_figure(fig, tmp_path / "t.svg")
    assert (tmp_path / "t.svg").read_text(encoding="utf-8").lstrip().startswith("<?xml")
    with pytest.raises(EvaluationError, match="at least one trajectory"):
        plot_trajectories([])


def test_errors_figure(tmp_path: Path) -> None:
    ref = helix(600)
    evs = [evaluate(_noisy(ref, k, f"f{k}"), ref) for k in range(3)]
    fig = plot_errors(evs)
    pos, head = fig.axes
    assert len(pos.get_lines()) == 3
    assert len(head.get_lines()) == 4  # 3 estimates + the zero line
    assert pos.get_ylabel() == "position error [m]"
    assert head.get_ylabel() == "heading error [deg]"
    legend = pos.get_legend()
    assert legend is not None
    assert legend.get_texts()[0].get_text().startswith("f0 (ATE RMSE ")
    np.testing.assert_allclose(
        np.asarray(pos.get_lines()[1].get_ydata(), dtype=float), evs[1].ate.errors_m
    )
    out = save_figure(fig, tmp_path / "err.png", dpi=80)
    assert _png_size(out) == (720, 440)
    # position-only: one panel
    gps = PoseTrajectory(ref.stamps_ns, ref.position_m + 0.1, name="gps")
    fig1 = plot_errors([evaluate(gps, ref, align="none")])
    assert len(fig1.axes) == 1
    with pytest.raises(EvaluationError, match="at least one evaluation"):
        plot_errors([])


def test_covariance_ellipses(tmp_path: Path) -> None:
    n = 95
    t = np.linspace(0.0, 2.0 * np.pi, n)
    traj = PoseTrajectory(
        np.arange(n) * 10**8,
        np.column_stack([np.cos(t), np.sin(t), 0 * t]),
        quat_from_euler_zyx(t, 0.0, 0.0),
        "ekf",
    )
    sig = np.column_stack([np.full(n, 0.05), np.full(n, 0.02), np.full(n, 0.1)])
    P = covariance_from_sigmas(sig)
    fig = plot_covariance_ellipses(traj, P, every=10, n_sigma=2.0)
    ax = fig.axes[0]
    assert len(ax.patches) == 10  # samples 0, 10, ..., 90
    assert len(ax.get_lines()) == 1
    e = ax.patches[0]
    # 2σ ellipse: full axes 4σ = 0.2 m and 0.08 m, major along x
    assert e.width == pytest.approx(0.2) and e.height == pytest.approx(0.08)  # type: ignore[attr-defined]
    assert abs(e.angle) % 180.0 == pytest.approx(0.0, abs=1e-9)  # type: ignore[attr-defined]
    # a correlated covariance tilts the ellipse by 45°
    C = np.tile([[1.0, 0.9], [0.9, 1.0]], (n, 1, 1)) * 0.01
    fig2 = plot_covariance_ellipses(traj, C, every=50, reference=traj.renamed("truth"))
    ax2 = fig2.axes[0]
    assert len(ax2.patches) == 2 and len(ax2.get_lines()) == 2
    assert ax2.patches[0].angle % 180.0 == pytest.approx(45.0)  # type: ignore[attr-defined]
    out = save_figure(fig, tmp_path / "cov.png")
    assert out.stat().st_size > 10_000
    with pytest.raises(EvaluationError, match=r"expected \(95, d, d\) position covariances"):
        plot_covariance_ellipses(traj, P[:10])
    with pytest.raises(EvaluationError, match="every: expected ≥ 1"):
        plot_covariance_ellipses(traj, P, every=0)
    with pytest.raises(EvaluationError, match="negative eigenvalue"):
        plot_covariance_ellipses(traj, -P)


def test_save_figure_reports_unwritable_paths(tmp_path: Path) -> None:
    fig = plot_trajectories([helix(10)])
    with pytest.raises(InteropError, match="cannot write the figure"):
        save_figure(fig, tmp_path / "no" / "such" / "dir.png")


def test_missing_matplotlib_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(PlotUnavailable, match=r"install vind\[plot\]") as exc:
        plot_trajectories([helix(10)])
    assert isinstance(exc.value, ImportError)


def test_plotting_never_imports_pyplot(tmp_path: Path) -> None:
    # pyplot would pick a GUI backend and keep a figure registry; a fresh interpreter shows
    # that the figures are built on the Agg canvas without it
    code = (
        "import sys, numpy as np\n"
        "from vind.tools import PoseTrajectory\n"
        "from vind.tools.plot import plot_trajectories, save_figure\n"
        "t = PoseTrajectory(np.arange(3), np.zeros((3, 3)))\n"
        f"save_figure(plot_trajectories([t]), {str(tmp_path / 'a.png')!r})\n"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "a.png").stat().st_size > 1000
