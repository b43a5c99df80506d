"""``vind calibrate`` end to end: vind.sim's calibration_imu_two_pose written as an ASL folder,
calibrated from a configuration file; the recovered delays, lever arms and rotations match the
simulator's truth within the core's tolerances; the outputs and the report exist; mistakes are
one line each with exit code 1."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from ruamel.yaml import YAML

import vind.cli.main as main_module
from vind.apps.demo import to_recording
from vind.geometry import matrix_from_quat, so3_log
from vind.interop.asl_write import write_asl
from vind.sim import SimRecording, calibration_imu_two_pose, simulate

pytestmark = pytest.mark.xdist_group("calibration")

#: The core's tolerances on this scenario (tests/unit/calibration/test_pipeline.py).
MAX_DELAY_ERR_S = 0.5e-3
MAX_TRANSLATION_ERR_M = 3e-3
MAX_ROTATION_ERR_DEG = 0.1

CONFIG = """\
version: 1
reference: imu
sensors:
  imu:
    modality: imu
    noise: {sensor_yaml: imu/sensor.yaml}
  pose_a:
    modality: pose3d
    noise: {std: [0.001, 0.001, 0.001, 0.002, 0.002, 0.002]}
    estimate: [rotation, translation, time_offset]
    initial: {time_offset_s: 0.0, time_offset_search_s: 0.5}
  pose_b:
    modality: pose3d
    stream: pose_b#pose
    noise: {std: [0.002, 0.002, 0.002, 0.004, 0.004, 0.004]}
    initial: {time_offset_s: 0.1, time_offset_search_s: 0.5}
options:
  knot_spacings_s: [0.1, 0.05]
"""


@pytest.fixture(scope="module")
def sim() -> SimRecording:
    return simulate(calibration_imu_two_pose(20.0), seed=0)


@pytest.fixture(scope="module")
def asl(sim: SimRecording, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("asl")
    write_asl(to_recording(sim), folder)
    return folder


def test_calibrate_a_simulated_asl_folder(
    sim: SimRecording, asl: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "calib.yaml"
    config.write_text(CONFIG, encoding="utf-8")
    out = tmp_path / "out" / "result.yaml"
    report = tmp_path / "report"
    code = main_module.main(
        ["calibrate", str(config), str(asl), "--output", str(out), "--report", str(report)]
    )
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "pose_a: translation [" in captured.out and "wrote " in captured.out
    # the progress display: one line per finished stage
    for stage in ("init", "cv dt=0.100s", "final dt="):
        assert f"  {stage}" in captured.err
    fragment = YAML(typ="safe").load(out.read_text(encoding="utf-8"))
    sensors = fragment["parameters"]["sensors"]
    for name in ("pose_a", "pose_b"):
        truth = sim.sensors[name]
        entry = sensors[name]
        d_tau = abs(entry["time_offset_s"] - truth.time_offset_s)
        d_t = float(np.linalg.norm(np.array(entry["extrinsic"]["translation"])
                                   - np.array(truth.mounting.translation_m)))  # fmt: skip
        R = matrix_from_quat(truth.mounting.rotation_wxyz)
        dR = so3_log(R.T @ matrix_from_quat(entry["extrinsic"]["rotation_wxyz"]))
        d_R = math.degrees(float(np.linalg.norm(dR)))
        assert d_tau < MAX_DELAY_ERR_S, (name, d_tau)
        assert d_t < MAX_TRANSLATION_ERR_M, (name, d_t)
        assert d_R < MAX_ROTATION_ERR_DEG, (name, d_R)
    assert sensors["imu"]["time_offset_s"] == 0.0
    record = json.loads(out.with_suffix(".json").read_text(encoding="utf-8"))
    imu = sim.sensors["imu"].parameters
    gyro = record["sensors"]["imu"]["parts"]["imu.gyro"]
    np.testing.assert_allclose(gyro["bias"], imu["gyro_bias_rad_s"], atol=3e-4)
    accel = record["sensors"]["imu"]["parts"]["imu.accel"]
    np.testing.assert_allclose(accel["bias"], imu["accel_bias_m_s2"], atol=1e-2)
    assert record["sensors"]["imu"]["noise"] == "noise densities of imu/sensor.yaml"
    # pose_b searched around 0.1 s: the result is on the recording's own stamps
    assert record["time_offset_search_centre_s"]["pose_b"] == 0.1
    for f, size in (("report.txt", 2_000), ("cross_validation.png", 30_000),
                    ("raw_vs_calibrated.png", 60_000)):  # fmt: skip
        assert (report / f).stat().st_size > size, f
    assert "residual statistics (prediction - measurement):" in (report / "report.txt").read_text(
        encoding="utf-8"
    )


def test_quiet_prints_nothing_but_warnings(
    asl: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "calib.yaml"
    # 3 s of data and a strict limit on the lever arms' std: a warning for each pose sensor
    config.write_text(
        CONFIG.replace("options:\n", "window_s: [5.0, 8.0]\noptions:\n").replace(
            "[0.1, 0.05]", "[0.1]\n  warn_translation_std_m: 1.0e-5"
        ),
        encoding="utf-8",
    )
    # -o X.json: the JSON there, the fragment at X.yaml (not the JSON's own name); an earlier
    # result is overwritten with --force
    out = tmp_path / "result.yaml"
    out.write_text("earlier result\n", encoding="utf-8")
    code = main_module.main(
        ["calibrate", str(config), str(asl), "-o", str(out.with_suffix(".json")), "-q", "--force"]
    )
    captured = capsys.readouterr()
    assert code == 0
    assert json.loads(out.with_suffix(".json").read_text(encoding="utf-8"))["sensors"]
    assert captured.out == ""
    warnings = [line for line in captured.err.splitlines() if line]
    assert len(warnings) >= 2, warnings
    assert all(line.startswith("vind: warning: ") for line in warnings), warnings
    assert any("'pose_a': lever arm poorly observable" in w for w in warnings), warnings
    text = out.read_text(encoding="utf-8")
    for w in warnings:
        assert f"#   - {w.removeprefix('vind: warning: ')}" in text
    assert "data used: 5.00 … 8.00 s" in text


def test_mistakes_are_one_line_each(
    asl: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "calib.yaml"
    config.write_text(
        CONFIG.replace("reference: imu\n", "reference: imu\nwindw_s: [0, 1]\n").replace(
            "    modality: pose3d\n    stream: pose_b#pose\n",
            "    modality: pose3\n    stream: pose_b#pose\n",
        ),
        encoding="utf-8",
    )
    code = main_module.main(["calibrate", str(config), str(asl), "-o", str(tmp_path / "r.yaml")])
    err = capsys.readouterr().err.splitlines()
    assert code == 1
    assert err == [
        f"vind: error: {config}:3:1: windw_s: unknown option, did you mean 'window_s'?",
        f"vind: error: {config}:14:15: sensors.pose_b.modality: expected one of 'imu', 'gyro', "
        "'accel', 'pose3d', 'position' or 'twist', got 'pose3', did you mean 'pose3d'?",
        "vind: 2 problems found",
    ]
    assert not (tmp_path / "r.yaml").exists()
    # a stream the recording does not have
    config.write_text(CONFIG.replace("stream: pose_b#pose", "stream: pose_c"), encoding="utf-8")
    code = main_module.main(["calibrate", str(config), str(asl), "-o", str(tmp_path / "r.yaml")])
    (line,) = capsys.readouterr().err.splitlines()
    assert code == 1
    assert line.startswith(f"vind: error: {config}:14:13: sensors.pose_b.stream: expected a ")


def test_outputs_are_checked_before_the_calibration(
    asl: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "calib.yaml"
    config.write_text(CONFIG, encoding="utf-8")
    kept = tmp_path / "r.yaml"
    kept.write_text("kept", encoding="utf-8")
    folder = tmp_path / "adir"
    folder.mkdir()
    afile = tmp_path / "afile"
    afile.write_text("kept", encoding="utf-8")
    force = "exists; remove it, name another output or give --force to overwrite it"
    for argv, error in (
        (["-o", str(kept)], f"{kept}: {force}"),
        # -o r.json writes the fragment r.yaml too: that one is in the way
        (["-o", str(tmp_path / "r.json")], f"{kept}: {force}"),
        (
            ["-o", str(config), "--force"],
            f"{config}: is an input of this command; name another output",
        ),
        (["-o", str(folder)], f"{folder}: is a folder; name the file to write"),
        (
            ["-o", str(tmp_path / "n.yaml"), "--report", str(afile)],
            f"{afile}: is a file; --report names a folder",
        ),
    ):
        code = main_module.main(["calibrate", str(config), str(asl), *argv])
        captured = capsys.readouterr()
        # at once: "calibrating ..." is the first line of the work
        assert (code, captured.out, captured.err) == (1, "", f"vind: error: {error}\n"), argv
    assert kept.read_text(encoding="utf-8") == "kept" and afile.read_text() == "kept"
    assert config.read_text(encoding="utf-8") == CONFIG
    assert not (tmp_path / "n.yaml").exists()
