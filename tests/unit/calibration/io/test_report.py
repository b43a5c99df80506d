"""What ``vind calibrate`` writes: the fragment (a filter configuration extends it as it is), the
JSON sidecar, report.txt and the two figures; on a short simulated calibration."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from ruamel.yaml import YAML

from vind.apps.demo import to_recording
from vind.calibration import CalibrationResult, calibrate
from vind.calibration.io import (
    BoundSetup,
    RunInfo,
    apply_offset_shifts,
    bind_setup,
    fragment_yaml,
    load_setup_text,
    plot_cross_validation,
    plot_raw_vs_calibrated,
    report_text,
    result_record,
    write_report,
    write_result,
)
from vind.config import load_config
from vind.sim import calibration_imu_two_pose, simulate

pytestmark = pytest.mark.xdist_group("calibration")

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

SETUP = """\
version: 1
reference: imu
sensors:
  imu:
    modality: imu
    noise: {from_recording: true}
  pose_a:
    modality: pose3d
    initial: {time_offset_s: 0.0, time_offset_search_s: 0.3}
  pose_b:
    modality: pose3d
    estimate: [rotation, translation, time_offset]
options:
  knot_spacings_s: %s
report:
  window_s: [2.0, 4.0]
"""

#: A filter configuration that takes the fragment as it is (through extends).
FILTER = """\
version: 1
extends: result.yaml
topology:
  sensors:
    imu: {message: imu, consumers: {ekf: input}}
    pose_a: {message: Pose3D, consumers: {ekf: measurement}}
    pose_b: {message: Pose3D, consumers: {ekf: measurement}}
  filters:
    ekf: {}
parameters:
  sensors:
    imu:
      rate_hz: 200
      driver: {kind: replay}
      imu: {gyro_noise_density: 1.7e-4, accel_noise_density: 6.0e-4}
    pose_a:
      rate_hz: 100
      driver: {kind: replay}
      noise: {std: [0.001, 0.001, 0.001, 0.002, 0.002, 0.002]}
    pose_b:
      rate_hz: 100
      driver: {kind: replay}
      noise: {std: [0.002, 0.002, 0.002, 0.004, 0.004, 0.004]}
  filters:
    ekf:
      motion_model: imu3d
      process_noise: {scalar_identity: 1.0}
"""


def _run(spacings: str) -> tuple[CalibrationResult, BoundSetup]:
    rec = to_recording(simulate(calibration_imu_two_pose(8.0), seed=0))
    bound = bind_setup(load_setup_text(SETUP % spacings, "calib.yaml"), rec)
    result = apply_offset_shifts(calibrate(bound.series, bound.problem), bound.shifts_s)
    return result, bound


@pytest.fixture(scope="module")
def calibrated() -> tuple[CalibrationResult, BoundSetup]:
    return _run("[0.2, 0.1]")


def _is_png(path: Path, min_size: int = 30_000) -> bool:
    return path.is_file() and path.read_bytes()[:8] == PNG_MAGIC and path.stat().st_size > min_size


def test_the_fragment_is_a_filter_configuration_part(
    calibrated: tuple[CalibrationResult, BoundSetup], tmp_path: Path
) -> None:
    result, bound = calibrated
    info = RunInfo(config="calib.yaml", recording="sim")
    yaml_path, json_path = write_result(result, bound, tmp_path / "result.yaml", info)
    text = yaml_path.read_text(encoding="utf-8")
    data = YAML(typ="safe").load(text)
    assert set(data) == {"parameters"} and set(data["parameters"]) == {"sensors"}
    assert set(data["parameters"]["sensors"]) == {"imu", "pose_a", "pose_b"}
    for name in ("pose_a", "pose_b"):
        entry = data["parameters"]["sensors"][name]
        assert set(entry) == {"extrinsic", "time_offset_s"}
        s = result.sensors[name]
        np.testing.assert_allclose(entry["extrinsic"]["translation"], s.translation, atol=1e-9)
        np.testing.assert_allclose(entry["extrinsic"]["rotation_wxyz"], s.rotation_wxyz, atol=1e-8)
        assert entry["time_offset_s"] == pytest.approx(s.time_offset_s, abs=1e-9)
        assert all(isinstance(x, float) for x in entry["extrinsic"]["translation"])
    # standard deviations, biases, knot spacing, residuals and warnings as comments
    std = f"{result.sensors['pose_a'].time_offset_std_s:.2g}"
    assert f"time_offset_s: {result.sensors['pose_a'].time_offset_s:.9g}  # ± {std} s" in text
    assert "# gyro bias [rad/s]: [" in text and "# accel bias [m/s²]: [" in text
    assert f"knot spacing:  {result.knot_spacing_s:g} s, chosen by cross-validation" in text
    assert "whitened RMS" in text and ("warnings: none" in text or "WARNINGS:" in text)
    # a filter configuration extending it loads, with the calibrated values
    (tmp_path / "ekf.yaml").write_text(FILTER, encoding="utf-8")
    config = load_config(tmp_path / "ekf.yaml")
    pose_a = config.sensor("pose_a")
    np.testing.assert_allclose(
        pose_a.translation(), result.sensors["pose_a"].translation, atol=1e-9
    )
    assert pose_a.params.time_offset_s == pytest.approx(result.sensors["pose_a"].time_offset_s)
    assert config.sensor("pose_b").params.extrinsic.q_wxyz == pytest.approx(
        result.sensors["pose_b"].rotation_wxyz, abs=1e-8
    )
    # the sidecar: everything, strict JSON
    record = json.loads(json_path.read_text(encoding="utf-8"))
    assert record["format"] == "vind.calibration.result/1"
    assert record["knot_spacing_s"] == result.knot_spacing_s
    assert record["config_fragment"]["parameters"]["sensors"]["pose_b"]["time_offset_s"] == (
        result.sensors["pose_b"].time_offset_s
    )
    parts = record["sensors"]["imu"]["parts"]
    assert set(parts) == {"imu.gyro", "imu.accel"}
    assert parts["imu.gyro"]["bias"] == list(result.sensors["imu.gyro"].bias)
    assert len(parts["imu.gyro"]["bias_std"]) == 3
    assert record["sensors"]["pose_a"]["streams"] == ["pose_a#pose"]
    assert len(record["cross_validation"]) == len(result.cross_validation) >= 1
    assert sum(p["chosen"] for p in record["cross_validation"]) == 1
    assert record["time_offset_search_centre_s"]["pose_a"] == 0.0


def test_non_finite_numbers_become_null_in_the_sidecar(
    calibrated: tuple[CalibrationResult, BoundSetup],
) -> None:
    from dataclasses import replace

    result, bound = calibrated
    s = replace(result.sensors["pose_b"], time_offset_std_s=math.inf)
    bad = replace(result, sensors={**result.sensors, "pose_b": s})
    record = result_record(bad, bound)
    assert record["sensors"]["pose_b"]["parts"]["pose_b"]["time_offset_std_s"] is None
    json.dumps(record, allow_nan=False)
    assert "# ± inf s" in fragment_yaml(bad, bound)


def test_report_folder(calibrated: tuple[CalibrationResult, BoundSetup], tmp_path: Path) -> None:
    result, bound = calibrated
    files = write_report(result, bound, tmp_path / "report", RunInfo(config="calib.yaml"))
    assert [f.name for f in files] == [
        "report.txt",
        "cross_validation.png",
        "raw_vs_calibrated.png",
    ]
    text = files[0].read_text(encoding="utf-8")
    assert result.report() in text
    for core in ("imu.gyro", "imu.accel", "pose_a", "pose_b"):
        s = result.sensors[core]
        assert (
            f"  {core} ({s.modality.value}, {s.residuals_after.count} samples): whitened RMS "
            f"{s.residuals_before.whitened_rms:.3g} before, {s.residuals_after.whitened_rms:.3g} "
            "after"
        ) in text
    assert "    rot z [rad]" in text and "    x [m/s²]" in text
    assert "warning" in text
    assert _is_png(files[1]) and _is_png(files[2], 60_000)


def test_figures(calibrated: tuple[CalibrationResult, BoundSetup]) -> None:
    result, bound = calibrated
    fig = plot_cross_validation(result, bound)
    assert len(fig.axes) >= 4
    cost = fig.axes[0]
    assert [np.size(line.get_xdata()) for line in cost.get_lines()[:2]] == [
        len(result.cross_validation)
    ] * 2
    fig = plot_raw_vs_calibrated(result, bound, (2.0, 4.0))
    # gyro, accel, two rows per pose sensor; two columns (calibration ignored / applied)
    titles = [ax.get_title() for ax in fig.axes]
    assert len(fig.axes) == 12, titles
    assert any("pose_a position, calibration ignored" in t for t in titles)
    assert any("pose_b orientation, calibrated" in t for t in titles)

    # the calibrated predictions match the measurements far better than the ignored ones
    def rms(title: str) -> float:
        t = next(t for t in titles if t.startswith(title))
        return float(t.split("RMS diff. ")[1].split()[0])

    assert rms("pose_a position, calibrated") < 0.1 * rms("pose_a position, calibration ignored")
    assert rms("pose_b orientation, calibrated") < 2.0  # deg
    assert rms("pose_b orientation, calibration ignored") > 45.0  # rolled 180°


def test_single_knot_spacing_report() -> None:
    result, bound = _run("[0.1]")
    assert result.cross_validation == ()
    text = report_text(result, bound)
    assert "calibration: reference 'imu.gyro', knot spacing 0.1 s" in text
    assert "knot spacing:  0.1 s, the only candidate" in fragment_yaml(result, bound)
    fig = plot_cross_validation(result, bound)
    assert "no model selection" in fig.axes[0].get_title()
