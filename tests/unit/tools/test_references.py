"""References in the data sets' formats, and the reference sensor's extrinsic and clock."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from vind.errors import ConfigError, InteropError
from vind.geometry import matrix_from_quat, quat_from_euler_zyx, quat_multiply
from vind.tools import PoseTrajectory, evaluate
from vind.tools.references import (
    ReferenceFrame,
    body_positions,
    parse_datum,
    projected,
    read_reference,
    read_reference_frame,
    sensor_trajectory,
)

ROOT = Path(__file__).resolve().parents[3]


def _body(n: int = 400, seed: int = 1) -> PoseTrajectory:
    """A body turning and climbing at 100 Hz."""
    t = np.arange(n) * 10_000_000
    s = t / 1e9
    pos = np.column_stack([np.cos(s), np.sin(2 * s), 0.1 * s])
    q = np.stack([quat_from_euler_zyx(0.8 * k, 0.3 * math.sin(k), 0.2 * math.cos(k)) for k in s])
    return PoseTrajectory(t, pos, q, "body")


def test_parse_extrinsic_and_datum() -> None:
    f = ReferenceFrame.parse("0.1,0,-0.2,0,0,0,2")
    assert f.translation_m == (0.1, 0.0, -0.2) and f.q_wxyz == (0.0, 0.0, 0.0, 1.0)
    assert ReferenceFrame.parse("1 2 3").q_wxyz == (1.0, 0.0, 0.0, 0.0)
    with pytest.raises(ConfigError, match="expected 3 .* or 7 .* finite numbers, got 4"):
        ReferenceFrame.parse("1,2,3,4")
    with pytest.raises(ConfigError, match="the quaternion is zero"):
        ReferenceFrame.parse("1,2,3,0,0,0,0")
    with pytest.raises(ConfigError, match=r"FILE\[:SENSOR\]"):
        ReferenceFrame.parse("result.yaml:vicon0")
    assert parse_datum("42.1,-71.2") == (42.1, -71.2, 0.0)
    with pytest.raises(ConfigError, match="LAT,LON"):
        parse_datum("north")
    with pytest.raises(ConfigError, match=r"datum '100,200': expected a latitude in \[-90, 90\]"):
        parse_datum("100,200")


def test_the_calibration_result_gives_the_extrinsic_and_the_clock() -> None:
    f = read_reference_frame(ROOT / "examples/euroc/result.yaml", "vicon0")
    assert f.translation_m == pytest.approx((0.0789079995, -0.0224151286, -0.117067546))
    assert f.q_wxyz[1] == pytest.approx(0.806586647, abs=1e-6)
    assert f.time_offset_s == pytest.approx(0.199892098)
    # the only moved sensor is found without its name; extends is followed
    assert read_reference_frame(ROOT / "examples/euroc/imu_vicon_ekf.yaml") == f.__class__(
        f.translation_m,
        f.q_wxyz,
        f.time_offset_s,
        f"{ROOT / 'examples/euroc/imu_vicon_ekf.yaml'}:vicon0",
    )


def test_bad_extrinsic_files_say_where(tmp_path: Path) -> None:
    p = tmp_path / "c.yaml"
    p.write_text("parameters:\n  sensors:\n    a:\n      extrinsic: {translation: [1, 2]}\n")
    with pytest.raises(ConfigError, match=r"parameters.sensors.a.extrinsic \(.*c.yaml:4:\d+\)"):
        read_reference_frame(p, "a")
    with pytest.raises(ConfigError, match="no parameters.sensors.b; sensors: a"):
        read_reference_frame(p, "b")
    p.write_text("parameters:\n  sensors:\n    a: {time_offset_s: soon}\n")
    with pytest.raises(ConfigError, match=r"time_offset_s \(.*c.yaml:3:\d+\): expected a number"):
        read_reference_frame(p, "a")
    p.write_text("topology: {}\n")
    with pytest.raises(ConfigError, match="found no parameters.sensors"):
        read_reference_frame(p)


def test_mapping_onto_the_sensor_and_back() -> None:
    body = _body()
    frame = ReferenceFrame((0.08, -0.02, -0.12), (0.0, 0.8, 0.0, 0.6))
    sensor = sensor_trajectory(body, frame)
    assert body.q_wxyz is not None and sensor.q_wxyz is not None
    R = matrix_from_quat(body.q_wxyz)
    np.testing.assert_allclose(
        sensor.position_m, body.position_m + R @ np.array([0.08, -0.02, -0.12])
    )
    np.testing.assert_allclose(
        np.abs(np.sum(sensor.q_wxyz * quat_multiply(body.q_wxyz, np.array(frame.q_wxyz)), axis=1)),
        1.0,
    )
    np.testing.assert_allclose(
        body_positions(sensor, frame, sensor.q_wxyz), body.position_m, atol=1e-12
    )
    with pytest.raises(InteropError, match="no orientation"):
        sensor_trajectory(PoseTrajectory(body.stamps_ns, body.position_m), frame)


def test_evaluate_with_the_frame_recovers_a_shifted_lever_armed_reference() -> None:
    body = _body()
    frame = ReferenceFrame((0.08, -0.02, -0.12), (0.0, 0.8, 0.0, 0.6), time_offset_s=0.2)
    sensor = sensor_trajectory(body, frame)
    # the sensor's clock runs 0.2 s behind: its stamps + 0.2 s are the body's clock
    ref = PoseTrajectory(sensor.stamps_ns - 200_000_000, sensor.position_m, sensor.q_wxyz, "ref")
    good = evaluate(body, ref, align="none", reference_frame=frame)
    assert good.ate.translation.rmse < 1e-9 and good.ate.rotation is not None
    assert good.ate.rotation.rmse < 1e-6 and good.reference_frame is frame
    assert good.as_dict()["reference_frame"]["time_offset_s"] == 0.2  # type: ignore[index]
    plain = evaluate(body, ref, align="none")
    assert plain.ate.translation.rmse > 0.1 and plain.ate.rotation.rmse > 1.0  # type: ignore[union-attr]


def test_evaluate_in_the_plane_maps_onto_the_sensor_first_and_keeps_the_frame() -> None:
    """``horizontal`` flattens the estimate after it is mapped onto the sensor (whose lever
    arm has a vertical part), and the evaluation keeps the real frame (its report and the
    position NEES's body positions need the lever arm)."""
    body = _body()
    frame = ReferenceFrame((0.08, -0.02, -0.12), (0.0, 0.8, 0.0, 0.6), time_offset_s=0.2)
    sensor = sensor_trajectory(body, frame)
    ref = PoseTrajectory(sensor.stamps_ns - 200_000_000, sensor.position_m, sensor.q_wxyz, "ref")
    flat_ref = projected(ref, horizontal=True)
    ev = evaluate(body, flat_ref, align="none", reference_frame=frame, horizontal=True)
    assert ev.reference_frame is frame and ev.ate.translation.rmse < 1e-9
    assert np.all(ev.aligned.position_m[:, 2] == 0.0)
    # flattening before the mapping would leave the lever arm's height in the estimate
    early_flat = projected(body, horizontal=True)
    early = evaluate(early_flat, flat_ref, align="none", reference_frame=frame)
    assert early.ate.translation.rmse > 1e-3


def test_projected_drops_height_or_orientation() -> None:
    body = _body()
    flat = projected(body, horizontal=True)
    assert np.all(flat.position_m[:, 2] == 0) and flat.q_wxyz is not None
    assert projected(body, orientation=False).q_wxyz is None
    assert projected(body) is body


def test_labyrinth_ground_truth_text(tmp_path: Path) -> None:
    p = tmp_path / "X_GT.txt"
    p.write_text("point2 0.5 1.0 2.0 0 0 0 0\npoint2 1.0 1.5 2.5 0 0 0 0\n")
    t = read_reference(p)
    np.testing.assert_array_equal(t.stamps_ns, [500_000_000, 1_000_000_000])
    np.testing.assert_array_equal(t.position_m[1], [1.5, 2.5, 0.0])
    assert t.q_wxyz is None and t.name == "X_GT"
    p.write_text("point2 0.5 1.0 2.0\npoint2 oops 1 2\n")
    with pytest.raises(InteropError, match=r"X_GT.txt:2: could not convert"):
        read_reference(p)
    p.write_text("point2 0.5 1.0 2.0\nrange2 1 2\n")
    with pytest.raises(InteropError, match=r"X_GT.txt:2: expected 'point2 t x y"):
        read_reference(p)
    with pytest.raises(InteropError, match="no such file"):
        read_reference(tmp_path / "nope.txt")
