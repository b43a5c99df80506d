"""vind top's pieces: a filter's status by name, and the rendering of a snapshot."""

from __future__ import annotations

import math

import pytest
from rich.console import Console

from vind.apps.top import FilterRow, NodeRow, TopicRow, TopSnapshot, filter_status_name, render
from vind.msg import EstimateFlag

F = EstimateFlag


@pytest.mark.parametrize(
    ("flags", "health", "name"),
    [
        (F.INITIALISED, "OK", "OK"),
        (F.INITIALISED | F.PREDICTED, "OK", "OK"),
        (F.INITIALISED, "DEGRADED", "degraded"),
        (F.INITIALISED | F.SENSOR_MISSING, "DEGRADED", "sensor missing"),
        (F.INITIALISED | F.SENSOR_MISSING | F.UNOBSERVABLE, "OK", "unobservable"),
        (F.NONE, "OK", "initialising"),
        (F.INITIALISED | F.DIVERGED | F.SENSOR_MISSING, "OK", "diverged"),
    ],
)
def test_the_worst_condition_names_the_status(flags: int, health: str, name: str) -> None:
    assert filter_status_name(flags, health) == name


def test_a_snapshot_renders_names_not_numbers() -> None:
    snap = TopSnapshot(
        "tcp://127.0.0.1:5550",
        (NodeRow("ekf", "localhost", 42, "DEGRADED", 12.0, "imu: timed out", 3),),
        (TopicRow("imu", "vind.v1.Twist3D", ("imu",), 99.5, 0.8, 12.5, math.nan, 500, 2),),
        (
            FilterRow(
                "ekf",
                "ekf",
                filter_status_name(int(F.INITIALISED | F.SENSOR_MISSING)),
                "INITIALISED|SENSOR_MISSING",
                10**9,
                (1.0, -2.0),
                (0.1, 0.2),
                90.0,
                1.5,
                ("imu",),
                10,
                1,
                (("gps", 1.25, 0.98),),
            ),
        ),
        ("gps from gps: Pose2D: bad covariance",),
    )
    console = Console(width=160, record=True, color_system=None)
    console.print(render(snap))
    text = console.export_text()
    assert "sensor missing (imu)" in text
    assert "x=1.000±0.100" in text and "y=-2.000±0.200" in text
    assert "90.0±1.50" in text
    assert "gps 1.25/0.98" in text
    assert "imu: timed out" in text and "DEGRADED" in text
    assert "99.5" in text and "Twist3D" in text
    assert "problems: gps from gps: Pose2D: bad covariance" in text
