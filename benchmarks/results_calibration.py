"""The design's calibration experiments, regenerated from vind.sim (and EuRoC where present).

1. Figure 3: the objective (identification cost, no cross-validation) and the validation cost
   (cross-validation) against the number of spline parameters, with the true calibration
   error of each fit, on ``calibration_imu_two_pose`` (30 s, seed 0, every spacing).
2. Trustworthy σ: repeated simulations (10 s, seeds 0..N-1) with the right noise and with
   every covariance 9× too small; the fraction of true errors (delay and lever arm of both
   pose sensors) within 2σ, for the reported (residual-scaled sandwich) and the Fisher σ.
3. The same on EuRoC: the difference between the two halves' calibrations against the σ of
   that difference (needs ``../shared/data/euroc_v2_03``).
4. The continuous bias term: a simulated IMU with gyro and accelerometer bias random walks
   (2·10⁻³ rad/s/√s, 2·10⁻² m/s²/√s), 30 s, constant biases against bias splines (3 s knots,
   the simulator's densities as the prior): RMS bias error against the truth, the whitened
   residuals, the pose sensor's delay and lever-arm errors.

Run: ``python benchmarks/results_calibration.py [--seeds N] [--figures DIR] [--skip-euroc]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vind.calibration import (
    CalibrationOptions,
    CalibrationProblem,
    CalibrationResult,
    Modality,
    SensorSeries,
    SensorSpec,
    calibrate,
)
from vind.calibration.io import series_from_messages
from vind.geometry import matrix_from_quat, so3_log
from vind.sim import ImuSamples, ImuSensor
from vind.sim.recording import SimRecording, simulate
from vind.sim.scenarios import calibration_imu_two_pose

ROOT = Path(__file__).resolve().parents[1]
EUROC = ROOT.parent / "shared" / "data" / "euroc_v2_03"
FloatArray = NDArray[np.float64]


def _series(rec: SimRecording, poses: tuple[str, ...]) -> dict[str, SensorSeries]:
    out = {
        "gyro": series_from_messages(rec.streams["imu"], "gyro"),
        "accel": series_from_messages(rec.streams["imu"], "accel"),
    }
    for p in poses:
        out[p] = series_from_messages(rec.streams[p], "pose3d")
    return out


def _problem(
    poses: tuple[str, ...], options: CalibrationOptions, **imu: object
) -> CalibrationProblem:
    g_walk = imu.get("gyro_walk")
    a_walk = imu.get("accel_walk")
    sensors = {
        "gyro": SensorSpec(
            Modality.GYRO,
            bias_random_walk=None if g_walk is None else (float(g_walk),),  # type: ignore[arg-type]
            bias_knot_spacing_s=3.0,
        ),
        "accel": SensorSpec(
            Modality.ACCEL,
            rigid_with="gyro",
            bias_random_walk=None if a_walk is None else (float(a_walk),),  # type: ignore[arg-type]
            bias_knot_spacing_s=3.0,
        ),
    }
    for p in poses:
        sensors[p] = SensorSpec(Modality.POSE3D)
    return CalibrationProblem("gyro", sensors, options)


def _errors(
    cal: dict[str, dict[str, object]] | None,
    result: CalibrationResult | None,
    rec: SimRecording,
    poses: tuple[str, ...],
) -> tuple[float, float, float]:
    """Worst delay (ms), lever-arm (mm) and rotation (°) error of the pose sensors."""
    worst = [0.0, 0.0, 0.0]
    for name in poses:
        truth = rec.sensors[name]
        if result is not None:
            s = result.sensors[name]
            t, q, tau = np.array(s.translation), np.array(s.rotation_wxyz), s.time_offset_s
        else:
            assert cal is not None
            c = cal[name]
            t = np.array(c["translation"])
            q = np.array(c["rotation_wxyz"])
            tau = float(c["time_offset_s"])  # type: ignore[arg-type]
        dR = so3_log(matrix_from_quat(truth.mounting.rotation_wxyz).T @ matrix_from_quat(q))
        worst[0] = max(worst[0], 1e3 * abs(tau - truth.time_offset_s))
        worst[1] = max(
            worst[1], 1e3 * float(np.linalg.norm(t - np.array(truth.mounting.translation_m)))
        )
        worst[2] = max(worst[2], math.degrees(float(np.linalg.norm(dR))))
    return worst[0], worst[1], worst[2]


def figure3(figures: Path | None) -> None:
    poses = ("pose_a", "pose_b")
    rec = simulate(calibration_imu_two_pose(30.0), 0)
    opts = CalibrationOptions(
        knot_spacings_s=(0.4, 0.2, 0.1, 0.05, 0.025, 0.0125), cv_exhaustive=True
    )
    t0 = time.perf_counter()
    result = calibrate(_series(rec, poses), _problem(poses, opts))
    elapsed = time.perf_counter() - t0
    print("## 1. Figure 3: cost and true error against the model size")
    print()
    print(f"calibration_imu_two_pose, 30 s, seed 0, every spacing ({elapsed:.0f} s)")
    print()
    print(
        "| Δt (s) | spline parameters | objective (identification) | validation | "
        "worst delay error (ms) | lever arm (mm) | rotation (°) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    rows = []
    for p in result.cross_validation:
        e = _errors(p.calibration, None, rec, poses)
        rows.append((p, e))
        mark = "**" if p.knot_spacing_s == result.knot_spacing_s else ""
        print(
            f"| {mark}{p.knot_spacing_s:g}{mark} | {p.n_parameters} | "
            f"{p.identification_cost:.2f} | "
            f"{mark}{p.validation_cost:.2f}{mark} | {e[0]:.3f} | {e[1]:.3f} | {e[2]:.4f} |"
        )
    fe = _errors(None, result, rec, poses)
    print()
    print(
        f"chosen by cross-validation: Δt = {result.knot_spacing_s:g} s; the final fit on all "
        f"the data: {fe[0]:.3f} ms, {fe[1]:.3f} mm, {fe[2]:.4f}°. Without cross-validation the "
        "objective alone keeps falling with the model size and would pick the finest spline."
    )
    print()
    if figures is None:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [p.n_parameters for p, _ in rows]
    fig, ax = plt.subplots(2, 1, figsize=(7, 6.5), sharex=True)
    ax[0].loglog(n, [p.identification_cost for p, _ in rows], "o-", label="objective (no CV)")
    ax[0].loglog(n, [p.validation_cost for p, _ in rows], "s-", label="validation cost (CV)")
    ax[0].set_ylabel("cost")
    ax[0].legend()
    ax[1].semilogx(n, [e[0] for _, e in rows], "o-", label="delay (ms)")
    ax[1].semilogx(n, [e[1] for _, e in rows], "s-", label="lever arm (mm)")
    ax[1].semilogx(n, [10 * e[2] for _, e in rows], "^-", label="rotation (0.1°)")
    ax[1].set_yscale("log")
    ax[1].set_xlabel("spline parameters")
    ax[1].set_ylabel("worst true error")
    ax[1].legend()
    fig.suptitle("Figure 3: cost and true calibration error vs model size")
    fig.tight_layout()
    path = figures / "calibration_figure3.png"
    fig.savefig(path, dpi=110)
    print(f"figure: {path}")
    print()


def coverage(seeds: int) -> None:
    poses = ("pose_a", "pose_b")
    print("## 2. σ against the true error, repeated simulations")
    print()
    print(
        f"calibration_imu_two_pose, 10 s, seeds 0-{seeds - 1}, Δt = 0.05 s; 8 figures per seed "
        "(delay and lever arm x, y, z of both pose sensors)"
    )
    print()
    print("| configured noise | σ | within 1σ | within 2σ | RMS of error/σ |")
    print("| --- | --- | --- | --- | --- |")
    opts = CalibrationOptions(knot_spacings_s=(0.05,))
    for label, factor in (("right", 1.0), ("3× too small", 3.0)):
        z: dict[str, list[FloatArray]] = {
            "reported (residual-scaled sandwich)": [],
            "Fisher": [],
        }
        for seed in range(seeds):
            rec = simulate(calibration_imu_two_pose(10.0), seed)
            ser = {
                k: replace(v, covariance=v.covariance / factor**2)
                for k, v in _series(rec, poses).items()
            }
            result = calibrate(ser, _problem(poses, opts))
            for name in poses:
                s, truth = result.sensors[name], rec.sensors[name]
                err = np.r_[
                    s.time_offset_s - truth.time_offset_s,
                    np.array(s.translation) - np.array(truth.mounting.translation_m),
                ]
                z["reported (residual-scaled sandwich)"].append(
                    err / np.r_[s.time_offset_std_s, s.translation_std]
                )
                z["Fisher"].append(
                    err / np.r_[s.fisher_std["time_offset"], s.fisher_std["translation"]]
                )
        for kind, values in z.items():
            a = np.abs(np.array(values))
            print(
                f"| {label} | {kind} | {100 * np.mean(a < 1):.0f} % | "
                f"{100 * np.mean(a < 2):.0f} % | "
                f"{float(np.sqrt(np.mean(a * a))):.2f} |"
            )
    print()


def euroc_halves() -> None:
    from vind.calibration.io import apply_offset_shifts, bind_setup, load_setup
    from vind.interop import open_recording

    print("## 3. σ against the spread of the two EuRoC halves")
    print()
    if not EUROC.is_dir():
        print(f"skipped: {EUROC} is absent")
        print()
        return
    rec = open_recording(EUROC)
    out = {}
    for half in ("first", "second"):
        setup = ROOT / "examples" / "euroc" / f"calibration_{half}_half.yaml"
        bound = bind_setup(load_setup(setup), rec, EUROC)
        out[half] = apply_offset_shifts(
            calibrate(bound.series, bound.problem), bound.shifts_s
        ).sensors["vicon0"]
    a, b = out["first"], out["second"]
    diff = np.r_[
        np.array(a.translation) - np.array(b.translation),
        so3_log(matrix_from_quat(a.rotation_wxyz).T @ matrix_from_quat(b.rotation_wxyz)),
        a.time_offset_s - b.time_offset_s,
    ]
    rep = np.hypot(
        np.r_[a.translation_std, a.rotation_std_rad, a.time_offset_std_s],
        np.r_[b.translation_std, b.rotation_std_rad, b.time_offset_std_s],
    )
    fis = np.hypot(
        np.r_[a.fisher_std["translation"], a.fisher_std["rotation"], a.fisher_std["time_offset"]],
        np.r_[b.fisher_std["translation"], b.fisher_std["rotation"], b.fisher_std["time_offset"]],
    )
    names = ["lever x", "lever y", "lever z", "rot x", "rot y", "rot z", "clock"]
    units = [1e3, 1e3, 1e3, math.degrees(1), math.degrees(1), math.degrees(1), 1e3]
    unit_names = ["mm"] * 3 + ["°"] * 3 + ["ms"]
    print("| quantity | first − second | reported σ of the difference | /σ | Fisher σ | /σ |")
    print("| --- | --- | --- | --- | --- | --- |")
    for i, n in enumerate(names):
        print(
            f"| {n} | {diff[i] * units[i]:+.3f} {unit_names[i]} | {rep[i] * units[i]:.3f} | "
            f"{abs(diff[i]) / rep[i]:.2f} | {fis[i] * units[i]:.4f} | {abs(diff[i]) / fis[i]:.1f} |"
        )
    print()
    print(
        "noise inflation κ = ŝ²·τ of the first half (per whitened component): "
        f"vicon0 {np.round(a.noise_inflation, 1).tolist()}"
    )
    print()


def drifting_bias(seeds: int) -> None:
    walk_g, walk_a = 2e-3, 2e-2
    poses = ("pose_a",)
    print("## 4. Continuous bias: drifting gyro and accelerometer biases")
    print()
    print(
        f"calibration_imu_two_pose with IMU bias random walks {walk_g:g} rad/s/√s and "
        f"{walk_a:g} m/s²/√s, IMU + pose_a, 30 s, Δt = 0.05 s, seeds 0-{seeds - 1}"
    )
    print()
    print(
        "| seed | bias model | gyro bias RMS error (rad/s) | accel bias RMS error (m/s²) | "
        "whitened RMS gyro / accel | delay error (ms) | lever-arm error (mm) | time (s) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    opts = CalibrationOptions(knot_spacings_s=(0.05,))
    for seed in range(seeds):
        sc = calibration_imu_two_pose(30.0)
        base = sc.sensors[0]
        assert isinstance(base, ImuSensor)
        sc = replace(
            sc,
            sensors=(replace(base, gyro_bias_walk=walk_g, accel_bias_walk=walk_a), *sc.sensors[1:]),
        )
        rec = simulate(sc, seed)
        truth = rec.samples["imu"]
        assert isinstance(truth, ImuSamples)
        ser = _series(rec, poses)
        for label, kw in (
            ("constant", {}),
            ("spline, 3 s knots", {"gyro_walk": walk_g, "accel_walk": walk_a}),
        ):
            t0 = time.perf_counter()
            r = calibrate(ser, _problem(poses, opts, **kw))
            el = time.perf_counter() - t0
            t_s = (ser["gyro"].stamps_ns - r.t0_ns).astype(np.float64) * 1e-9
            errs = []
            for name, true in (("gyro", truth.gyro_bias_rad_s), ("accel", truth.accel_bias_m_s2)):
                s = r.sensors[name]
                est = (
                    s.bias_curve.at(t_s) if s.bias_curve is not None else np.array(s.bias)[None, :]
                )
                errs.append(float(np.sqrt(np.mean((est - true) ** 2))))
            e = _errors(None, r, rec, poses)
            w = [r.sensors[k].residuals_after.whitened_rms for k in ("gyro", "accel")]
            print(
                f"| {seed} | {label} | {errs[0]:.2e} | {errs[1]:.2e} | {w[0]:.2f} / {w[1]:.2f} | "
                f"{e[0]:.3f} | {e[1]:.3f} | {el:.1f} |"
            )
    print()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=12, help="seeds of the repeated simulations")
    ap.add_argument("--figures", type=Path, help="folder for calibration_figure3.png")
    ap.add_argument("--skip-euroc", action="store_true")
    args = ap.parse_args(argv)
    if args.seeds < 1:
        print("results_calibration: --seeds: expected ≥ 1", file=sys.stderr)
        return 1
    if args.figures is not None:
        args.figures.mkdir(parents=True, exist_ok=True)
    figure3(args.figures)
    coverage(args.seeds)
    if not args.skip_euroc:
        euroc_halves()
    drifting_bias(min(args.seeds, 3))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
