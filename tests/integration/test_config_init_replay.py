"""A configuration written by `vind config init` runs on a real recording as it stands.

The questionnaire is answered as a Jackal owner would (robot_localization's bag 2: IMU and wheel
odometry at 50 Hz on their recorded topics); the written file passes `config check`, `vind
replay` fuses every message of both sensors on the bag, and `config explain` says what an
odometry + IMU filter cannot know (its position: dead reckoning).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import vind.cli.main as cli
from vind.interop import read_tum

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_init_answers_replay_on_the_jackal_bag(
    shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "jackal.yaml"
    answers = "jackal\nimu,odom\n3d\nekf\n50\n/imu/data\n50\n/jackal_velocity_controller/odom\n50\n"
    done = subprocess.run(
        [sys.executable, "-m", "vind", "config", "init", "-o", str(config)],
        input=answers,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert cli.main(["config", "check", str(config)]) == 0
    out = tmp_path / "out"
    bag = shared_data / "robot_localization" / "test2_jackal_imu_odom.bag"
    assert cli.main(["replay", str(config), str(bag), "-o", str(out), "-q"]) == 0
    rows = {
        line.split()[0]: line.split()
        for line in (out / "summary.txt").read_text().splitlines()
        if line.startswith(("  imu/", "  odom "))
    }
    assert set(rows) == {"imu/gyro", "imu/accel", "odom"}
    for name, row in rows.items():
        received, used = int(row[1]), int(row[2])
        assert received > 3000 and used == received, (name, row)
    t, p, q = read_tum(out / "ekf.tum")
    assert len(t) == 3060 and np.all(np.isfinite(p))
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    capsys.readouterr()
    assert cli.main(["config", "explain", str(config), "--no-options"]) == 0
    text = capsys.readouterr().out
    assert "warning: filter ekf: cannot observe x, y, z, yaw" in text
