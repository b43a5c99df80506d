"""Autocalibration end to end: vind.sim's ``calibration_imu_two_pose`` (200 Hz IMU + two 100 Hz
pose sensors) for 30, 60 and 120 s, cross-validation of the knot spacing included.

Figures: wall and CPU time (all threads; steadier than wall time on a shared machine), LM
iterations, chosen knot spacing and the worst delay / lever-arm /
rotation error of each run; the growth of the time with the duration (linear: 60 s ≈ 2×,
120 s ≈ 4×); and, side by side, the banded-Cholesky + Schur solve of the normal equations
against what a user would otherwise write — a dense Cholesky of the same matrix — at the size
of the 30 s problem, as a ratio. Target: < 10 s for the 30 s recording on 2 cores.

Run: ``python benchmarks/bench_calibration.py`` or ``python -m benchmarks calibration``.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve

from vind.calibration import (
    CalibrationProblem,
    CalibrationResult,
    Modality,
    SensorSeries,
    SensorSpec,
    calibrate,
)
from vind.calibration.io import series_from_messages
from vind.calibration.normal import NormalEquations
from vind.geometry import matrix_from_quat, so3_log
from vind.sim.recording import SimRecording, simulate
from vind.sim.scenarios import calibration_imu_two_pose

FloatArray = NDArray[np.float64]

TARGET_30S_S = 10.0


def _problem() -> CalibrationProblem:
    return CalibrationProblem(
        "gyro",
        {
            "gyro": SensorSpec(Modality.GYRO),
            "accel": SensorSpec(Modality.ACCEL, rigid_with="gyro"),
            "pose_a": SensorSpec(Modality.POSE3D),
            "pose_b": SensorSpec(Modality.POSE3D),
        },
    )


def _series(rec: SimRecording) -> dict[str, SensorSeries]:
    return {
        "gyro": series_from_messages(rec.streams["imu"], "gyro"),
        "accel": series_from_messages(rec.streams["imu"], "accel"),
        "pose_a": series_from_messages(rec.streams["pose_a"], "pose3d"),
        "pose_b": series_from_messages(rec.streams["pose_b"], "pose3d"),
    }


def _errors(result: CalibrationResult, rec: SimRecording) -> tuple[float, float, float]:
    """Worst |delay error| (s), |lever-arm error| (m) and rotation error (deg) of the pose
    sensors."""
    worst = [0.0, 0.0, 0.0]
    for name in ("pose_a", "pose_b"):
        truth = rec.sensors[name]
        s = result.sensors[name]
        dR = so3_log(
            matrix_from_quat(truth.mounting.rotation_wxyz).T @ matrix_from_quat(s.rotation_wxyz)
        )
        worst[0] = max(worst[0], abs(s.time_offset_s - truth.time_offset_s))
        worst[1] = max(
            worst[1],
            float(np.linalg.norm(np.array(s.translation) - np.array(truth.mounting.translation_m))),
        )
        worst[2] = max(worst[2], math.degrees(float(np.linalg.norm(dR))))
    return worst[0], worst[1], worst[2]


def _solve_ratio(n_control: int, n_cal: int, repeats: int = 3) -> tuple[float, float]:
    """(banded + Schur, dense Cholesky) seconds for one damped solve of a problem of this size."""
    rng = np.random.default_rng(0)
    order = 4
    neq = NormalEquations(n_control, order, n_cal)
    n_seg = n_control - order + 1
    per_seg = 40
    seg = np.repeat(np.arange(n_seg), per_seg)
    N = seg.size
    neq.add(
        seg,
        rng.normal(size=(N, 3, 6 * order)),
        rng.normal(size=(N, 3, n_cal)),
        np.arange(n_cal),
        rng.normal(size=(N, 3)),
    )
    D_s, D_c = neq.diagonal()
    best_banded = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        neq.solve(1e-4, D_s, D_c)
        best_banded = min(best_banded, time.perf_counter() - t0)
    H, g = neq.dense()
    H += 1e-4 * np.diag(np.concatenate([D_s, D_c]))
    best_dense = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        cho_solve(cho_factor(H), -g)
        best_dense = min(best_dense, time.perf_counter() - t0)
    return best_banded, best_dense


def run(durations_s: tuple[float, ...] = (30.0, 60.0, 120.0), seed: int = 0) -> dict[str, float]:
    """Time the calibration of each duration; returns the figures."""
    figures: dict[str, float] = {}
    problem = _problem()
    # the compiled kernels load (or compile, on a fresh machine) once per process
    t0 = time.perf_counter()
    warm = simulate(calibration_imu_two_pose(5.0), seed)
    calibrate(_series(warm), problem)
    figures["warmup_5s_recording_s"] = time.perf_counter() - t0
    times: dict[float, float] = {}
    cpus: dict[float, float] = {}
    for d in durations_s:
        rec = simulate(calibration_imu_two_pose(d), seed)
        series = _series(rec)
        t0, c0 = time.perf_counter(), time.process_time()
        result = calibrate(series, problem)
        elapsed = time.perf_counter() - t0
        cpu = time.process_time() - c0
        times[d] = elapsed
        cpus[d] = cpu
        key = f"{d:.0f}s"
        d_tau, d_t, d_R = _errors(result, rec)
        figures[f"calibrate_{key}_wall_s"] = elapsed
        figures[f"calibrate_{key}_cpu_s"] = cpu
        figures[f"calibrate_{key}_iterations"] = float(result.iterations)
        figures[f"calibrate_{key}_knot_spacing_s"] = result.knot_spacing_s
        figures[f"calibrate_{key}_cv_candidates"] = float(len(result.cross_validation))
        figures[f"calibrate_{key}_max_delay_err_ms"] = 1e3 * d_tau
        figures[f"calibrate_{key}_max_translation_err_mm"] = 1e3 * d_t
        figures[f"calibrate_{key}_max_rotation_err_deg"] = d_R
        figures[f"calibrate_{key}_seconds_per_recorded_s"] = elapsed / d
    base = durations_s[0]
    for d in durations_s[1:]:
        figures[f"growth_{d:.0f}s_over_{base:.0f}s_wall"] = times[d] / times[base]
        figures[f"growth_{d:.0f}s_over_{base:.0f}s_cpu"] = cpus[d] / cpus[base]
    # side by side at the size of the 30 s problem (Δt = 0.05 s: ~600 control points)
    banded, dense = _solve_ratio(n_control=603, n_cal=26)
    figures["solve_banded_schur_s"] = banded
    figures["solve_dense_cholesky_s"] = dense
    figures["solve_banded_over_dense"] = banded / dense
    return figures


def main() -> int:
    figures = run()
    for key, value in figures.items():
        print(f"{key:48s} {value:14.6g}")
    t30 = figures.get("calibrate_30s_wall_s", math.inf)
    print(
        f"target 30 s recording < {TARGET_30S_S:g} s: {'met' if t30 < TARGET_30S_S else 'NOT met'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
