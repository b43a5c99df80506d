"""Range beacons with the range scale and bias estimated online (no ground truth used), against
dead reckoning (benchmarks/results_ranges.py's headline rows, loosely bounded): Plaza 2 and the
Labyrinth, whose examples otherwise take an offline fit.

Skipped (with the reason) when the recorded data is absent.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from vind.apps.replay import replay
from vind.config import load_config_text
from vind.interop import open_recording
from vind.tools import PoseTrajectory, evaluate

pytestmark = pytest.mark.slow

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "range_beacons"
ONLINE = (
    "range_model: {estimate_scale: true, estimate_bias: true, scale: 1.0, bias_m: 0.0, "
    "scale_sigma: 0.1, bias_sigma_m: 0.5, robust: huber}"
)


def _ate(text: str, config: str, recording: Path, topic: str) -> float:
    rec = open_recording(recording)
    truth = rec.stream(f"{topic}#truth")
    ref = PoseTrajectory(
        truth.stamps_ns, np.column_stack([truth.values[:, :2], np.zeros(len(truth))]), name="truth"
    )
    track = replay(load_config_text(text, config, base_dir=EXAMPLES), rec).tracks["ekf"]
    est = PoseTrajectory(track.stamps_ns, track.position_m, name="ekf")
    return float(evaluate(est, ref, align="none", max_dt_s=0.2).ate.translation.rmse)


@pytest.mark.parametrize(
    ("config", "data", "topic", "sensor", "online_bound_m", "dead_reckoning_min_m"),
    [
        ("plaza2_ekf.yaml", "plaza_cmu/Plaza2_.mat", "Plaza2", "radio", 0.6, 10.0),
        ("labyrinth_ekf.yaml", "labyrinth_tuc", "Indoor_UWB", "uwb", 0.1, 0.15),
    ],
)
def test_online_range_calibration_against_dead_reckoning(
    shared_data: Path,
    config: str,
    data: str,
    topic: str,
    sensor: str,
    online_bound_m: float,
    dead_reckoning_min_m: float,
) -> None:
    recording = shared_data / "range_beacons" / data
    text = (EXAMPLES / config).read_text(encoding="utf-8")
    online, n = re.subn(r"range_model: \{[^}]*\}", ONLINE, text)
    assert n == 1
    dead, n = re.subn(
        rf"(\n    {sensor}:\n      message: Range\n      consumers: )\{{ekf: measurement\}}",
        r"\1{}",
        text,
    )
    assert n == 1
    # measured: Plaza 2 0.385 m against 32.0 m, Labyrinth 0.053 m against 0.238 m
    ate_online = _ate(online, config, recording, topic)
    ate_dead = _ate(dead, config, recording, topic)
    assert ate_online < online_bound_m, ate_online
    assert ate_dead > dead_reckoning_min_m, ate_dead
    assert ate_online < 0.5 * ate_dead
