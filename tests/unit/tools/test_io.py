"""vind.tools.io: TUM, ASL/EuRoC pose CSVs, replay folders and state CSVs."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from vind.errors import InteropError
from vind.interop.tum import write_tum
from vind.tools import (
    read_asl_poses,
    read_state_csv,
    read_trajectories,
    read_trajectory,
    state_csv_for,
    trajectory_files,
)

from ._helpers import helix

ASL_HEADER = (
    "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []"
)
GT_HEADER = (
    "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
    "q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], "
    "b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], "
    "b_a_RS_S_z [m s^-2]"
)


def _write_tum(path: Path, n: int = 20) -> None:
    ref = helix(n)
    assert ref.q_wxyz is not None
    write_tum(path, ref.stamps_ns, ref.position_m, ref.q_wxyz)


def test_tum_round_trip(tmp_path: Path) -> None:
    ref = helix(20)
    _write_tum(tmp_path / "ekf.tum")
    tr = read_trajectory(tmp_path / "ekf.tum")
    assert tr.name == "ekf" and len(tr) == 20
    np.testing.assert_array_equal(tr.stamps_ns, ref.stamps_ns)
    np.testing.assert_allclose(tr.position_m, ref.position_m, atol=1e-8)
    assert tr.q_wxyz is not None and ref.q_wxyz is not None
    np.testing.assert_allclose(np.abs(np.sum(tr.q_wxyz * ref.q_wxyz, axis=1)), 1.0, atol=1e-8)


def test_asl_pose_csv_with_orientation(tmp_path: Path) -> None:
    csv = tmp_path / "vicon0" / "data.csv"
    csv.parent.mkdir()
    csv.write_text(
        f"{ASL_HEADER}\n"
        "1403715273262142976,1.0,2.0,3.0,1.0,0.0,0.0,0.0\n"
        "1403715273272142976,1.1,2.0,3.0,0.0,0.0,0.0,1.0\n",
        encoding="utf-8",
    )
    for path in (csv, csv.parent):
        tr = read_trajectory(path)
        assert tr.name == "vicon0"
        np.testing.assert_array_equal(tr.stamps_ns, [1403715273262142976, 1403715273272142976])
        np.testing.assert_allclose(tr.position_m[1], [1.1, 2.0, 3.0])
        assert tr.q_wxyz is not None
        np.testing.assert_allclose(tr.q_wxyz[1], [0, 0, 0, 1])


def test_euroc_ground_truth_columns_and_recording_folder(tmp_path: Path) -> None:
    rec = tmp_path / "mav0"
    gt = rec / "state_groundtruth_estimate0" / "data.csv"
    gt.parent.mkdir(parents=True)
    row = "1403636580838555648,4.688,-1.786,0.783,0.534,-0.153,-0.827,-0.082,"
    row += "-0.027,0.033,-0.808,-0.003,0.021,0.078,-0.025,0.136,0.075"
    gt.write_text(f"{GT_HEADER}\n{row}\n", encoding="utf-8")
    (rec / "imu0").mkdir()
    (rec / "imu0" / "data.csv").write_text(
        "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y,w_RS_S_z,a_RS_S_x,a_RS_S_y,a_RS_S_z\n"
        "1,0,0,0,0,0,9.8\n",
        encoding="utf-8",
    )
    tr = read_trajectory(rec)
    assert tr.name == "state_groundtruth_estimate0"
    np.testing.assert_allclose(tr.position_m, [[4.688, -1.786, 0.783]])


def test_position_only_csv(tmp_path: Path) -> None:
    csv = tmp_path / "leica.csv"
    csv.write_text(
        "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m]\n10,1,2,3\n20,1,2,4\n",
        encoding="utf-8",
    )
    tr = read_asl_poses(csv)
    assert tr.name == "leica" and not tr.has_orientation


def test_several_pose_sensors_must_be_named(tmp_path: Path) -> None:
    for sensor in ("vicon0", "leica0"):
        (tmp_path / sensor).mkdir()
        (tmp_path / sensor / "data.csv").write_text(
            f"{ASL_HEADER}\n1,0,0,0,1,0,0,0\n", encoding="utf-8"
        )
    with pytest.raises(InteropError, match=r"several pose sensors \(leica0, vicon0\)"):
        read_trajectory(tmp_path)


def test_replay_folder_lists_every_tum(tmp_path: Path) -> None:
    for name in ("ukf", "ekf"):
        _write_tum(tmp_path / f"{name}.tum")
    (tmp_path / "summary.txt").write_text("x\n", encoding="utf-8")
    assert [p.name for p in trajectory_files(tmp_path)] == ["ekf.tum", "ukf.tum"]
    assert [t.name for t in read_trajectories(tmp_path)] == ["ekf", "ukf"]
    with pytest.raises(InteropError, match="a folder with 2 trajectories"):
        read_trajectory(tmp_path)


def test_read_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(InteropError, match=r"nope\.tum: no such file or directory"):
        read_trajectory(tmp_path / "nope.tum")
    binary = tmp_path / "bin.tum"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00")
    with pytest.raises(InteropError, match=r"bin\.tum: not a text file"):
        read_trajectory(binary)
    bad = tmp_path / "bad.tum"
    bad.write_text("0.0 1 2 3 0 0 0 1\n0.1 1 2\n", encoding="utf-8")
    with pytest.raises(InteropError, match=r"bad\.tum:2: expected 8 columns"):
        read_trajectory(bad)
    empty = tmp_path / "empty.tum"
    empty.write_text("# nothing\n", encoding="utf-8")
    with pytest.raises(InteropError, match=r"empty\.tum: no poses"):
        read_trajectory(empty)
    zero_q = tmp_path / "zq.tum"
    zero_q.write_text("0.0 1 2 3 0 0 0 0\n", encoding="utf-8")
    with pytest.raises(InteropError, match=r"zq\.tum: .*q_wxyz"):
        read_trajectory(zero_q)
    csv = tmp_path / "x.csv"
    csv.write_text("#timestamp,a,b\n1,2,3\n", encoding="utf-8")
    with pytest.raises(InteropError, match=r"x\.csv:1: expected position columns"):
        read_trajectory(csv)
    csv.write_text(f"{ASL_HEADER}\n1,0,0,0,1,0,0,0\n2,0,zero,0,1,0,0,0\n", encoding="utf-8")
    with pytest.raises(InteropError, match=r"x\.csv:3: could not convert"):
        read_trajectory(csv)
    csv.write_text("x,y\n1,2\n", encoding="utf-8")
    with pytest.raises(InteropError, match=r"x\.csv:1: expected an ASL header"):
        read_trajectory(csv)
    (tmp_path / "sub").mkdir()
    with pytest.raises(InteropError, match="no trajectory here"):
        read_trajectory(tmp_path / "sub")


def test_repeated_stamps_are_dropped_with_a_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    f = tmp_path / "dup.tum"
    f.write_text("1.0 0 0 0 0 0 0 1\n0.5 1 0 0 0 0 0 1\n1.0 2 0 0 0 0 0 1\n", encoding="utf-8")
    with caplog.at_level(logging.WARNING):
        tr = read_trajectory(f)
    np.testing.assert_array_equal(tr.stamps_ns, [500_000_000, 1_000_000_000])
    np.testing.assert_allclose(tr.position_m[:, 0], [1.0, 2.0])
    assert "dropped 1 samples with repeated stamps" in caplog.text


def test_state_csv(tmp_path: Path) -> None:
    _write_tum(tmp_path / "ekf.tum", 3)
    csv = tmp_path / "ekf_state.csv"
    csv.write_text(
        "t_s,x,y,yaw,v,yaw_rate,sigma_x,sigma_y,sigma_yaw,sigma_v,sigma_yaw_rate\n"
        "1.43223333e+09,1,2,0.1,1,0,0.1,0.2,0.01,0.1,0.1\n"
        "1.43223333e+09,1,2,0.1,1,0,0.3,0.4,0.01,0.1,0.1\n"
        "1.43223333e+09,1,2,0.1,1,0,0.5,0.6,0.01,0.1,0.1\n",
        encoding="utf-8",
    )
    assert state_csv_for(tmp_path / "ekf.tum") == csv
    assert state_csv_for(tmp_path / "ukf.tum") is None
    st = read_state_csv(csv)
    assert len(st) == 3
    assert st.names == ("x", "y", "yaw", "v", "yaw_rate")
    assert st.sigma_names == ("x", "y", "yaw", "v", "yaw_rate")
    np.testing.assert_allclose(st.sigma("y"), [0.2, 0.4, 0.6])
    np.testing.assert_allclose(st.column("yaw"), 0.1)
    assert st.position_axes() == ("x", "y")
    P = st.position_covariance()
    np.testing.assert_allclose(P[1], np.diag([0.09, 0.16]))
    with pytest.raises(InteropError, match="no state 'z'"):
        st.column("z")
    imu = tmp_path / "imu_state.csv"
    imu.write_text("t_s,px,py,pz,sigma_px,sigma_py,sigma_pz\n0,1,2,3,0.1,0.1,0.2\n", "utf-8")
    assert read_state_csv(imu).position_axes() == ("px", "py", "pz")
    none = tmp_path / "n_state.csv"
    none.write_text("t_s,a,sigma_a\n0,1,2\n", encoding="utf-8")
    with pytest.raises(InteropError, match="no position standard deviations"):
        read_state_csv(none).position_covariance()
    bad = tmp_path / "b_state.csv"
    bad.write_text("time,a\n", encoding="utf-8")
    with pytest.raises(InteropError, match="expected a header 't_s"):
        read_state_csv(bad)
    bad.write_text("t_s,a\n0,1\n1\n", encoding="utf-8")
    with pytest.raises(InteropError, match=r"b_state\.csv:3: expected 2 columns"):
        read_state_csv(bad)


def test_reads_the_euroc_vicon_recording(shared_data: Path) -> None:
    tr = read_trajectory(shared_data / "euroc_v2_03" / "vicon0")
    assert tr.name == "vicon0" and tr.has_orientation
    assert len(tr) > 10_000
    assert 100.0 < tr.duration_s < 130.0
