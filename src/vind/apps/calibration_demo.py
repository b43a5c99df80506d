"""The design paper's calibration experiment (its Figure 4), reproduced on the simulated
Pioneer (``vind demo --calibration``).

vind.sim's ``calibration_pioneer_paper`` scenario — the XSens IMU, the OptiTrack rigid body and
the Hexamite ultrasound positions, the last two mounted with offsets and delays — is
calibrated by the same path as ``vind calibrate`` (a calibration configuration bound to the
recording, the solver, the result file and the report with ``raw_vs_calibrated.png``), and the
estimates are compared with the simulator's truth. The solve time is set against the design's
2 minutes.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vind.apps.demo import to_recording
from vind.calibration import calibrate
from vind.calibration.io import (
    RunInfo,
    apply_offset_shifts,
    bind_setup,
    load_setup_text,
    write_report,
    write_result,
)
from vind.geometry import matrix_from_quat, so3_log
from vind.msg import MessageBatch, MessageKind
from vind.sim.recording import simulate
from vind.sim.scenarios import calibration_pioneer_paper

__all__ = ["DESIGN_SOLVE_TIME_S", "CalibrationDemoResult", "SensorOutcome", "run_calibration_demo"]

#: The design paper's solve time for its 30 s experiment.
DESIGN_SOLVE_TIME_S = 120.0

#: The calibration configuration of the experiment (the IMU is the body frame and clock).
SETUP = """\
version: 1
reference: xsens
sensors:
  xsens:
    modality: imu
    noise: {from_recording: true}
    estimate: [bias]
  optitrack:
    modality: pose3d
    noise: {from_recording: true}
    estimate: [rotation, translation, time_offset]
    # the Pioneer only turns about the vertical: the heights are measured, not estimated
    initial: {translation: [0.0, 0.0, 0.32]}
    known_translation: [z]
  hexamite:
    modality: position
    noise: {from_recording: true}
    estimate: [translation, time_offset]
    initial: {translation: [0.0, 0.0, 0.45]}
    known_translation: [z]
options:
  knot_spacings_s: [0.2, 0.1, 0.05]
"""


@dataclass(frozen=True)
class SensorOutcome:
    """One calibrated sensor against the simulator's truth.

    Attributes:
        name: the sensor.
        delay_error_ms, delay_std_ms: |estimated - true| time offset and its reported σ.
        lever_error_mm: |estimated - true| lever arm per body axis; lever_std_mm its σ.
        rotation_error_deg: angle between the estimated and the true rotation (NaN for a
            position sensor, whose rotation is not observable).
    """

    name: str
    delay_error_ms: float
    delay_std_ms: float
    lever_error_mm: tuple[float, float, float]
    lever_std_mm: tuple[float, float, float]
    rotation_error_deg: float


@dataclass(frozen=True)
class CalibrationDemoResult:
    """What ``vind demo --calibration`` found.

    Attributes:
        duration_s, seed: the simulated run.
        sensors: per calibrated sensor, the errors against the truth.
        solve_time_s: the calibration's wall time (initialisation, cross-validation, fit).
        warnings: the calibration's warnings.
        files: what was written (result, sidecar, report).
        report: the calibration's plain-text report.
    """

    duration_s: float
    seed: int
    sensors: tuple[SensorOutcome, ...]
    solve_time_s: float
    warnings: tuple[str, ...]
    files: tuple[Path, ...]
    report: str

    def table(self) -> str:
        lines = [
            "| sensor | delay error (ms) | ±σ | lever-arm error x, y, z (mm) | ±σ | "
            "rotation error (°) |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for s in self.sensors:
            rot = "—" if math.isnan(s.rotation_error_deg) else f"{s.rotation_error_deg:.3f}"
            lever = ", ".join(f"{x:.1f}" for x in s.lever_error_mm)
            lever_sd = ", ".join(f"{x:.1f}" for x in s.lever_std_mm)
            lines.append(
                f"| {s.name} | {s.delay_error_ms:.3f} | {s.delay_std_ms:.3f} | {lever} | "
                f"{lever_sd} | {rot} |"
            )
        return "\n".join(lines)


def _pose3d_from_pose2d(batch: MessageBatch) -> MessageBatch:
    """The Hexamite's (x, y) fixes as Pose3D positions with z and the orientation masked
    out: the calibration's position modality reads Pose3D."""
    n = len(batch)
    values = np.full((n, 7), np.nan)
    values[:, :2] = batch.values[:, :2]
    values[:, 3:] = (1.0, 0.0, 0.0, 0.0)
    cov = np.tile(np.eye(6), (n, 1, 1))
    cov[:, :2, :2] = batch.covariance[:, :2, :2]
    return MessageBatch(
        MessageKind.POSE3D,
        batch.stamps_ns,
        values,
        cov,
        np.full(n, 0b11, dtype=np.int64),
        batch.frame_id,
        batch.source_id,
        batch.seq,
        batch.clock,
    )


def run_calibration_demo(
    duration_s: float = 30.0,
    seed: int = 0,
    output_dir: str | Path | None = None,
    figure: bool = True,
) -> CalibrationDemoResult:
    """Simulate the experiment, calibrate it, compare with the truth.

    Args:
        duration_s: simulated seconds (the design used 30).
        seed: the simulation's seed.
        output_dir: where to write ``calibration.yaml`` (the setup), ``result.yaml`` /
            ``result.json`` and ``report/`` (None: nothing written).
        figure: write the report's figures (``raw_vs_calibrated.png`` is the paper's
            Figure 4) with the report.
    """
    sim = simulate(calibration_pioneer_paper(duration_s), seed=seed)
    rec = to_recording(sim)
    rec.streams["hexamite#pose"] = _pose3d_from_pose2d(rec.streams["hexamite#pose"])
    out = Path(output_dir) if output_dir is not None else None
    base = out if out is not None else Path()
    loaded = load_setup_text(SETUP, "calibration.yaml", base_dir=base)
    bound = bind_setup(loaded, rec, base / "calibration.yaml")
    t0 = time.perf_counter()
    result = apply_offset_shifts(calibrate(bound.series, bound.problem), bound.shifts_s)
    solve = time.perf_counter() - t0
    outcomes = []
    for name in ("optitrack", "hexamite"):
        s = result.sensors[name]
        truth = sim.sensors[name]
        t_true = np.array(truth.mounting.translation_m)
        d_t = np.abs(np.array(s.translation) - t_true)
        rot = math.nan
        if "rotation" in s.estimated:
            dR = so3_log(
                matrix_from_quat(truth.mounting.rotation_wxyz).T @ matrix_from_quat(s.rotation_wxyz)
            )
            rot = math.degrees(float(np.linalg.norm(dR)))
        outcomes.append(
            SensorOutcome(
                name,
                1e3 * abs(s.time_offset_s - truth.time_offset_s),
                1e3 * s.time_offset_std_s,
                (1e3 * float(d_t[0]), 1e3 * float(d_t[1]), 1e3 * float(d_t[2])),
                tuple(1e3 * float(x) for x in s.translation_std),  # type: ignore[arg-type]
                rot,
            )
        )
    files: list[Path] = []
    info = RunInfo(
        config="calibration.yaml (vind demo --calibration)",
        recording=rec.source,
        command=f"vind demo --calibration --duration-s {duration_s:g} --seed {seed}",
        elapsed_s=solve,
    )
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "calibration.yaml").write_text(SETUP, encoding="utf-8")
        files.append(out / "calibration.yaml")
        files.extend(write_result(result, bound, out / "result.yaml", info))
        if figure:
            mid = 0.5 * duration_s
            files.extend(write_report(result, bound, out / "report", info, (mid - 3, mid + 3)))
    return CalibrationDemoResult(
        duration_s,
        seed,
        tuple(outcomes),
        solve,
        result.warnings,
        tuple(files),
        result.report(),
    )
