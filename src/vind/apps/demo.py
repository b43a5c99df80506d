"""The design paper's filtering experiment, reproduced on the simulated Pioneer (``vind demo``).

One simulated run (XSens and ArduIMU IMUs, Hexamite ultrasound positions, OptiTrack with added
noise, and the un-noised OptiTrack as ground truth) is fused by every sensor combination of
``examples/pioneer/`` — each IMU driving the EKF, with the noisy OptiTrack, with the Hexamite,
and with both — and each combination's mean squared position error against the ground truth is
tabled (the paper's Figure 5 measure), with its heading error beside it (which the paper does not
report, and which position-only aiding under the paper's tuning holds poorly).
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vind.apps.replay import FilterTrack, replay, write_outputs
from vind.config import load_config
from vind.errors import VindError
from vind.fusion.plan import build_fusion
from vind.geometry import angle_diff, euler_zyx_from_quat
from vind.interop import Recording
from vind.msg import MessageBatch, MessageKind, SensorMessage
from vind.sim.recording import SimRecording, simulate
from vind.sim.scenarios import pioneer_paper_scenario

__all__ = [
    "COMBINATIONS",
    "CombinationResult",
    "PaperResult",
    "config_dir",
    "run_paper_experiment",
    "to_recording",
]

#: (configuration file stem, IMU, aiding sensors) in table order.
COMBINATIONS: tuple[tuple[str, str, str], ...] = (
    ("xsens_optitrack", "XSens", "OptiTrack + noise"),
    ("xsens_hexamite", "XSens", "Hexamite"),
    ("xsens_both", "XSens", "OptiTrack + noise, Hexamite"),
    ("arduimu_optitrack", "ArduIMU", "OptiTrack + noise"),
    ("arduimu_hexamite", "ArduIMU", "Hexamite"),
    ("arduimu_both", "ArduIMU", "OptiTrack + noise, Hexamite"),
)

_PART = {
    MessageKind.TWIST3D: "gyro",
    MessageKind.ACCEL3D: "accel",
    MessageKind.POSE2D: "pose",
    MessageKind.POSE3D: "pose",
    MessageKind.TWIST2D: "twist",
    MessageKind.ACCEL2D: "accel",
}


def config_dir() -> Path:
    """The folder of the experiment's configurations (``examples/pioneer``; installed copies
    live in the package's ``apps/data/pioneer``)."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "data" / "pioneer", here.parents[2] / "examples" / "pioneer"):
        if (candidate / "base.yaml").exists():
            return candidate
    raise VindError(f"the pioneer configurations are missing (looked in {here / 'data'})")


def to_recording(sim: SimRecording) -> Recording:
    """A simulated recording as the replay's :class:`~vind.interop.Recording`: one batch per
    sensor and message kind, named ``<sensor>#gyro`` / ``#accel`` (IMUs) or ``#pose``."""
    rec = Recording(f"vind.sim:{sim.scenario}(seed={sim.seed})")
    for name, messages in sim.streams.items():
        by_kind: dict[MessageKind, list[SensorMessage]] = {}
        for m in messages:
            by_kind.setdefault(m.kind, []).append(m)
        for kind, msgs in by_kind.items():
            rec.streams[f"{name}#{_PART[kind]}"] = MessageBatch.from_messages(msgs)
    return rec


@dataclass(frozen=True)
class CombinationResult:
    """One sensor combination's outcome.

    Attributes:
        config: configuration file stem; imu / aiding: what it fuses.
        mse_m2: mean squared position error against the ground truth [m²].
        rmse_m: its root [m]; max_error_m: largest position error [m].
        heading_rmse_rad: root mean squared heading (yaw) error [rad].
        track: the filter's estimates.
    """

    config: str
    imu: str
    aiding: str
    mse_m2: float
    rmse_m: float
    max_error_m: float
    heading_rmse_rad: float
    track: FilterTrack


@dataclass(frozen=True)
class PaperResult:
    """The whole experiment."""

    duration_s: float
    seed: int
    results: tuple[CombinationResult, ...]
    truth_t_ns: NDArray[np.int64]
    truth_xy_m: NDArray[np.float64]
    noisy_xy_m: NDArray[np.float64]
    hexamite_xy_m: NDArray[np.float64]
    output_dir: Path | None
    figure: Path | None
    wall_time_s: float

    def table(self) -> str:
        """The error table, as text."""
        head = (
            f"{'IMU':8s} {'aiding sensors':30s} {'MSE [m²]':>10s} {'RMSE [m]':>9s} {'max [m]':>8s}"
            f" {'heading RMSE [°]':>17s}"
        )
        rows = [head, "-" * len(head)]
        for r in self.results:
            rows.append(
                f"{r.imu:8s} {r.aiding:30s} {r.mse_m2:10.5f} {r.rmse_m:9.4f} {r.max_error_m:8.3f}"
                f" {np.degrees(r.heading_rmse_rad):17.1f}"
            )
        return "\n".join(rows)


def _run_combination(
    job: tuple[str, str, str, Path, Recording, dict[str, float], Path | None],
) -> FilterTrack:
    """Fuse one sensor combination (a worker's unit of work)."""
    stem, _imu, _aiding, folder, rec, pose0, out = job
    cfg = load_config(folder / f"{stem}.yaml")
    res = replay(cfg, rec, initial_state=pose0)
    if out is not None:
        write_outputs(res, out / stem)
    return res.tracks["ekf"]


def _position_errors(
    track: FilterTrack, t_ns: NDArray[np.int64], xy: NDArray[np.float64]
) -> NDArray[np.float64]:
    inside = (track.stamps_ns >= t_ns[0]) & (track.stamps_ns <= t_ns[-1])
    t = track.stamps_ns[inside]
    ref_x = np.interp(t, t_ns, xy[:, 0])
    ref_y = np.interp(t, t_ns, xy[:, 1])
    est = track.position_m[inside]
    return np.asarray(np.hypot(est[:, 0] - ref_x, est[:, 1] - ref_y))


def _heading_errors(
    track: FilterTrack, t_ns: NDArray[np.int64], q_wxyz: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The estimate's yaw minus the truth's at each estimate inside the truth's span [rad],
    the truth's yaw interpolated unwrapped (it is sampled at 120 Hz, the estimates at 50 Hz)."""
    inside = (track.stamps_ns >= t_ns[0]) & (track.stamps_ns <= t_ns[-1])
    ref = np.interp(track.stamps_ns[inside], t_ns, np.unwrap(euler_zyx_from_quat(q_wxyz)[0]))
    return np.asarray(angle_diff(euler_zyx_from_quat(track.q_wxyz[inside])[0], ref))


def run_paper_experiment(
    duration_s: float = 90.0,
    seed: int = 0,
    output_dir: str | Path | None = None,
    combinations: Sequence[str] | None = None,
    figure: bool = True,
    workers: int = 0,
) -> PaperResult:
    """Simulate the run, fuse every combination, score it against the ground truth.

    Args:
        duration_s: length of the simulated run.
        seed: the simulation's seed.
        output_dir: where to write each combination's replay outputs and the figure (None:
            nothing written).
        combinations: configuration stems to run (default all of :data:`COMBINATIONS`).
        figure: write ``trajectories.png`` (needs matplotlib) when ``output_dir`` is given.
        workers: processes fusing the combinations (0: one per CPU core, at most 2; 1: all in
            this process). The results do not depend on it.
    """
    t0 = time.perf_counter()
    if workers <= 0:
        workers = min(2, os.cpu_count() or 1)
    sim = simulate(pioneer_paper_scenario(duration_s), seed=seed)
    rec = to_recording(sim)
    truth = rec.stream("optitrack#pose")
    noisy = rec.stream("optitrack_noisy#pose")
    hexa = rec.stream("hexamite#pose")
    chosen = [c for c in COMBINATIONS if combinations is None or c[0] in combinations]
    out = Path(output_dir) if output_dir is not None else None
    results: list[CombinationResult] = []
    folder = config_dir()
    # the robot is placed at a surveyed start pose (the configurations hold seed 0's)
    start = sim.trajectory.evaluate(np.array([sim.trajectory.t_start_s]))
    x0, y0 = (float(v) for v in start.position_m[0, :2])
    pose0 = {"x": x0, "y": y0, "yaw": float(start.yaw_rad[0])}
    jobs = [(stem, imu, aiding, folder, rec, pose0, out) for stem, imu, aiding in chosen]
    if workers > 1 and len(jobs) > 1:
        # compile the replay's compiled pass once here, then fork: the workers inherit it
        # compiled (an empty run compiles it for the argument types of a real one)
        warm = load_config(folder / f"{chosen[0][0]}.yaml")
        build_fusion(warm, "ekf").core.run_sequence([], output_period_ns=1, predict_to_now=True)
        ctx = multiprocessing.get_context("fork")
        with ctx.Pool(min(workers, len(jobs))) as pool:
            runs = pool.map(_run_combination, jobs)
    else:
        runs = [_run_combination(job) for job in jobs]
    for (stem, imu, aiding), track in zip(chosen, runs, strict=True):
        err = _position_errors(track, truth.stamps_ns, truth.values[:, :2])
        heading = _heading_errors(track, truth.stamps_ns, truth.values[:, 3:7])
        results.append(
            CombinationResult(
                stem,
                imu,
                aiding,
                float(np.mean(err**2)),
                float(np.sqrt(np.mean(err**2))),
                float(np.max(err)),
                float(np.sqrt(np.mean(heading**2))),
                track,
            )
        )
    fig_path = None
    result = PaperResult(
        duration_s,
        seed,
        tuple(results),
        truth.stamps_ns,
        truth.values[:, :2].copy(),
        noisy.values[:, :2].copy(),
        hexa.values[:, :2].copy(),
        out,
        None,
        0.0,
    )
    if out is not None and figure:
        fig_path = out / "trajectories.png"
        _figure(result, fig_path)
    return PaperResult(
        result.duration_s,
        result.seed,
        result.results,
        result.truth_t_ns,
        result.truth_xy_m,
        result.noisy_xy_m,
        result.hexamite_xy_m,
        out,
        fig_path,
        time.perf_counter() - t0,
    )


def _figure(result: PaperResult, path: Path) -> None:
    """Top views of the trajectories, one panel per IMU, plus the position error over time."""
    from vind.tools.plot import new_figure, save_figure

    imus = [i for i in ("XSens", "ArduIMU") if any(r.imu == i for r in result.results)]
    # an Agg canvas of its own: no pyplot, so the caller's matplotlib backend is left alone
    try:
        fig = new_figure(6.5 * len(imus), 10.0)
    except ImportError as exc:  # pragma: no cover - the demo installs the plot extra
        raise VindError("the figure needs matplotlib: pip install 'vind[plot]'") from exc
    axes = fig.subplots(2, len(imus), squeeze=False)
    colors = {"OptiTrack + noise": "tab:orange", "Hexamite": "tab:green"}
    for col, imu in enumerate(imus):
        ax = axes[0][col]
        ax.plot(*result.noisy_xy_m[::6].T, ".", ms=1.5, color="0.75", label="OptiTrack + noise")
        ax.plot(*result.hexamite_xy_m.T, ".", ms=2, color="tab:olive", alpha=0.5, label="Hexamite")
        ax.plot(*result.truth_xy_m.T, "-", lw=2.0, color="k", label="ground truth (OptiTrack)")
        err_ax = axes[1][col]
        for r in (r for r in result.results if r.imu == imu):
            color = colors.get(r.aiding, "tab:blue")
            label = f"EKF: {r.aiding} (MSE {r.mse_m2:.4f} m²)"
            ax.plot(
                r.track.position_m[:, 0], r.track.position_m[:, 1], lw=1.1, color=color, label=label
            )
            err = _position_errors(r.track, result.truth_t_ns, result.truth_xy_m)
            t = (r.track.stamps_ns[: err.size] - result.truth_t_ns[0]) * 1e-9
            err_ax.plot(t, err, lw=0.9, color=color, label=r.aiding)
        ax.set_title(f"{imu} driving the EKF")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, loc="upper right")
        err_ax.set_yscale("log")
        err_ax.set_xlabel("time [s]")
        err_ax.set_ylabel("position error [m]")
        err_ax.grid(True, which="both", lw=0.3)
        err_ax.legend(fontsize=7)
    fig.suptitle(
        f"Simulated Pioneer, {result.duration_s:.0f} s (seed {result.seed}): "
        "EKF fusion of each sensor combination"
    )
    save_figure(fig, path, dpi=110.0)
