"""vind.interop.broad: BROAD trial files (.mat written here; .hdf5 with h5py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.io

from vind.errors import InteropError
from vind.interop import open_recording
from vind.interop.broad import accepts_broad, read_broad
from vind.msg import MessageKind


def _trial(n: int = 50) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    quat[3] = np.nan  # an optical dropout
    return {
        "imu_gyr": rng.normal(size=(n, 3)),
        "imu_acc": rng.normal(size=(n, 3)) + np.array([0, 0, 9.81]),
        "imu_mag": rng.normal(size=(n, 3)),
        "opt_quat": quat,
        "opt_pos": np.zeros((n, 3)),
        "movement": np.ones((n, 1)),
        "sampling_rate": np.array([[285.714]]),
    }


def test_mat_trial(tmp_path: Path) -> None:
    path = tmp_path / "01_trial.mat"
    data = _trial()
    scipy.io.savemat(path, data)
    assert accepts_broad(path)
    rec = open_recording(path)
    assert sorted(rec.streams) == ["imu#accel", "imu#gyro", "optitrack#pose"]
    gyro = rec.streams["imu#gyro"]
    assert gyro.kind is MessageKind.TWIST3D and len(gyro) == 50
    np.testing.assert_array_equal(gyro.values[:, 3:], data["imu_gyr"])
    assert gyro.stamps_ns[1] == round(1e9 / 285.714)
    pose = rec.streams["optitrack#pose"]
    assert pose.mask[3] & 0b111000 == 0 and pose.mask[4] == 0b111111


def test_other_files_are_not_broad(tmp_path: Path) -> None:
    other = tmp_path / "x.mat"
    scipy.io.savemat(other, {"DR": np.zeros((2, 3))})
    assert not accepts_broad(other)
    fake = tmp_path / "x.hdf5"
    fake.write_bytes(b"not hdf5")
    assert not accepts_broad(fake)


def test_malformed_trial(tmp_path: Path) -> None:
    data = _trial()
    data["imu_acc"] = np.zeros((49, 3))
    path = tmp_path / "bad.mat"
    scipy.io.savemat(path, data)
    with pytest.raises(InteropError, match=r"imu_acc: expected a 50×3 array, got shape \(49, 3\)"):
        read_broad(path)


def test_hdf5_trial(tmp_path: Path) -> None:
    h5py = pytest.importorskip("h5py", reason="h5py (the broad extra) is not installed")
    path = tmp_path / "02_trial.hdf5"
    with h5py.File(path, "w") as f:
        for k, v in _trial().items():
            if k != "sampling_rate":
                f[k] = v
        f.attrs["sampling_rate"] = 285.714
    rec = open_recording(path)
    assert len(rec.streams["imu#accel"]) == 50
