"""Shared sensor machinery: stamp grid, delay, jitter, dropouts, mounting, protocol."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from vind.errors import ConfigError
from vind.geometry import matrix_from_euler_zyx
from vind.msg import ClockBase
from vind.sim import (
    ImuSensor,
    Mounting,
    PoseSensor,
    SimulatedSensor,
    TwistSensor,
    UltrasoundBeacons,
    WheelOdometry,
    drone_path_3d,
    optitrack,
)


def test_grid_is_absolute_so_windows_concatenate() -> None:
    s = optitrack(rate_hz=120.0)
    whole = s.grid_ns(0.0, 2.0)
    parts = np.concatenate([s.grid_ns(0.0, 0.7), s.grid_ns(0.7, 1.3), s.grid_ns(1.3, 2.0)])
    np.testing.assert_array_equal(whole, parts)
    assert len(whole) == 240 and whole[0] == 0 and whole[1] == 8_333_333
    shifted = replace(s, phase_s=0.003).grid_ns(0.0, 1.0)
    assert shifted[0] == 3_000_000 and len(shifted) == 120


def test_jitter_perturbs_the_time_of_validity_only() -> None:
    s = replace(optitrack(rate_hz=100.0), jitter_s=0.002, delay_s=0.01)
    stamps = s.grid_ns(0.0, 50.0)
    t = s.validity_times_s(stamps, np.random.default_rng(0))
    dev = t - (stamps * 1e-9 - 0.01)
    assert dev.std() == pytest.approx(0.002, rel=0.05)
    assert abs(dev.mean()) < 2e-4


def test_dropout_intervals_produce_no_messages() -> None:
    traj = drone_path_3d(10.0, 0)
    rng = np.random.default_rng(0)
    s = replace(optitrack(rate_hz=100.0), dropouts=((2.0, 3.5), (7.25, 7.3)))
    msgs = s.generate(traj, 0.0, 10.0, rng)
    stamps = np.array([m.stamp_ns for m in msgs]) * 1e-9
    assert not ((stamps >= 2.0) & (stamps < 3.5)).any()
    assert not ((stamps >= 7.25) & (stamps < 7.3)).any()
    assert len(msgs) == 1000 - 150 - 5
    assert stamps.min() == 0.0 and 3.5 in np.round(stamps, 9)
    # the samples that remain are those of the run without dropouts
    full = optitrack(rate_hz=100.0).sample(traj, 0.0, 10.0, np.random.default_rng(0))
    kept = np.isin(full.stamps_ns, [m.stamp_ns for m in msgs])
    np.testing.assert_array_equal(np.array([m.values[:3] for m in msgs]), full.position_m[kept])


def test_random_dropouts_rate() -> None:
    s = replace(optitrack(rate_hz=100.0), dropout_probability=0.2)
    n = len(s.sample(drone_path_3d(60.0, 0), 0.0, 60.0, np.random.default_rng(1)))
    assert n == pytest.approx(6000 * 0.8, abs=4 * np.sqrt(6000 * 0.16))


def test_mounting_conventions_and_validation() -> None:
    m = Mounting.from_euler_zyx_deg((0.1, 0.2, 0.3), 90.0, 0.0, 0.0)
    np.testing.assert_allclose(m.R, matrix_from_euler_zyx(np.pi / 2, 0.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(m.matrix[:3, 3], [0.1, 0.2, 0.3])
    p_sensor = np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(m.matrix @ np.append(p_sensor, 1.0), [0.1, 1.2, 0.3, 1.0])
    assert Mounting().is_identity and not m.is_identity
    assert Mounting(rotation_wxyz=(-1.0, 0.0, 0.0, 0.0)).rotation_wxyz == (1.0, 0.0, 0.0, 0.0)
    with pytest.raises(ConfigError, match="expected a unit quaternion, got"):
        Mounting(rotation_wxyz=(2.0, 0.0, 0.0, 0.0))
    with pytest.raises(ConfigError, match=r"translation_m: expected 3 finite numbers"):
        Mounting(translation_m=(0.0, np.nan, 0.0))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rate_hz": -100.0}, r"imu0\.rate_hz: expected a positive number, got -100"),
        ({"rate_hz": 100.0, "dropout_probability": 1.0}, r"imu0\.dropout_probability"),
        ({"rate_hz": 100.0, "dropouts": ((2.0, 1.0),)}, r"imu0\.dropouts\[0\]: expected"),
        ({"rate_hz": 100.0, "jitter_s": -1.0}, r"imu0\.jitter_s: expected ≥ 0 s"),
        ({"rate_hz": 100.0, "delay_s": np.inf}, r"imu0\.delay_s: expected a finite number"),
    ],
)
def test_timing_validation_names_the_field(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        ImuSensor(name="imu0", **kwargs)  # type: ignore[arg-type]


def test_every_sensor_satisfies_the_protocol_and_reports_its_truth() -> None:
    sensors: list[SimulatedSensor[Any]] = [
        ImuSensor(name="a", rate_hz=100.0, delay_s=0.02),
        PoseSensor(name="b", rate_hz=100.0),
        TwistSensor(name="c", rate_hz=100.0),
        WheelOdometry(name="d", rate_hz=100.0),
        UltrasoundBeacons(name="e", rate_hz=10.0),
    ]
    for s in sensors:
        assert isinstance(s, SimulatedSensor)
        t = s.truth()
        assert t.name == s.name and t.kinds == s.kinds and t.rate_hz == s.rate_hz
    assert sensors[0].truth().time_offset_s == -0.02
    msgs = sensors[0].generate(drone_path_3d(2.0, 0), 0.0, 1.0, np.random.default_rng(0))
    assert msgs[0].clock == ClockBase.SIM


def test_empty_window_gives_no_messages() -> None:
    traj = drone_path_3d(5.0, 0)
    sensors: list[SimulatedSensor[Any]] = [
        ImuSensor(name="a", rate_hz=100.0),
        PoseSensor(name="b", rate_hz=100.0, planar=True),
        TwistSensor(name="c", rate_hz=100.0),
        WheelOdometry(name="d", rate_hz=100.0),
        UltrasoundBeacons(name="e", rate_hz=10.0),
    ]
    for s in sensors:
        assert s.generate(traj, 2.0, 2.0, np.random.default_rng(0)) == []
