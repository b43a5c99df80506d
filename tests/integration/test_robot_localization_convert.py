"""robot_localization parameter files, converted, give the hand-written examples' results.

The fixtures under tests/fixtures/robot_localization/ are robot_localization parameter files
equivalent to examples/robot_localization/bag*_{ekf,ukf}.yaml (ROS 2 style for the EKFs, ROS 1
style for the UKFs). Converted with ``vind config from-robot-localization`` (the mounting of
bag 1's IMU and the sensor rates given on the command line, as a user gives what tf and the
drivers know) and replayed on robot_localization's own bags in the same command, they must give
the same trajectory as ``vind replay`` of the hand-written example, to the bit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import vind.cli.main as cli
from vind.interop import read_tum

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures" / "robot_localization"
EXAMPLES = ROOT / "examples" / "robot_localization"
BAG1 = "test1_husky_gps_imu_odom.bag"
BAG2 = "test2_jackal_imu_odom.bag"
HUSKY = ["--mount", "imu0=0,-0.3,0.52,-90,0,90", "--rate", "odom0=10", "--rate", "imu0=30"]
JACKAL = ["--rate", "odom0=50", "--rate", "imu0=50"]

CASES = [
    ("bag2_ekf_ros2.yaml", "bag2_ekf", BAG2, JACKAL),
    ("bag2_ukf_ros1.yaml", "bag2_ukf", BAG2, JACKAL),
    ("bag1_ekf_ros2.yaml", "bag1_ekf", BAG1, HUSKY),
    ("bag1_ukf_ros1.yaml", "bag1_ukf", BAG1, HUSKY),
]


@pytest.mark.slow
@pytest.mark.parametrize(("params", "example", "bag", "extra"), CASES)
def test_converted_parameters_replay_as_the_hand_written_example(
    shared_data: Path, tmp_path: Path, params: str, example: str, bag: str, extra: list[str]
) -> None:
    recording = shared_data / "robot_localization" / bag
    converted = tmp_path / "converted"
    code = cli.main(
        [
            "config",
            "from-robot-localization",
            str(FIXTURES / params),
            "-o",
            str(tmp_path / "converted.yaml"),
            *extra,
            "--replay",
            str(recording),
            "--replay-output",
            str(converted),
        ]
    )
    assert code == 0
    assert cli.main(["config", "check", str(tmp_path / "converted.yaml")]) == 0
    hand = tmp_path / "hand"
    assert (
        cli.main(
            ["replay", str(EXAMPLES / f"{example}.yaml"), str(recording), "-o", str(hand), "-q"]
        )
        == 0
    )
    (got,) = converted.glob("*.tum")
    (want,) = hand.glob("*.tum")
    t1, p1, q1 = read_tum(got)
    t2, p2, q2 = read_tum(want)
    assert len(t1) > 1000
    assert np.array_equal(t1, t2)
    assert np.array_equal(p1, p2)
    assert np.array_equal(q1, q2)
