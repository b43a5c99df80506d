"""A small valid configuration and helpers to break it in one place."""

from __future__ import annotations

from pathlib import Path

import pytest

from vind.config import load_config, load_config_text
from vind.errors import ConfigError

#: Where a case expects its problem: put before the token the problem must point at.
MARK = "@@"

#: A minimal valid configuration: an IMU driving a planar EKF, wheel odometry as measurement.
BASE = """\
version: 1
topology:
  sensors:
    imu0:
      message: imu
      consumers: {ekf: input}
    odom:
      message: Twist2D
      consumers: {ekf: measurement}
  filters:
    ekf: {}
parameters:
  sensors:
    imu0:
      rate_hz: 100
      driver: {kind: sim_imu}
      mask: [yaw_rate, ax, ay]
      noise: {std: [0.01, 0.1, 0.1]}
    odom:
      rate_hz: 50
      driver: {kind: sim_odometry}
      noise: {std: [0.05, 0.05, 0.02]}
  filters:
    ekf:
      motion_model: planar_imu
      process_noise: {diagonal: [1, 1, 1, 1, 1, 1, 1, 1]}
"""


def edit(text: str, *changes: tuple[str, str]) -> str:
    """``text`` with each ``old`` replaced by ``new`` (each ``old`` must occur exactly once)."""
    for old, new in changes:
        assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times"
        text = text.replace(old, new)
    return text


def locate(text: str) -> tuple[str, int, int]:
    """``text`` without its marker, and the 1-based line and column of the marker."""
    index = text.index(MARK)
    assert text.count(MARK) == 1, "one marker per text"
    line = text.count("\n", 0, index) + 1
    column = index - (text.rfind("\n", 0, index) + 1) + 1
    return text.replace(MARK, ""), line, column


def problems_of_text(text: str, name: str = "robot.yaml") -> list[str]:
    """Every problem line of ``text`` (fails the test if it loads)."""
    with pytest.raises(ConfigError) as info:
        load_config_text(text, name)
    return info.value.problems


def problems_of_file(path: Path) -> list[str]:
    """Every problem line of the file at ``path`` (fails the test if it loads)."""
    with pytest.raises(ConfigError) as info:
        load_config(path)
    return info.value.problems
