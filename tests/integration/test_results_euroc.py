"""EuRoC V2_03_difficult, the IMU-driven EKF fusing the Vicon at 2 Hz and scored on the Vicon
samples it did not fuse (benchmarks/results_euroc.py's experiment, loosely bounded): the
extrinsic and clock offset of examples/euroc/result.yaml (``vind calibrate``'s) against the
dataset's published extrinsic with the raw clocks.

Skipped (with the reason) when the recorded data is absent.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from ruamel.yaml import YAML

from vind.apps.replay import replay
from vind.config import load_config_text
from vind.geometry import matrix_from_quat, quat_from_matrix
from vind.interop import Recording, open_recording
from vind.tools.held_out import HeldOutScore, score_held_out_poses, split_every

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("calibration")]

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "euroc"
#: EuRoC's vicon0/sensor.yaml T_BS (marker body in the IMU frame)
PUBLISHED_R = np.array(
    [[0.33638, -0.01749, 0.94156], [-0.02078, -0.99972, -0.01114], [0.94150, -0.01582, -0.33665]]
)
PUBLISHED_T = np.array([0.06901, -0.02781, -0.12395])


def _run(rec: Recording, t: np.ndarray, q: np.ndarray, tau: float) -> HeldOutScore:
    fused, held = split_every(rec.streams["vicon0#pose"], 50)
    sub = Recording(rec.source)
    sub.streams.update(rec.streams)
    sub.streams["vicon0#pose"] = fused
    text = (EXAMPLE / "imu_vicon_ekf.yaml").read_text(encoding="utf-8")
    text = text.replace("extends: result.yaml\n", "").replace(
        "    vicon0:\n      rate_hz: 100\n",
        "    vicon0:\n      rate_hz: 100\n"
        f"      extrinsic: {{translation: {list(map(float, t))}, "
        f"rotation_wxyz: {list(map(float, q))}}}\n"
        f"      time_offset_s: {tau!r}\n",
    )
    config = load_config_text(text, "ekf.yaml", base_dir=EXAMPLE)
    v = rec.streams["vicon0#pose"].values[0]
    R_wb = matrix_from_quat(v[3:7]) @ matrix_from_quat(q).T
    p_wb = v[:3] - R_wb @ t
    qb = quat_from_matrix(R_wb)
    init = dict(zip(("px", "py", "pz", "qw", "qx", "qy", "qz"), [*p_wb, *qb], strict=True))
    track = replay(config, sub, initial_state={k: float(x) for k, x in init.items()}).tracks["ekf"]
    return score_held_out_poses(track.stamps_ns, track.position_m, track.q_wxyz, held, t, q, tau)


def test_calibrated_vicon_beats_the_published_extrinsic_on_held_out_samples(
    shared_data: Path,
) -> None:
    rec = open_recording(shared_data / "euroc_v2_03")
    entry = YAML(typ="safe").load((EXAMPLE / "result.yaml").read_text(encoding="utf-8"))
    vicon = entry["parameters"]["sensors"]["vicon0"]
    t = np.array(vicon["extrinsic"]["translation"])
    q = np.array(vicon["extrinsic"]["rotation_wxyz"])
    calibrated = _run(rec, t, q, float(vicon["time_offset_s"]))
    U, _, Vt = np.linalg.svd(PUBLISHED_R)
    published = _run(rec, PUBLISHED_T, quat_from_matrix(U @ Vt), 0.0)
    # measured: 12 mm / 0.5° against 85 mm / 7.8° (benchmarks/results_euroc.py, second half)
    assert calibrated.count > 10_000
    assert calibrated.position_rmse_m < 0.03 and calibrated.rotation_rmse_deg < 1.0
    assert published.position_rmse_m > 3 * calibrated.position_rmse_m
    assert published.rotation_rmse_deg > 3 * calibrated.rotation_rmse_deg
