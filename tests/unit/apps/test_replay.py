"""vind.apps.replay: binding a recording's streams to what the configuration's sensors publish."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vind.apps.demo import config_dir, to_recording
from vind.apps.replay import replay
from vind.config import load_config
from vind.geometry import angle_diff, euler_zyx_from_quat
from vind.sim import pioneer_paper_scenario, simulate

# the motion capture's recorded stream is a 3D pose; this filter's sensor publishes a 2D one
PLANAR_MOCAP = """\
extends: {base}
system: {{name: planar-mocap}}
topology:
  sensors:
    xsens: {{consumers: {{ekf: input}}}}
    optitrack: {{message: Pose2D, consumers: {{ekf: measurement}}}}
parameters:
  sensors:
    optitrack:
      noise: {{std: [0.001, 0.001, 0.002]}}
"""


def test_a_3d_pose_stream_feeds_a_2d_pose_sensor_with_its_yaw(tmp_path: Path) -> None:
    sim = simulate(pioneer_paper_scenario(duration_s=12.0), seed=0)
    path = tmp_path / "planar_mocap.yaml"
    path.write_text(PLANAR_MOCAP.format(base=config_dir() / "base.yaml"), encoding="utf-8")
    track = replay(load_config(path), to_recording(sim)).tracks["ekf"]
    truth = sim.trajectory.evaluate(track.stamps_ns / 1e9)
    # millimetre positions and 2 mrad headings, 120 times a second: the filter follows them
    xy_err = np.hypot(*(track.position_m[:, :2] - truth.position_m[:, :2]).T)
    yaw_err = angle_diff(euler_zyx_from_quat(track.q_wxyz)[0], truth.yaw_rad)
    later = track.stamps_ns > 1e9
    assert np.max(xy_err[later]) < 0.01
    assert np.max(np.abs(yaw_err[later])) < 0.01
    assert track.stats["optitrack"]["applied"] > 1000


def test_the_summary_is_standard_json(tmp_path: Path) -> None:
    import json

    from vind.apps.replay import write_outputs

    sim = simulate(pioneer_paper_scenario(duration_s=12.0), seed=0)
    cfg = load_config(config_dir() / "xsens_hexamite.yaml")
    write_outputs(replay(cfg, to_recording(sim)), tmp_path)
    text = (tmp_path / "summary.json").read_text(encoding="utf-8")

    def refuse(name: str) -> float:
        raise AssertionError(f"summary.json holds {name}, which JSON has not")

    summary = json.loads(text, parse_constant=refuse)
    # an input stream has no NIS: null, where Python's json would write a bare NaN
    assert summary["ekf"]["streams"]["xsens/gyro"]["mean_nis"] is None
    assert summary["ekf"]["streams"]["hexamite"]["mean_nis"] > 0


def test_only_the_files_an_earlier_summary_names_are_stale(tmp_path: Path) -> None:
    from vind.apps.replay import remove_stale_outputs

    # no summary.json: not a replay's folder, nothing is touched
    (tmp_path / "old.tum").write_text("")
    assert remove_stale_outputs(tmp_path, ["ekf"]) == []
    (tmp_path / "summary.json").write_text("not json")
    assert remove_stale_outputs(tmp_path, ["ekf"]) == []
    # a summary naming a filter outside the folder ("../x") or one whose files are gone
    outside = tmp_path.parent / f"{tmp_path.name}-x.tum"
    outside.write_text("")
    summary = {"source": "r", "duration_s": 1.0, "old": {}, "ekf": {}, "gone": {},
               f"../{tmp_path.name}-x": {}}  # fmt: skip
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    (tmp_path / "ekf.tum").write_text("")
    assert remove_stale_outputs(tmp_path, ["ekf"]) == [tmp_path / "old.tum"]
    assert outside.exists() and (tmp_path / "ekf.tum").exists()
