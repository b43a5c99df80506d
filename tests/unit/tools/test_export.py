"""KITTI pose files and the .mat export of replay outputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vind.errors import InteropError
from vind.geometry import matrix_from_quat, quat_from_euler_zyx
from vind.interop import write_tum
from vind.interop.matlab import read_mat
from vind.tools import PoseTrajectory
from vind.tools.export import export_mat, kitti_times_path, write_kitti


def _traj() -> PoseTrajectory:
    t = 1_000_000_000 + np.arange(5) * 50_000_000
    q = np.stack([quat_from_euler_zyx(0.3 * k, 0.1, -0.2) for k in range(5)])
    return PoseTrajectory(t, np.arange(15.0).reshape(5, 3), q, "ekf")


def test_kitti_rows_are_the_3x4_pose_and_the_times_beside(tmp_path: Path) -> None:
    traj = _traj()
    poses, times = write_kitti(tmp_path / "ekf.txt", traj)
    assert times == kitti_times_path(poses) == tmp_path / "ekf.times.txt"
    rows = np.loadtxt(poses)
    assert rows.shape == (5, 12)
    T = rows.reshape(5, 3, 4)
    assert traj.q_wxyz is not None
    np.testing.assert_allclose(T[:, :, :3], matrix_from_quat(traj.q_wxyz), atol=1e-9)
    np.testing.assert_allclose(T[:, :, 3], traj.position_m, atol=1e-9)
    np.testing.assert_allclose(np.loadtxt(times), traj.t_s)
    with pytest.raises(InteropError, match="has no orientation"):
        write_kitti(tmp_path / "p.txt", PoseTrajectory(traj.stamps_ns, traj.position_m, None, "p"))


def test_a_replay_output_becomes_filters_with_their_states(tmp_path: Path) -> None:
    traj = _traj()
    out = tmp_path / "out"
    out.mkdir()
    assert traj.q_wxyz is not None
    write_tum(out / "ekf.tum", traj.stamps_ns, traj.position_m, traj.q_wxyz)
    rows = "\n".join(f"{s:.9f},{k},{2 * k},0.5" for k, s in enumerate(traj.t_s))
    (out / "ekf_state.csv").write_text(f"t_s,x,y,sigma_x\n{rows}\n")
    mat, lines = export_mat([out], tmp_path / "o.mat")
    assert lines == ["filters ekf: 5 estimates"]
    import scipy.io

    f = scipy.io.loadmat(mat)["filters"][0, 0]["ekf"][0, 0]
    assert f["state"].shape == (5, 2) and f["state"][4, 1] == 8.0 and f["sigma"][0, 0] == 0.5
    np.testing.assert_array_equal(f["stamps_ns"].reshape(-1), traj.stamps_ns)
    assert [str(c[0]) for c in f["state_names"][0]] == ["x", "y"]
    with pytest.raises(InteropError, match="no sensors, ranges or gnss"):
        read_mat(mat)  # filters alone are not a recording
    (out / "ekf_state.csv").write_text("t_s,x\n1.0,2\n")
    with pytest.raises(InteropError, match="1 rows for the 5 poses"):
        export_mat([out], tmp_path / "p.mat")
