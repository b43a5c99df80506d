"""Attitude on real data: BROAD trials through Vind's estimators, VQF, and the Figure 2 system.

BROAD — Berlin Robust Orientation Estimation Assessment Dataset (D. Laidig, M. Caruso,
A. Cereatti, T. Seel, Data 6(7), 2021), CC BY 4.0, read from ``../shared/data/broad`` beside the
project (never copied into the repository); skipped when absent. The bounds are loose guards
around the figures of ``docs/results.md`` (measured with ``benchmarks/bench_attitude.py``), so
a regression fails while machine-to-machine noise does not. Trial 21 tuned the attitude
filter's defaults; trial 10 is held out.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vind.interop import open_recording
from vind.observers import attitude_errors, attitude_filter_run

ROOT = Path(__file__).resolve().parents[2]
BROAD = ROOT / ".." / "shared" / "data" / "broad"
HELD_OUT = BROAD / "10_undisturbed_slow_translation_A.hdf5"
TUNED = BROAD / "21_undisturbed_fast_combined.mat"

pytestmark = pytest.mark.skipif(
    not (HELD_OUT.is_file() and TUNED.is_file()),
    reason=f"BROAD data not found at {BROAD} (shared data folder absent)",
)


def _trial(path: Path) -> dict[str, np.ndarray]:
    if path.suffix == ".mat":
        import scipy.io

        raw = {k: np.asarray(v) for k, v in scipy.io.loadmat(path).items() if k[0] != "_"}
        rate = float(raw["sampling_rate"].reshape(-1)[0])
    else:
        h5py = pytest.importorskip("h5py", reason="h5py (the broad extra) is not installed")
        with h5py.File(path) as f:
            raw = {k: np.asarray(f[k]) for k in f}
            rate = float(f.attrs["sampling_rate"])
    out = {
        k: np.ascontiguousarray(raw[k], dtype=np.float64)
        for k in ("imu_gyr", "imu_acc", "imu_mag", "opt_quat")
    }
    out["movement"] = raw["movement"].reshape(-1).astype(bool)
    out["dt_s"] = np.array(1.0 / rate)
    return out


@pytest.mark.parametrize(("path", "total9", "incl6"), [(HELD_OUT, 1.6, 0.7), (TUNED, 3.8, 1.9)])
def test_attitude_filter_on_broad(path: Path, total9: float, incl6: float) -> None:
    t = _trial(path)
    q9 = attitude_filter_run(t["imu_gyr"], t["imu_acc"], float(t["dt_s"]), mag=t["imu_mag"]).q_wxyz
    q6 = attitude_filter_run(t["imu_gyr"], t["imu_acc"], float(t["dt_s"])).q_wxyz
    e9 = attitude_errors(q9, t["opt_quat"], t["movement"])
    e6 = attitude_errors(q6, t["opt_quat"], t["movement"])
    print(f"{path.stem}: 9D total {e9.total_deg:.2f}°, 6D inclination {e6.inclination_deg:.2f}°")
    assert e9.total_deg < total9  # measured 1.27° (trial 10), 3.27° (trial 21)
    assert e6.inclination_deg < incl6  # measured 0.54°, 1.52°


def test_beats_vqf_on_total_9d_error() -> None:
    vqf = pytest.importorskip("vqf", reason="the vqf package (the bench extra) is not installed")
    for path in (HELD_OUT, TUNED):
        t = _trial(path)
        ours = attitude_filter_run(t["imu_gyr"], t["imu_acc"], float(t["dt_s"]), mag=t["imu_mag"])
        theirs = vqf.VQF(float(t["dt_s"])).updateBatch(t["imu_gyr"], t["imu_acc"], t["imu_mag"])
        e_ours = attitude_errors(ours.q_wxyz, t["opt_quat"], t["movement"]).total_deg
        e_vqf = attitude_errors(theirs["quat9D"], t["opt_quat"], t["movement"]).total_deg
        assert e_ours < e_vqf, (path.name, e_ours, e_vqf)  # 1.27 vs 1.80, 3.27 vs 4.08


@pytest.mark.integration
def test_figure2_on_broad_through_vind_replay(tmp_path: Path) -> None:
    """examples/broad/figure2.yaml under the ``vind replay`` command: the attitude producer's
    roll and pitch fused by a 3D EKF with the gyro, scored against the optical reference."""
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "vind", "replay", "examples/broad/figure2.yaml", str(HELD_OUT),
         "-o", str(out), "--quiet"],
        cwd=ROOT, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    streams = summary["ekf"]["streams"]
    assert streams["imu_attitude"]["applied"] > 15_000  # 100 Hz over the trial's ~194 s
    assert streams["imu_attitude"]["gated"] == 0
    # the filter's orientation against the reference at its output stamps
    tum = np.loadtxt(out / "ekf.tum")
    rec = open_recording(HELD_OUT)
    ref = rec.streams["optitrack#pose"]
    idx = np.clip(
        np.searchsorted(ref.stamps_ns, np.round(tum[:, 0] * 1e9).astype(np.int64)), 0, len(ref) - 1
    )
    q_ref = ref.values[idx, 3:7].copy()
    q_ref[(ref.mask[idx] & 0b111000) == 0] = np.nan
    q_est = tum[:, [7, 4, 5, 6]]  # TUM: x y z qx qy qz qw
    movement = _trial(HELD_OUT)["movement"][idx]
    e = attitude_errors(q_est, q_ref, movement)
    print(f"Figure 2 on BROAD 10: inclination {e.inclination_deg:.2f}°")
    assert e.inclination_deg < 0.8  # measured 0.55°
