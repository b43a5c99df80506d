"""``vind evaluate`` against each data set's own reference reproduces docs/datasets.md.

Each example is replayed (as ``vind replay`` does) and scored from the command line against
the reference the data set ships: EuRoC's raw Vicon through the calibrated extrinsic and clock
offset, the Plaza ``.mat`` ground truth, the Labyrinth ground-truth text, robot_localization
bag 1's NavSatFix as ENU. The bounds are loose around the documented figures (they move with
the filter's tuning, not with the evaluation).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from vind.apps.replay import replay, write_outputs
from vind.cli.main import main
from vind.config import load_config
from vind.interop import open_recording

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.integration


def _replay(config: str, recording: Path, out: Path) -> Path:
    write_outputs(replay(load_config(ROOT / config), open_recording(recording)), out)
    return out


def _evaluate(tmp: Path, *argv: str) -> dict[str, Any]:
    doc = tmp / "ev.json"
    assert main(["evaluate", *argv, "--json", str(doc)]) == 0
    (est,) = json.loads(doc.read_text())["estimates"]
    assert isinstance(est, dict)
    return est


def test_euroc_against_the_raw_vicon_through_the_calibrated_extrinsic(
    shared_data: Path, tmp_path: Path
) -> None:
    data = shared_data / "euroc_v2_03"
    out = _replay("examples/euroc/imu_vicon_ekf.yaml", data, tmp_path / "euroc")
    common = [str(out), "-r", str(data / "vicon0"), "--align", "none"]
    ext = ["--extrinsic", str(ROOT / "examples/euroc/result.yaml") + ":vicon0"]
    # the documented 1.5 mm / 0.30° pair each estimate with the nearest Vicon pose
    near = _evaluate(tmp_path, *common, *ext, "--association", "nearest")
    assert 0.0010 < near["ate_m"]["rmse"] < 0.0020
    assert 0.25 < near["ate_rotation_rad"]["rmse"] * 57.29578 < 0.35
    assert near["association"]["time_offset_s"] == pytest.approx(-0.199892098)
    interp = _evaluate(tmp_path, *common, *ext)
    assert interp["ate_m"]["rmse"] < 0.0010  # the reference interpolated to the estimate
    assert interp["nees_position"]["mean"] < 3.0  # the filter is on the cautious side
    # without the extrinsic: the 14 cm lever arm and the half turn, as the issue found them
    plain = _evaluate(tmp_path, *common)
    assert plain["ate_m"]["rmse"] > 0.1 and plain["ate_rotation_rad"]["rmse"] > 3.0


@pytest.mark.parametrize(
    ("config", "data", "ate_m", "extra"),
    [
        ("plaza1_ekf", "plaza_cmu/Plaza1_.mat", 0.387, []),
        ("plaza2_ekf", "plaza_cmu/Plaza2_.mat", 0.388, ["--position-only"]),
        ("labyrinth_ekf", "labyrinth_tuc", 0.0546, []),
        ("labyrinth_ekf", "labyrinth_tuc/Indoor_UWB_GT.txt", 0.0546, []),
    ],
)
def test_range_beacon_sets_against_their_ground_truth(
    shared_data: Path, tmp_path: Path, config: str, data: str, ate_m: float, extra: list[str]
) -> None:
    ref = shared_data / "range_beacons" / data
    rec = ref if ref.suffix == ".mat" else ref.parent if ref.is_file() else ref
    out = _replay(f"examples/range_beacons/{config}.yaml", rec, tmp_path / "out")
    ev = _evaluate(
        tmp_path, str(out), "-r", str(ref), "--align", "none", "--max-dt-s", "0.2", *extra
    )
    assert ev["ate_m"]["rmse"] == pytest.approx(ate_m, rel=0.15)
    if extra:
        assert ev["ate_rotation_rad"] is None  # Plaza 2's heading is the robot's backward axis


def test_robot_localization_bag1_against_its_gps_fixes(shared_data: Path, tmp_path: Path) -> None:
    bag = shared_data / "robot_localization" / "test1_husky_gps_imu_odom.bag"
    ex = "examples/robot_localization"
    gps = _replay(f"{ex}/bag1_gps_ekf.yaml", bag, tmp_path / "gps")
    plain = _replay(f"{ex}/bag1_ekf.yaml", bag, tmp_path / "plain")
    common = ["-r", str(bag), "--max-dt-s", "0.5"]
    flat = _evaluate(tmp_path, str(gps), *common, "--align", "none", "--horizontal")
    full = _evaluate(tmp_path, str(gps), *common, "--align", "none")
    assert flat["ate_m"]["rmse"] == pytest.approx(0.89, rel=0.1)
    assert full["ate_m"]["rmse"] == pytest.approx(1.57, rel=0.1)
    drift = _evaluate(tmp_path, str(plain), *common, "--align", "se2", "--horizontal")
    assert drift["ate_m"]["rmse"] == pytest.approx(21.3, rel=0.1)
    assert drift["alignment"]["yaw_deg"] == pytest.approx(108.6, abs=2.0)
