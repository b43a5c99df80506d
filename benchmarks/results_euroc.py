"""EuRoC V2_03_difficult: the 3D IMU-driven EKF fusing the Vicon pose at 2 Hz, scored against
the Vicon samples it did not fuse (100 Hz less every 50th), with the Vicon extrinsic and clock
offset as ``vind calibrate`` found them against the dataset's published extrinsic and none.

Rows (each the same filter, ``examples/euroc/imu_vicon_ekf.yaml``, only ``vicon0``'s extrinsic
and time offset differ, its initial pose the first Vicon pose through that extrinsic):

- calibrated on the first half (0-58.4 s) by ``vind calibrate``'s library path: scored on the
  second half only, so nothing scored was seen by the calibration (the headline);
- calibrated on all 117 s (in-sample: the calibration saw the scored samples);
- the published extrinsic of EuRoC's ``vicon0/sensor.yaml`` (T_BS), clock offset 0 (the raw
  Vicon stamps), and the same with the calibrated offset (what the clock alone is worth);
- no extrinsic (identity, offset 0).

Scores: RMSE and median of the position and the rotation error of the predicted Vicon pose
(the track through each row's own extrinsic and offset), on the held-out samples of the
second half. Needs ``../shared/data/euroc_v2_03``.

Run: ``python benchmarks/results_euroc.py [--plot FILE.png]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vind.apps.replay import replay
from vind.calibration import calibrate
from vind.calibration.io import apply_offset_shifts, bind_setup, load_setup
from vind.config import load_config_text
from vind.geometry import matrix_from_quat, quat_from_matrix, so3_log
from vind.interop import Recording, open_recording
from vind.tools.held_out import HeldOutScore, score_held_out_poses, split_every

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "euroc"
DATA = ROOT.parent / "shared" / "data" / "euroc_v2_03"

#: EuRoC's vicon0/sensor.yaml T_BS (the marker body in the IMU frame), as published with the
#: dataset for its Vicon-room sequences.
PUBLISHED_R = np.array(
    [
        [0.33638, -0.01749, 0.94156],
        [-0.02078, -0.99972, -0.01114],
        [0.94150, -0.01582, -0.33665],
    ]
)
PUBLISHED_T = np.array([0.06901, -0.02781, -0.12395])
FUSE_EVERY = 50  # 100 Hz Vicon -> 2 Hz fused


@dataclass(frozen=True)
class Row:
    name: str
    translation: NDArray[np.float64]
    rotation_wxyz: NDArray[np.float64]
    time_offset_s: float


def _orthonormal(R: NDArray[np.float64]) -> NDArray[np.float64]:
    U, _, Vt = np.linalg.svd(R)
    out: NDArray[np.float64] = U @ Vt
    return out


def _calibrated(rec: Recording, config: str) -> tuple[Row, float]:
    t0 = time.perf_counter()
    bound = bind_setup(load_setup(EXAMPLE / config), rec, DATA)
    result = apply_offset_shifts(calibrate(bound.series, bound.problem), bound.shifts_s)
    s = result.sensors["vicon0"]
    return (
        Row(config, np.array(s.translation), np.array(s.rotation_wxyz), s.time_offset_s),
        time.perf_counter() - t0,
    )


def _filter_text(row: Row, rec: Recording) -> str:
    """imu_vicon_ekf.yaml with this row's extrinsic and offset (and no `extends`)."""
    t = ", ".join(f"{x:.9f}" for x in row.translation)
    q = ", ".join(f"{x:.9f}" for x in row.rotation_wxyz)
    base = (EXAMPLE / "imu_vicon_ekf.yaml").read_text(encoding="utf-8")
    base = base.replace("extends: result.yaml\n", "")
    return base.replace(
        "    vicon0:\n      rate_hz: 100\n",
        "    vicon0:\n      rate_hz: 100\n"
        f"      extrinsic: {{translation: [{t}], rotation_wxyz: [{q}]}}\n"
        f"      time_offset_s: {row.time_offset_s:.9f}\n",
    )


def _initial_pose(row: Row, rec: Recording) -> dict[str, float]:
    """The body pose of the first Vicon sample through the row's extrinsic."""
    v = rec.streams["vicon0#pose"].values[0]
    R_wv = matrix_from_quat(v[3:7])
    R_bv = matrix_from_quat(row.rotation_wxyz)
    R_wb = R_wv @ R_bv.T
    p_wb = v[:3] - R_wb @ row.translation
    q = quat_from_matrix(R_wb)
    return {
        "px": float(p_wb[0]),
        "py": float(p_wb[1]),
        "pz": float(p_wb[2]),
        "qw": float(q[0]),
        "qx": float(q[1]),
        "qy": float(q[2]),
        "qz": float(q[3]),
    }


def run_row(row: Row, rec: Recording, start_ns: int) -> tuple[HeldOutScore, float, int]:
    """Replay the EKF with the row's calibration; score on held-out samples after start."""
    fused, held = split_every(rec.streams["vicon0#pose"], FUSE_EVERY)
    sub = Recording(rec.source)
    sub.streams.update(rec.streams)
    sub.streams["vicon0#pose"] = fused
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "ekf.yaml"
        path.write_text(_filter_text(row, rec), encoding="utf-8")
        config = load_config_text(path.read_text(encoding="utf-8"), str(path), base_dir=EXAMPLE)
    t0 = time.perf_counter()
    result = replay(config, sub, initial_state=_initial_pose(row, rec))
    elapsed = time.perf_counter() - t0
    tr = result.tracks["ekf"]
    score = score_held_out_poses(
        tr.stamps_ns,
        tr.position_m,
        tr.q_wxyz,
        held,
        row.translation,
        row.rotation_wxyz,
        row.time_offset_s,
        start_ns=start_ns,
    )
    applied = int(tr.stats["vicon0"]["applied"])
    return score, elapsed, applied


Scored = tuple[Row, HeldOutScore, float, int]


def rows_and_scores(rec: Recording) -> tuple[list[Scored], dict[str, float]]:
    first, t_first = _calibrated(rec, "calibration_first_half.yaml")
    full, t_full = _calibrated(rec, "calibration.yaml")
    q_pub = quat_from_matrix(_orthonormal(PUBLISHED_R))
    rows = [
        Row("calibrated (first half)", first.translation, first.rotation_wxyz, first.time_offset_s),
        Row(
            "calibrated (all, in-sample)", full.translation, full.rotation_wxyz, full.time_offset_s
        ),
        Row("published extrinsic, offset 0", PUBLISHED_T, q_pub, 0.0),
        Row("published extrinsic, calibrated offset", PUBLISHED_T, q_pub, first.time_offset_s),
        Row("none (identity, offset 0)", np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), 0.0),
    ]
    imu = rec.streams["imu0#gyro"].stamps_ns
    start_ns = int(imu[0] + 58.4e9)
    out = []
    for row in rows:
        score, elapsed, applied = run_row(row, rec, start_ns)
        out.append((row, score, elapsed, applied))
    dR = so3_log(matrix_from_quat(first.rotation_wxyz).T @ _orthonormal(PUBLISHED_R))
    info = {
        "calibration_first_half_s": t_first,
        "calibration_all_s": t_full,
        "published_vs_calibrated_rotation_deg": math.degrees(float(np.linalg.norm(dR))),
        "published_vs_calibrated_translation_mm": 1e3
        * float(np.linalg.norm(PUBLISHED_T - first.translation)),
    }
    return out, info


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plot", type=Path, help="write a bar chart of the errors")
    args = ap.parse_args(argv)
    if not DATA.is_dir():
        print(f"results_euroc: {DATA} is absent; nothing to measure", file=sys.stderr)
        return 1
    rec = open_recording(DATA)
    results, info = rows_and_scores(rec)
    print("EuRoC V2_03_difficult: imu3d EKF, Vicon fused at 2 Hz, scored on the held-out")
    print("Vicon samples of 58.4-116.9 s (predicted marker pose vs measured)")
    print()
    print(
        "| Vicon calibration | position RMSE (mm) | median (mm) | rotation RMSE (°) | "
        "median (°) | scored | fused | replay (s) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for row, s, elapsed, applied in results:
        print(
            f"| {row.name} | {1e3 * s.position_rmse_m:.1f} | {1e3 * s.position_median_m:.1f} | "
            f"{s.rotation_rmse_deg:.2f} | {s.rotation_median_deg:.2f} | {s.count} | {applied} | "
            f"{elapsed:.1f} |"
        )
    print()
    print(
        f"calibration time: first half {info['calibration_first_half_s']:.1f} s, all "
        f"{info['calibration_all_s']:.1f} s; the published extrinsic lies "
        f"{info['published_vs_calibrated_rotation_deg']:.2f}° and "
        f"{info['published_vs_calibrated_translation_mm']:.1f} mm from the first-half calibration"
    )
    if args.plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(1, 2, figsize=(11, 3.8))
        names = [r.name for r, *_ in results]
        y = np.arange(len(names))
        ax[0].barh(y, [1e3 * s.position_rmse_m for _, s, *_ in results])
        ax[0].set_xscale("log")
        ax[0].set_xlabel("position RMSE (mm)")
        ax[0].set_yticks(y, names)
        ax[1].barh(y, [s.rotation_rmse_deg for _, s, *_ in results])
        ax[1].set_xscale("log")
        ax[1].set_xlabel("rotation RMSE (°)")
        ax[1].set_yticks(y, [""] * len(names))
        fig.suptitle("EuRoC V2_03: EKF with Vicon at 2 Hz, held-out Vicon samples (2nd half)")
        fig.tight_layout()
        fig.savefig(args.plot, dpi=110)
        print(f"plot: {args.plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
