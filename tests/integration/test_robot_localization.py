"""vind replay over robot_localization's regression-test bags, configured as its tests are.

robot_localization's own tests (test_ekf_localization_node_bag{1,2}.test and the UKF
equivalents) replay these bags and require the final pose within a tolerance of recorded
values; the values below are those tests' final_x/y/z, as we recall them from its repository
(not re-checked here: no ROS install). Vind configured the same way must land there too.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import vind.cli.main as cli
from vind.interop import read_tum

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "robot_localization"

CASES = [
    ("bag1_ekf", "test1_husky_gps_imu_odom.bag", (-39.7333, -76.9820, -2.4427)),
    ("bag1_ukf", "test1_husky_gps_imu_odom.bag", (-39.7333, -76.9820, -2.4427)),
    ("bag2_ekf", "test2_jackal_imu_odom.bag", (1.0110, 3.5774, 0.7376)),
    ("bag2_ukf", "test2_jackal_imu_odom.bag", (1.0110, 3.5774, 0.7376)),
]


@pytest.mark.slow
@pytest.mark.parametrize(("config", "bag", "final"), CASES)
def test_final_pose_matches_robot_localization(
    shared_data: Path, tmp_path: Path, config: str, bag: str, final: tuple[float, float, float]
) -> None:
    out = tmp_path / config
    code = cli.main(
        [
            "replay",
            str(EXAMPLES / f"{config}.yaml"),
            str(shared_data / "robot_localization" / bag),
            "--output",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    (tum,) = out.glob("*.tum")
    t, p, q = read_tum(tum)
    assert np.all(np.diff(t) > 0)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    assert np.all(np.abs(p[-1] - np.array(final)) < 0.5), p[-1]
    summary = (out / "summary.txt").read_text()
    assert "late" in summary and "rejected" in summary


@pytest.mark.slow
def test_gps_configuration_tracks_the_fixes(shared_data: Path, tmp_path: Path) -> None:
    from vind.interop import open_recording
    from vind.observers import EnuDatum, enu_from_geodetic

    bag = shared_data / "robot_localization" / "test1_husky_gps_imu_odom.bag"
    out = tmp_path / "gps"
    assert (
        cli.main(["replay", str(EXAMPLES / "bag1_gps_ekf.yaml"), str(bag), "-o", str(out), "-q"])
        == 0
    )
    fixes = open_recording(bag).gnss["/fix"]
    lla = fixes.lat_lon_alt
    enu = enu_from_geodetic(lla[:, 0], lla[:, 1], lla[:, 2], EnuDatum(*lla[0]))
    t, p, _ = read_tum(out / "husky.tum")
    ex = np.interp(fixes.stamps_ns, t, p[:, 0]) - enu[:, 0]
    ey = np.interp(fixes.stamps_ns, t, p[:, 1]) - enu[:, 1]
    rms = float(np.sqrt(np.mean(ex**2 + ey**2)))
    # measured 0.87 m horizontal RMS against 0.9 m-sigma SBAS fixes, no alignment (3.7 m before
    # the IMU's yaw was fused through its estimated heading offset)
    assert rms < 1.5
    # the offset the filter learned: the IMU's heading reference is ~114° from east (the
    # alignment of the GPS-free track gives 108.6°, drift included)
    with (out / "husky_state.csv").open(encoding="utf-8") as f:
        header = f.readline().strip().split(",")
    last = np.loadtxt(out / "husky_state.csv", delimiter=",", skiprows=1)[-1]
    offset_deg = np.degrees(last[header.index("imu_orientation.yaw_offset")])
    sigma_deg = np.degrees(last[header.index("sigma_imu_orientation.yaw_offset")])
    assert 100.0 < offset_deg < 125.0 and sigma_deg < 2.0


@pytest.mark.slow
def test_gps_without_a_datum_takes_the_first_fix(shared_data: Path, tmp_path: Path) -> None:
    bag = shared_data / "robot_localization" / "test1_husky_gps_imu_odom.bag"
    text = (EXAMPLES / "bag1_gps_ekf.yaml").read_text(encoding="utf-8")
    line = "      producer_options: {datum: [42.375812, -71.14739467, 7.3]}   # the first fix\n"
    assert line in text
    cfg = tmp_path / "no_datum.yaml"
    text = text.replace(line, "").replace(
        "extends: bag1_ekf.yaml", f"extends: {EXAMPLES / 'bag1_ekf.yaml'}"
    )
    cfg.write_text(text, encoding="utf-8")
    assert cli.main(["config", "check", str(cfg)]) == 0
    for name, path in (("given", EXAMPLES / "bag1_gps_ekf.yaml"), ("first", cfg)):
        assert cli.main(["replay", str(path), str(bag), "-o", str(tmp_path / name), "-q"]) == 0
    _, p_given, _ = read_tum(tmp_path / "given" / "husky.tum")
    _, p_first, _ = read_tum(tmp_path / "first" / "husky.tum")
    # the example's datum is the first fix written to 1e-8 degrees (about 1 mm)
    assert np.abs(p_first - p_given).max() < 0.01
