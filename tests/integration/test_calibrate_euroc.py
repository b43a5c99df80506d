"""``vind calibrate`` on EuRoC V2_03_difficult (IMU + raw Vicon, ../shared/data/euroc_v2_03):
the example configuration runs end to end, the result is physically plausible and repeatable
across the two halves of the recording, equals the committed examples/euroc/result.yaml, and
the example EKF that extends it runs.

Skipped (with the reason) when the recorded data is absent (a clone outside the workspace).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from ruamel.yaml import YAML

import vind.cli.main as main_module
from vind.calibration import calibrate
from vind.calibration.io import apply_offset_shifts, bind_setup, load_setup
from vind.config import load_config_text
from vind.geometry import matrix_from_quat, so3_log
from vind.interop import Recording, open_recording

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("calibration")]

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "euroc"


def _sensors(path: Path) -> dict[str, dict[str, object]]:
    data = YAML(typ="safe").load(path.read_text(encoding="utf-8"))
    sensors: dict[str, dict[str, object]] = data["parameters"]["sensors"]
    return sensors


def _pose(entry: dict[str, object]) -> tuple[np.ndarray, np.ndarray, float]:
    ext = entry["extrinsic"]
    assert isinstance(ext, dict)
    offset = entry["time_offset_s"]
    assert isinstance(offset, float)
    return np.array(ext["translation"]), matrix_from_quat(ext["rotation_wxyz"]), offset


def test_euroc_calibration_end_to_end(
    shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = shared_data / "euroc_v2_03"
    out = tmp_path / "result.yaml"
    report = tmp_path / "report"
    code = main_module.main(
        [
            "calibrate",
            str(EXAMPLE / "calibration.yaml"),
            str(data),
            "--output",
            str(out),
            "--report",
            str(report),
        ]
    )
    assert code == 0, capsys.readouterr().err
    t, R, tau = _pose(_sensors(out)["vicon0"])
    # the clocks differ by about 0.2 s (20 Vicon periods), found by the ±2 s search
    assert 0.19 < tau < 0.21
    # a marker body rigidly attached near the IMU on the MAV: a lever arm of centimetres
    assert 0.02 < float(np.linalg.norm(t)) < 0.25
    # physics: at the start the MAV stands still; the IMU's mean specific force (the up
    # direction in the IMU frame) must be the Vicon frame's up seen through the extrinsic
    imu = np.loadtxt(data / "imu0" / "data.csv", delimiter=",", skiprows=1, max_rows=200)
    up_imu = imu[:, 4:7].mean(axis=0)
    vicon = np.loadtxt(data / "vicon0" / "data.csv", delimiter=",", skiprows=1, max_rows=20)
    R_wv = matrix_from_quat(vicon[0, 4:8])
    up_from_vicon = R @ R_wv.T @ np.array([0.0, 0.0, 1.0])
    cos = float(up_imu @ up_from_vicon) / float(np.linalg.norm(up_imu))
    assert math.degrees(math.acos(min(cos, 1.0))) < 5.0
    # the committed example result is this one
    t0, R0, tau0 = _pose(_sensors(EXAMPLE / "result.yaml")["vicon0"])
    np.testing.assert_allclose(t, t0, atol=2e-5)
    assert math.degrees(float(np.linalg.norm(so3_log(R0.T @ R)))) < 1e-3
    assert tau == pytest.approx(tau0, abs=2e-6)
    text = (report / "report.txt").read_text(encoding="utf-8")
    assert "vicon0 (pose3d, 11664 samples)" in text
    for f in ("cross_validation.png", "raw_vs_calibrated.png"):
        assert (report / f).stat().st_size > 50_000


def test_euroc_halves_agree(shared_data: Path) -> None:
    """The two halves (58 s each) calibrated separately: the differences are the repeatability
    the README reports (a few mm, a few tenths of a degree, a fraction of a millisecond), and
    the reported σ, scaled by the residuals, accounts for them (every component of the
    difference within 3σ of the difference), where the Fisher σ of the datasheet noise is an
    order of magnitude too small."""
    data = shared_data / "euroc_v2_03"
    rec = open_recording(data)
    out = {}
    sig = {}
    for half in ("first", "second"):
        bound = bind_setup(load_setup(EXAMPLE / f"calibration_{half}_half.yaml"), rec, data)
        result = apply_offset_shifts(calibrate(bound.series, bound.problem), bound.shifts_s)
        s = result.sensors["vicon0"]
        out[half] = (np.array(s.translation), matrix_from_quat(s.rotation_wxyz), s.time_offset_s)
        sig[half] = (
            np.r_[s.translation_std, s.rotation_std_rad, s.time_offset_std_s],
            np.r_[
                s.fisher_std["translation"], s.fisher_std["rotation"], s.fisher_std["time_offset"]
            ],
        )
    (t1, R1, tau1), (t2, R2, tau2) = out["first"], out["second"]
    assert float(np.linalg.norm(t1 - t2)) < 5e-3
    assert math.degrees(float(np.linalg.norm(so3_log(R1.T @ R2)))) < 0.5
    assert abs(tau1 - tau2) < 0.5e-3
    diff = np.abs(np.r_[t1 - t2, so3_log(R1.T @ R2), tau1 - tau2])
    scaled = np.hypot(sig["first"][0], sig["second"][0])
    fisher = np.hypot(sig["first"][1], sig["second"][1])
    assert np.all(diff < 3.0 * scaled), diff / scaled
    assert float(np.max(diff / fisher)) > 10.0, diff / fisher


def test_the_example_ekf_extends_the_result_and_runs(shared_data: Path) -> None:
    """examples/euroc/imu_vicon_ekf.yaml (extends result.yaml) over the first 4 s (the replay
    of all 117 s takes about a minute)."""
    from vind.apps.replay import replay

    text = (EXAMPLE / "imu_vicon_ekf.yaml").read_text(encoding="utf-8")
    config = load_config_text(text, "imu_vicon_ekf.yaml", base_dir=EXAMPLE)
    vicon = config.sensor("vicon0")
    t, _, tau = _pose(_sensors(EXAMPLE / "result.yaml")["vicon0"])
    np.testing.assert_allclose(vicon.translation(), t)
    assert vicon.params.time_offset_s == tau
    full = open_recording(shared_data / "euroc_v2_03")
    t_end = full.start_ns + 4 * 10**9
    rec = Recording(full.source)
    for name, batch in full.streams.items():
        n = int(np.searchsorted(batch.stamps_ns, t_end))
        rec.streams[name] = batch.slice(0, n)
    result = replay(config, rec)
    stats = result.tracks["ekf"].stats["vicon0"]
    assert stats["applied"] > 0.9 * stats["received"]
