"""Range-beacon data sets: CMU Plaza .mat files and TU Chemnitz Labyrinth text folders."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from vind.errors import InteropError
from vind.interop import RangeBatch, Recording, open_recording
from vind.interop.ranges import accepts_labyrinth, accepts_plaza
from vind.msg import MessageKind

# --- synthetic CMU Plaza ------------------------------------------------------------------------


def _plaza(tmp_path: Path, name: str = "Plaza9_.mat") -> Path:
    gt = np.array([[10.0, 0.0, 0.0, 0.5], [10.2, 0.2, 0.0, 0.5], [10.4, 0.4, 0.1, 7.0]])
    dr = np.array([[10.2, 0.20, 0.02], [10.4, 0.30, -0.04], [10.5, 0.05, 0.0]])
    tl = np.array([[0.0, 5.0, 0.0], [3.0, 0.0, 5.0], [7.0, -5.0, -5.0]])
    td = np.array(
        [
            [10.30, 2.0, 3.0, 5.5],  # robot (2) -> beacon 3
            [10.10, 2.0, 0.0, 4.5],  # out of order: sorted on reading
            [10.35, 7.0, 2.0, 7.0],  # beacon 7 -> robot: the beacon is the sender
            [10.40, 0.0, 3.0, 7.1],  # beacon to beacon: dropped
        ]
    )
    path = tmp_path / name
    scipy.io.savemat(str(path), {"GT": gt, "DR": dr, "TL": tl, "TD": td})
    return path


def test_plaza_odometry_becomes_a_body_twist_at_mid_interval(tmp_path: Path) -> None:
    rec = open_recording(_plaza(tmp_path))
    tw = rec.stream("Plaza9#twist")
    assert tw.kind is MessageKind.TWIST2D
    # intervals 0.2 (the first taken as long as the second), 0.2, 0.1 s
    assert tw.stamps_ns.tolist() == [10_100_000_000, 10_300_000_000, 10_450_000_000]
    np.testing.assert_allclose(
        tw.values, [[1.0, 0.0, 0.1], [1.5, 0.0, -0.2], [0.5, 0.0, 0.0]], rtol=1e-9, atol=1e-12
    )
    assert np.all(tw.covariance == 0.0)  # the configured noise applies
    assert tw.mask.tolist() == [0b111] * 3


def test_plaza_ranges_name_their_beacon(tmp_path: Path) -> None:
    rec = open_recording(_plaza(tmp_path))
    r = rec.ranges["Plaza9"]
    assert isinstance(r, RangeBatch)
    assert r.stamps_ns.tolist() == [10_100_000_000, 10_300_000_000, 10_350_000_000]
    assert r.beacon_id.tolist() == [0, 3, 7]
    assert r.range_m.tolist() == [4.5, 5.5, 7.0]
    assert np.all(np.isnan(r.variance_m2))
    assert dict(r.beacons) == {0: (5.0, 0.0), 3: (0.0, 5.0), 7: (-5.0, -5.0)}
    assert r.frame_id == "radio2"


def test_plaza_truth_is_a_pose2d_with_wrapped_heading(tmp_path: Path) -> None:
    rec = open_recording(_plaza(tmp_path))
    truth = rec.stream("Plaza9#truth")
    assert truth.kind is MessageKind.POSE2D
    assert truth.values[1].tolist() == [0.2, 0.0, 0.5]
    assert truth.values[2, 2] == pytest.approx(7.0 - 2 * math.pi)
    names = [row[0] for row in rec.summary()]
    assert names == ["Plaza9#truth", "Plaza9#twist", "Plaza9"]
    assert rec.summary()[-1][1] == "Range"
    assert rec.start_ns == 10_000_000_000 and rec.end_ns == 10_450_000_000


def test_plaza_accepts_only_mat_files_with_its_arrays(tmp_path: Path) -> None:
    other = tmp_path / "other.mat"
    scipy.io.savemat(str(other), {"A": np.eye(2)})
    assert not accepts_plaza(other)
    with pytest.raises(InteropError, match="not a recording Vind can read"):
        open_recording(other)
    fake = tmp_path / "fake.mat"
    fake.write_text("not a MATLAB file")
    assert not accepts_plaza(fake)
    assert accepts_plaza(_plaza(tmp_path))


def test_plaza_rejects_malformed_arrays(tmp_path: Path) -> None:
    path = tmp_path / "bad_.mat"
    scipy.io.savemat(
        str(path), {"DR": np.zeros((3, 2)), "TD": np.zeros((1, 4)), "TL": np.zeros((1, 3))}
    )
    with pytest.raises(InteropError, match=r"DR: expected an N×3 array, got shape \(3, 2\)"):
        open_recording(path)


# --- synthetic Labyrinth ------------------------------------------------------------------------

_INPUT = """\
range2 0.1 3.0 0.01 -0.02 -0.01 105 0
odom2diff 0.1 0.0 0.0 0 0.08 0.0001 0.0004 0.0009
range2 0.2 1.5 0.04 -0.02 2.365 107 0
odom2diff 0.2 0.3 0.5 0.01 0.08 0.0001 0.0004 0.0009
range2 0.3 2.9 0.01 -0.02 -0.01 105 0
"""
_GT = """\
point2 0.1 1.0 2.0 0 0 0 0
point2 0.2 1.05 2.0 0 0 0 0
"""


def _labyrinth(tmp_path: Path) -> Path:
    folder = tmp_path / "lab"
    folder.mkdir()
    (folder / "Test_Input.txt").write_text(_INPUT)
    (folder / "Test_GT.txt").write_text(_GT)
    return folder


def test_labyrinth_odometry_differential_drive(tmp_path: Path) -> None:
    rec = open_recording(_labyrinth(tmp_path))
    tw = rec.stream("Test#twist")
    assert tw.stamps_ns.tolist() == [100_000_000, 200_000_000]
    track = 2 * 0.08  # the wheel-distance column is half the track
    np.testing.assert_allclose(tw.values[1], [0.4, 0.01, (0.5 - 0.3) / track])
    J = np.array([[0.5, 0.5, 0.0], [0.0, 0.0, 1.0], [-1 / track, 1 / track, 0.0]])
    C = J @ np.diag([0.0001, 0.0004, 0.0009]) @ J.T
    np.testing.assert_allclose(tw.covariance[1], C, rtol=1e-12)
    assert tw.covariance[1, 0, 2] == pytest.approx((0.0004 - 0.0001) / (2 * track))


def test_labyrinth_ranges_and_modules(tmp_path: Path) -> None:
    rec = open_recording(_labyrinth(tmp_path))
    r = rec.ranges["Test"]
    assert r.beacon_id.tolist() == [105, 107, 105]
    assert r.range_m.tolist() == [3.0, 1.5, 2.9]
    assert r.variance_m2.tolist() == [0.01, 0.04, 0.01]
    assert dict(r.beacons) == {105: (-0.02, -0.01), 107: (-0.02, 2.365)}
    truth = rec.stream("Test#truth")
    assert truth.values[:, :2].tolist() == [[1.0, 2.0], [1.05, 2.0]]
    assert truth.mask.tolist() == [0b011, 0b011]  # no heading in the ground truth


def test_labyrinth_accepts_the_folder_or_the_input_file(tmp_path: Path) -> None:
    folder = _labyrinth(tmp_path)
    assert accepts_labyrinth(folder)
    assert accepts_labyrinth(folder / "Test_Input.txt")
    assert not accepts_labyrinth(folder / "Test_GT.txt")
    assert not accepts_labyrinth(tmp_path)  # no *_Input.txt directly inside
    rec = open_recording(folder / "Test_Input.txt")
    assert sorted(rec.streams) == ["Test#truth", "Test#twist"]


def test_labyrinth_names_the_line_of_a_problem(tmp_path: Path) -> None:
    folder = tmp_path / "bad"
    folder.mkdir()
    (folder / "X_Input.txt").write_text("range2 0.1 3.0 0.01 0 0 105 0\nodom2diff 0.2 0.1 x\n")
    with pytest.raises(InteropError, match=r"X_Input.txt:2: odom2diff: expected numbers"):
        open_recording(folder)
    (folder / "X_Input.txt").write_text("range2 0.1 3.0 0.01 0 0 105 0\nodom2diff 0.2 0.1 0.1\n")
    with pytest.raises(InteropError, match=r"X_Input.txt:2: odom2diff: expected at least 8"):
        open_recording(folder)
    (folder / "X_Input.txt").write_text("range2 0.1 3.0 0.01 0 0 105 0\npose 1 2\n")
    with pytest.raises(InteropError, match=r"X_Input.txt:2: expected a line starting with"):
        open_recording(folder)
    (folder / "X_Input.txt").write_text("odom2diff 0.2 0.1 0.1 0 0 0.1 0.1 0.1\n")
    with pytest.raises(InteropError, match=r"X_Input.txt:1: odom2diff: expected a wheel distance"):
        open_recording(folder)


# --- RangeBatch ---------------------------------------------------------------------------------


def test_range_batch_sorts_and_validates() -> None:
    b = RangeBatch.build(
        np.array([30, 10, 20]), np.array([3.0, 1.0, 2.0]), np.nan, np.array([1, 2, 1]),
        {1: (0.0, 0.0), 2: [1.0, 2.0, 3.0]},
    )  # fmt: skip
    assert b.stamps_ns.tolist() == [10, 20, 30]
    assert b.range_m.tolist() == [1.0, 2.0, 3.0]
    assert b.beacon_id.tolist() == [2, 1, 1]
    assert dict(b.beacons) == {1: (0.0, 0.0), 2: (1.0, 2.0, 3.0)}
    assert len(b.slice(1, 3)) == 2
    ok = (np.array([1, 2]), np.array([1.0, 2.0]), 0.1, np.array([1, 1]), {1: (0.0, 0.0)})
    with pytest.raises(InteropError, match=r"range_m\[1\]: expected a finite range ≥ 0 m"):
        RangeBatch.build(ok[0], np.array([1.0, -2.0]), *ok[2:])
    with pytest.raises(InteropError, match=r"variance_m2\[0\]: expected a variance ≥ 0 m²"):
        RangeBatch.build(ok[0], ok[1], -1.0, *ok[3:])
    with pytest.raises(InteropError, match=r"beacon_id: expected 2 values, got 3"):
        RangeBatch.build(*ok[:3], np.array([1, 1, 1]), ok[4])
    with pytest.raises(InteropError, match=r"beacon 1: expected a finite position"):
        RangeBatch.build(*ok[:4], {1: (0.0,)})
    with pytest.raises(InteropError, match=r"stamps_ns: expected a 1-D array of integer"):
        RangeBatch.build(np.array([1.0, 2.0]), *ok[1:])


def test_recording_keeps_its_positional_fields() -> None:
    rec = Recording("x", {}, {}, {})
    assert rec.ranges == {} and rec.start_ns == 0


# --- the real files -----------------------------------------------------------------------------


def test_real_plaza_files(shared_data: Path) -> None:
    folder = shared_data / "range_beacons" / "plaza_cmu"
    for name, n_twist, n_range, ids in (
        ("Plaza1", 9657, 3529, {0, 1, 5, 6}),
        ("Plaza2", 4090, 1816, {0, 1, 5, 6}),
    ):
        rec = open_recording(folder / f"{name}_.mat")
        assert len(rec.stream(f"{name}#twist")) == n_twist
        r = rec.ranges[name]
        assert len(r) == n_range and set(r.beacons) == ids == set(r.beacon_id.tolist())
        truth = rec.stream(f"{name}#truth")
        tw = rec.stream(f"{name}#twist")
        # the odometry's distance matches the ground truth's path length (within 0.2 %)
        dt = np.diff(tw.stamps_ns, prepend=2 * tw.stamps_ns[0] - tw.stamps_ns[1]) * 1e-9
        path = np.sum(np.hypot(*np.diff(truth.values[:, :2], axis=0).T))
        assert np.sum(tw.values[:, 0] * dt) == pytest.approx(path, rel=2e-3)
        # the ranges are long: r ≈ 1.07 d
        t = truth.stamps_ns
        x = np.interp(r.stamps_ns, t, truth.values[:, 0])
        y = np.interp(r.stamps_ns, t, truth.values[:, 1])
        b = np.array([r.beacons[int(i)] for i in r.beacon_id])
        d = np.hypot(x - b[:, 0], y - b[:, 1])
        assert np.median(r.range_m / d) == pytest.approx(1.07, abs=0.02)


def test_real_labyrinth_odometry_dead_reckons_onto_the_truth(shared_data: Path) -> None:
    rec = open_recording(shared_data / "range_beacons" / "labyrinth_tuc")
    tw, truth = rec.stream("Indoor_UWB#twist"), rec.stream("Indoor_UWB#truth")
    assert len(tw) == len(truth) == len(rec.ranges["Indoor_UWB"]) == 233
    assert set(rec.ranges["Indoor_UWB"].beacons) == {105, 107, 108, 109}
    # the yaw-rate convention (sign and track) is what keeps dead reckoning on the truth: from
    # the best start heading (the truth has none) it stays within 0.15 m, the readme's
    # (v_r - v_l) / wheel_distance ends metres away from any start heading
    t = tw.stamps_ns * 1e-9
    dt = np.diff(t)
    v, w = tw.values[1:, 0], tw.values[1:, 2]

    def worst(yaw0: float, factor: float) -> float:
        yaw = yaw0 + np.concatenate([[0.0], np.cumsum(factor * w * dt)])
        mid = 0.5 * (yaw[1:] + yaw[:-1])
        x = truth.values[0, 0] + np.concatenate([[0.0], np.cumsum(v * np.cos(mid) * dt)])
        y = truth.values[0, 1] + np.concatenate([[0.0], np.cumsum(v * np.sin(mid) * dt)])
        return float(np.max(np.hypot(x - truth.values[:, 0], y - truth.values[:, 1])))

    headings = np.linspace(-math.pi, math.pi, 361)
    assert min(worst(h, 1.0) for h in headings) < 0.15
    assert min(worst(h, -2.0) for h in headings) > 1.0
