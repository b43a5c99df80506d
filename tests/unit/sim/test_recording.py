"""Recordings: reproducibility, merged order, per-sensor generators, message validity."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vind.errors import ConfigError
from vind.msg import decode, encode, to_proto, validate_proto
from vind.sim import (
    ImuSamples,
    PoseSamples,
    Scenario,
    SimRecording,
    calibration_imu_two_pose,
    optitrack,
    pioneer_paper_scenario,
    simulate,
    xsens_mti30,
)


@pytest.fixture(scope="module")
def paper() -> SimRecording:
    return simulate(pioneer_paper_scenario(60.0), seed=1)


def _same(a: SimRecording, b: SimRecording) -> bool:
    return a.streams.keys() == b.streams.keys() and all(
        len(a.streams[k]) == len(b.streams[k])
        and all(x.equals(y) for x, y in zip(a.streams[k], b.streams[k], strict=True))
        for k in a.streams
    )


def test_same_seed_gives_identical_messages(paper: SimRecording) -> None:
    again = simulate(pioneer_paper_scenario(60.0), seed=1)
    assert _same(paper, again)
    np.testing.assert_array_equal(paper.truth.position_m, again.truth.position_m)
    other = simulate(pioneer_paper_scenario(60.0), seed=2)
    assert not _same(paper, other)


def test_merged_is_complete_and_ordered_by_stamp(paper: SimRecording) -> None:
    merged = list(paper.merged())
    assert len(merged) == paper.message_count
    stamps = np.array([m.stamp_ns for m in merged])
    assert (np.diff(stamps) >= 0).all()
    for name, msgs in paper.streams.items():
        # each stream keeps its own order inside the merge
        assert [m for m in merged if m.source_id == name] == msgs
        assert (np.diff([m.stamp_ns for m in msgs]) >= 0).all()


def test_adding_a_sensor_leaves_the_others_unchanged() -> None:
    base = Scenario(
        "s", 5.0, lambda d, s: calibration_imu_two_pose().trajectory(d, s), (xsens_mti30("imu"),)
    )
    more = replace(base, sensors=(optitrack("mocap"), xsens_mti30("imu")))
    a, b = simulate(base, 3), simulate(more, 3)
    assert all(x.equals(y) for x, y in zip(a.streams["imu"], b.streams["imu"], strict=True))


def test_samples_and_truth_are_exposed(paper: SimRecording) -> None:
    imu = paper.samples_of("xsens", ImuSamples)
    assert len(imu) == len(paper.streams["xsens"]) // 2
    with pytest.raises(TypeError, match="xsens: samples are ImuSamples, not PoseSamples"):
        paper.samples_of("xsens", PoseSamples)
    assert paper.sensors["arduimu"].delay_s == 0.010
    assert paper.sensors["arduimu"].time_offset_s == -0.010
    assert len(paper.truth) == 6001 and paper.truth.t_s[-1] == pytest.approx(60.0)


def test_every_message_survives_the_wire(paper: SimRecording) -> None:
    for name, msgs in paper.streams.items():
        for m in msgs[:: max(1, len(msgs) // 200)]:
            validate_proto(to_proto(m))
            back = decode(m.kind, encode(m))
            assert back.equals(m), name


def test_scenario_validation() -> None:
    with pytest.raises(ConfigError, match=r"duplicate sensor names \['a'\]"):
        Scenario("x", 1.0, calibration_imu_two_pose().trajectory, (optitrack("a"), optitrack("a")))
    with pytest.raises(ConfigError, match=r"'x'.duration_s: expected > 0 s"):
        Scenario("x", 0.0, calibration_imu_two_pose().trajectory, ())
