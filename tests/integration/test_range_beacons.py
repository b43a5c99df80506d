"""vind replay of the range-beacon examples against their ground truth.

Each example (wheel odometry + ranges to 4 beacons, fused directly with the offline-calibrated
range model) must stay close to the ground truth over its whole run. The bounds are the ATEs
measured when the examples were written (Plaza 1: 0.39 m RMS over 1.9 km, Plaza 2: 0.41 m over
1.4 km, Labyrinth: 0.061 m over 9 m) with a margin of about 50 %.

``plaza1_ekf_selfcal`` estimates the range scale and bias online from scale 1, bias 0 instead
of taking the offline fit: measured 0.385 m RMS (0.387 m with the offline fit), so it is held to
the offline configuration's own bound, and its final scale must agree with the offline fit
(1.0693) within 0.5 % (measured 1.0665 ± 0.0013).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import vind.cli.main as cli
from vind.interop import open_recording
from vind.tools import PoseTrajectory, evaluate, read_trajectory

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "range_beacons"

CASES = [
    ("plaza1_ekf", "plaza_cmu/Plaza1_.mat", "Plaza1", 0.6),
    ("plaza1_ekf_selfcal", "plaza_cmu/Plaza1_.mat", "Plaza1", 0.6),
    ("plaza2_ekf", "plaza_cmu/Plaza2_.mat", "Plaza2", 0.6),
    ("labyrinth_ekf", "labyrinth_tuc", "Indoor_UWB", 0.1),
]


@pytest.mark.slow
@pytest.mark.parametrize(("config", "data", "name", "bound_m"), CASES)
def test_range_example_tracks_the_ground_truth(
    shared_data: Path, tmp_path: Path, config: str, data: str, name: str, bound_m: float
) -> None:
    recording = shared_data / "range_beacons" / data
    out = tmp_path / config
    args = ["replay", str(EXAMPLES / f"{config}.yaml"), str(recording), "-o", str(out), "-q"]
    assert cli.main(args) == 0
    estimate = read_trajectory(out / "ekf.tum", "ekf")
    truth = open_recording(recording).stream(f"{name}#truth")
    xyz = np.column_stack([truth.values[:, :2], np.zeros(len(truth))])
    reference = PoseTrajectory(truth.stamps_ns, xyz, name="truth")
    ev = evaluate(estimate, reference, align="none", max_dt_s=0.2)
    assert len(ev.association) > 0.9 * len(reference)  # the whole run is scored
    assert ev.ate.translation.rmse < bound_m, ev.ate.translation.rmse
    summary = json.loads((out / "summary.json").read_text())
    streams = summary["ekf"]["streams"]
    ranges = next(s for n, s in streams.items() if n in {"radio", "uwb"})
    assert ranges["applied"] > 0.95 * ranges["received"]  # the gate drops only outliers
    assert 0.5 < ranges["mean_nis"] < 2.0  # consistent: NIS ≈ χ²(1) on average


@pytest.mark.slow
def test_online_range_calibration_agrees_with_the_offline_fit(
    shared_data: Path, tmp_path: Path
) -> None:
    recording = shared_data / "range_beacons" / "plaza_cmu" / "Plaza1_.mat"
    out = tmp_path / "selfcal"
    config = EXAMPLES / "plaza1_ekf_selfcal.yaml"
    assert cli.main(["replay", str(config), str(recording), "-o", str(out), "-q"]) == 0
    header = (out / "ekf_state.csv").read_text().splitlines()[0].split(",")
    last = np.loadtxt(out / "ekf_state.csv", delimiter=",", skiprows=1)[-1]
    scale = last[header.index("radio.range_scale")]
    bias = last[header.index("radio.range_bias_m")]
    sigma_scale = last[header.index("sigma_radio.range_scale")]
    assert abs(scale - 1.0693) < 0.005, scale  # calibrate_ranges.py's fit on the ground truth
    assert -0.3 < bias < 0.4, bias  # the fit's 0.032 m; the filter's σ is 0.045 m
    assert sigma_scale < 0.005  # learnt from 0.1
    summary = json.loads((out / "summary.json").read_text())
    radio = summary["ekf"]["streams"]["radio"]
    assert 0 < radio["downweighted"] < 0.05 * radio["received"]  # Huber: the outliers only
    assert "down-weighted" in (out / "summary.txt").read_text()
