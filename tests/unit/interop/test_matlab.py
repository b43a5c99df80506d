"""Vind's .mat layout through scipy.io: round trips, lenient reading, clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.io

from vind.errors import InteropError
from vind.interop import Recording, open_recording
from vind.interop.matlab import FORMAT, accepts_mat, field_name, read_mat, write_mat
from vind.msg import MessageBatch, MessageKind

T0 = 1_413_394_881_394_290_944  # an epoch stamp a double cannot hold exactly


def _twist(n: int = 6) -> MessageBatch:
    rng = np.random.default_rng(3)
    cov = np.stack([np.diag(rng.uniform(0.01, 0.1, 6)) for _ in range(n)])
    return MessageBatch.build(
        MessageKind.TWIST3D,
        T0 + np.arange(n, dtype=np.int64) * 5_000_001,
        rng.normal(size=(n, 6)),
        cov,
        np.array([0b111111, 0b000111] * (n // 2)),
        frame_id="imu",
        source_id="imu0",
    )


def test_field_names_are_valid_and_unique() -> None:
    taken: set[str] = set()
    assert field_name("imu0#gyro", taken) == "imu0_gyro"
    assert field_name("/imu/data#gyro", taken) == "imu_data_gyro"
    assert field_name("imu0/gyro", taken) == "imu0_gyro_2"
    assert field_name("0abc", taken) == "s_0abc"
    assert len(field_name("x" * 100, taken)) <= 63


def test_streams_round_trip_to_the_bit(tmp_path: Path) -> None:
    rec = Recording("t")
    rec.streams["imu0#gyro"] = _twist()
    rec.streams["/odom#pose"] = MessageBatch.build(
        MessageKind.POSE2D, [T0, T0 + 1], [[1.0, 2.0, 0.3], [1.5, 2.5, -3.1]], np.eye(3)
    )
    path = write_mat(tmp_path / "r.mat", rec)
    assert accepts_mat(path)
    back = open_recording(path)
    assert back.streams.keys() == rec.streams.keys()
    for key, a in rec.streams.items():
        b = back.streams[key]
        assert b.kind is a.kind and b.frame_id == a.frame_id and b.source_id == a.source_id
        for x, y in ((a.stamps_ns, b.stamps_ns), (a.values, b.values), (a.mask, b.mask)):
            assert np.array_equal(x, y)
        assert np.array_equal(a.covariance, b.covariance)
    raw = scipy.io.loadmat(path)
    s = raw["sensors"][0, 0]["imu0_gyro"][0, 0]
    assert s["stamps_ns"].dtype == np.int64 and s["stamps_ns"].shape == (6, 1)
    assert s["covariance"].shape == (6, 6, 6) and s["values"].shape == (6, 6)
    assert [str(c[0]) for c in s["value_names"][0]] == [
        "vx",
        "vy",
        "vz",
        "roll_rate",
        "pitch_rate",
        "yaw_rate",
    ]


def _user_file(path: Path, **stream: object) -> Path:
    scipy.io.savemat(path, {"vind_format": FORMAT, "sensors": {"s": stream}})
    return path


def test_a_users_file_with_seconds_one_covariance_and_no_mask(tmp_path: Path) -> None:
    p = _user_file(
        tmp_path / "u.mat",
        name="wheel",
        kind="twist2d",
        t_s=np.array([[0.0], [0.1], [0.2]]),
        values=np.ones((3, 3)),
        covariance=np.diag([1.0, 2.0, 3.0]),
    )
    b = read_mat(p).streams["wheel"]
    assert b.kind is MessageKind.TWIST2D
    np.testing.assert_array_equal(b.stamps_ns, [0, 100_000_000, 200_000_000])
    np.testing.assert_array_equal(b.covariance[2].diagonal(), [1.0, 2.0, 3.0])
    assert np.all(b.mask == 0b111)


_TWO = {"kind": "Twist2D", "t_s": [0.0, 1.0]}
_MALFORMED = [
    ({"kind": "Twist2D", "values": np.ones((2, 3))}, r"s\.stamps_ns: missing, and no t_s"),
    ({"kind": "Speed", "t_s": [0.0], "values": [[1.0]]}, r"s\.kind: unknown message kind 'Speed'"),
    ({"t_s": [0.0], "values": [[1.0]]}, r"sensors\.s\.kind: missing"),
    ({**_TWO, "values": np.ones((2, 2))}, r"values: expected 2×3 \(vx, vy, yaw_rate\)"),
    (
        {**_TWO, "values": np.ones((2, 3)), "covariance": np.ones((2, 2))},
        r"covariance: expected 2×3×3 or 3×3",
    ),
    ({**_TWO, "values": "ab"}, r"values: expected numbers"),
    ({"kind": "Pose3D", "t_s": [0.0], "values": [[0.0] * 7]}, r"sensors\.s: Pose3D"),
]


@pytest.mark.parametrize(("stream", "match"), _MALFORMED)
def test_a_malformed_stream_names_the_file_the_stream_and_the_field(
    tmp_path: Path, stream: dict[str, object], match: str
) -> None:
    p = _user_file(tmp_path / "bad.mat", **stream)
    with pytest.raises(InteropError, match=match):
        read_mat(p)


def test_not_vind_layout_files(tmp_path: Path) -> None:
    plain = tmp_path / "plain.mat"
    scipy.io.savemat(
        plain, {"DR": np.zeros((2, 3)), "TD": np.zeros((2, 4)), "TL": np.zeros((1, 3))}
    )
    assert not accepts_mat(plain)
    with pytest.raises(InteropError, match="vind_format: expected 'vind-mat-1', got 'nothing'"):
        read_mat(plain)
    text = tmp_path / "t.mat"
    text.write_text("not a mat file")
    assert not accepts_mat(text)
    with pytest.raises(InteropError, match="cannot read as a MAT file"):
        read_mat(text)
    with pytest.raises(InteropError, match="nothing to export"):
        write_mat(tmp_path / "e.mat", Recording("empty"))


def test_above_the_limit_the_file_is_v73_and_reads_back_the_same(tmp_path: Path) -> None:
    pytest.importorskip("hdf5storage", reason="hdf5storage (the matlab extra) is not installed")
    mat73 = pytest.importorskip("mat73", reason="mat73 (a dev dependency) is not installed")
    rec = Recording("t")
    rec.streams["imu0#gyro"] = _twist()
    path = write_mat(tmp_path / "big.mat", rec, v73_above_bytes=0)
    assert path.read_bytes()[:10] == b"MATLAB 7.3" and accepts_mat(path)
    # an independent v7.3 reader sees MATLAB's shapes and classes
    other = mat73.loadmat(str(path))
    s = other["sensors"]["imu0_gyro"]
    assert other["vind_format"] == FORMAT and s["name"] == "imu0#gyro"
    assert s["covariance"].shape == (6, 6, 6) and s["values"].shape == (6, 6)
    assert s["stamps_ns"].dtype == np.int64 and s["value_names"][3] == "roll_rate"
    a, b = rec.streams["imu0#gyro"], read_mat(path).streams["imu0#gyro"]
    for x, y in ((a.stamps_ns, b.stamps_ns), (a.values, b.values), (a.mask, b.mask)):
        assert np.array_equal(x, y)
    assert np.array_equal(a.covariance, b.covariance) and b.frame_id == "imu"
