"""`type: kf` from a configuration: the point-mass KF of examples/pioneer on the simulated
Pioneer, against the EKF on the same data and the same linear model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vind.apps.demo import _position_errors, config_dir, to_recording
from vind.apps.replay import replay
from vind.config import load_config, load_config_text
from vind.errors import ConfigError
from vind.sim.recording import simulate
from vind.sim.scenarios import pioneer_paper_scenario

EXAMPLE = config_dir() / "kf_hexamite_optitrack.yaml"


def _rms(track_positions: np.ndarray) -> float:
    return float(np.sqrt(np.mean(track_positions**2)))


def test_kf_runs_from_its_configuration_and_equals_the_ekf_on_its_model(tmp_path: Path) -> None:
    sim = simulate(pioneer_paper_scenario(20.0), seed=0)  # the start pose the example holds
    rec = to_recording(sim)
    truth = rec.stream("optitrack#pose")
    cfg = load_config(EXAMPLE)
    res = replay(cfg, rec)
    kf = res.tracks["kf"]
    ekf_imu = res.tracks["ekf"]
    err_kf = _position_errors(kf, truth.stamps_ns, truth.values[:, :2])
    err_imu = _position_errors(ekf_imu, truth.stamps_ns, truth.values[:, :2])
    # position fixes alone track the path to centimetres; the IMU-driven EKF does better
    assert _rms(err_kf) < 0.15
    assert _rms(err_imu) < _rms(err_kf)
    # the same model under type: ekf runs the same equations: the same track to the bit
    text = EXAMPLE.read_text(encoding="utf-8").replace("type: kf", "type: ekf")
    as_ekf = tmp_path / "as_ekf.yaml"
    as_ekf.write_text(text, encoding="utf-8")
    (tmp_path / "base.yaml").write_text(
        (config_dir() / "base.yaml").read_text(encoding="utf-8"), encoding="utf-8"
    )
    other = replay(load_config(as_ekf), rec).tracks["kf"]
    np.testing.assert_array_equal(other.stamps_ns, kf.stamps_ns)
    np.testing.assert_array_equal(other.position_m, kf.position_m)


def test_a_kf_is_refused_what_its_linear_model_cannot_take() -> None:
    text = """\
topology:
  sensors:
    gps: {message: Pose2D, consumers: {kf: measurement}}
  filters:
    kf: {}
parameters:
  sensors:
    gps:
      rate_hz: 10
      driver: {kind: sim}
      mask: [x, y, yaw]
      noise: {diagonal: [1.0, 1.0, 0.1]}
  filters:
    kf:
      type: kf
      motion_model: point_cv2d
      process_noise: {diagonal: [0.0, 0.0, 1.0, 1.0]}
"""
    with pytest.raises(ConfigError) as err:
        load_config_text(text, "robot.yaml")
    assert (
        "robot.yaml:11:20: parameters.sensors.gps.mask[2]: expected a component its filter 'kf' "
        "(point_cv2d) can predict (x, y): no model there has orientation, got 'yaw'"
    ) in str(err.value)
    with pytest.raises(
        ConfigError, match=r"expected ekf or ukf for the nonlinear motion model cv2d"
    ):
        load_config_text(
            text.replace("point_cv2d", "cv2d").replace("[0.0, 0.0, 1.0, 1.0]", "[1, 1, 1, 1, 1, 1]")
        )
