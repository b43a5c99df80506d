"""ASL / EuRoC CSV folders."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vind.errors import InteropError
from vind.interop import open_recording
from vind.msg import MessageKind

IMU_HEADER = (
    "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
    "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]"
)
POSE_HEADER = (
    "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []"
)


def _folder(tmp_path: Path) -> Path:
    (tmp_path / "imu0").mkdir()
    (tmp_path / "vicon0").mkdir()
    rows = [f"{1413394881575760384 + i * 5_000_000},0.1,0.2,{i},9.8,0,-1" for i in range(10)]
    (tmp_path / "imu0" / "data.csv").write_text(IMU_HEADER + "\n" + "\n".join(rows) + "\n")
    (tmp_path / "imu0" / "sensor.yaml").write_text(
        "rate_hz: 200\ngyroscope_noise_density: 1.0e-3\naccelerometer_noise_density: 2.0e-3\n"
    )
    rows = [f"{1413394881394290944 + i * 10_000_000},{i},2,3,1,0,0,0" for i in range(5)]
    (tmp_path / "vicon0" / "data.csv").write_text(POSE_HEADER + "\n" + "\n".join(rows) + "\n")
    return tmp_path


def test_reads_imu_and_pose_exactly(tmp_path: Path) -> None:
    rec = open_recording(_folder(tmp_path))
    gyro = rec.stream("imu0#gyro")
    accel = rec.stream("imu0#accel")
    pose = rec.stream("vicon0#pose")
    assert gyro.kind is MessageKind.TWIST3D and accel.kind is MessageKind.ACCEL3D
    assert gyro.stamps_ns[1] == 1413394881580760384  # exact int64, no float rounding
    assert gyro.values[3].tolist() == [0, 0, 0, 0.1, 0.2, 3.0]
    assert accel.values[0].tolist() == [9.8, 0, -1, 0, 0, 0]
    assert np.isclose(gyro.covariance[0, 3, 3], 1e-6 * 200)  # density² · rate
    assert np.isclose(accel.covariance[0, 0, 0], 4e-6 * 200)
    assert pose.values[4].tolist() == [4, 2, 3, 1, 0, 0, 0]
    assert int(pose.mask[0]) == 0b111111


def test_unknown_columns_are_an_error(tmp_path: Path) -> None:
    (tmp_path / "cam0").mkdir()
    (tmp_path / "cam0" / "data.csv").write_text("#timestamp [ns],filename\n1,a.png\n")
    with pytest.raises(InteropError, match="neither an IMU"):
        open_recording(tmp_path)


def test_missing_header_line(tmp_path: Path) -> None:
    (tmp_path / "imu0").mkdir()
    (tmp_path / "imu0" / "data.csv").write_text("1,2,3\n")
    with pytest.raises(InteropError, match=r"data.csv:1: expected a '#timestamp"):
        open_recording(tmp_path)
