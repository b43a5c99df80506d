"""The embedded scenarios: the design paper's experiment and calibration set-ups.

Figures (mountings, delays) are listed in docs/simulation.md; every sensor is a preset of
:mod:`vind.sim.sensors`, adjusted with :func:`dataclasses.replace`.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from vind.sim.recording import Scenario
from vind.sim.sensors import (
    Mounting,
    PoseSensor,
    SimulatedSensor,
    arduimu_v3,
    hexamite_hx19r,
    optitrack,
    optitrack_degraded,
    pioneer_odometry,
    xsens_mti30,
)
from vind.sim.trajectory import Trajectory, drone_path_3d, pioneer_lab_path

__all__ = [
    "calibration_imu_odom_beacon",
    "calibration_imu_two_pose",
    "calibration_pioneer_paper",
    "calibration_two_imus",
    "pioneer_paper_scenario",
]

#: Height of the Hexamite emitter above the floor on the Pioneer [m] (body origin at z = 0).
_EMITTER_Z_M = 0.45


def _pioneer(duration_s: float, seed: int) -> Trajectory:
    return pioneer_lab_path(duration_s, seed)


def _drone(duration_s: float, seed: int) -> Trajectory:
    return drone_path_3d(duration_s, seed)


def pioneer_paper_scenario(duration_s: float = 90.0, *, with_odometry: bool = False) -> Scenario:
    """The design paper's experiment: a Pioneer on a lab floor with two IMUs, the Hexamite
    ultrasound system, OptiTrack (ground truth, ``Pose3D``) and a degraded OptiTrack copy
    (``Pose2D``, σ = 0.5 m, 0.1 rad) for the filters.

    Streams: ``xsens`` and ``arduimu`` (100 Hz), ``hexamite`` (10 Hz ``Pose2D`` x, y, 30 ms
    late, a 5 s outage from mid-run when the run is ≥ 30 s long), ``optitrack`` (120 Hz) and
    ``optitrack_noisy`` (120 Hz); ``odom`` (10 Hz) with ``with_odometry``.
    """
    mid = 0.5 * duration_s
    outage = ((mid, mid + 5.0),) if duration_s >= 30.0 else ()
    sensors: list[SimulatedSensor[Any]] = [
        xsens_mti30("xsens", mounting=Mounting((0.0, 0.0, 0.25))),
        arduimu_v3("arduimu", delay_s=0.010, mounting=Mounting((-0.10, 0.05, 0.22))),
        replace(
            hexamite_hx19r(
                "hexamite",
                delay_s=0.030,
                mounting=Mounting((-0.05, 0.0, _EMITTER_Z_M)),
                trilateration_height_m=_EMITTER_Z_M,
            ),
            dropouts=outage,
        ),
        optitrack("optitrack"),
        optitrack_degraded("optitrack_noisy"),
    ]
    if with_odometry:
        sensors.append(pioneer_odometry("odom", delay_s=0.020))
    return Scenario(
        "pioneer_paper",
        duration_s,
        _pioneer,
        tuple(sensors),
        description="Pioneer on a lab floor: XSens + ArduIMU + Hexamite + OptiTrack (+ noisy)",
    )


def calibration_imu_two_pose(duration_s: float = 30.0) -> Scenario:
    """A 200 Hz IMU (the body frame, on the reference clock) and two 100 Hz pose sensors with
    delays of tens of ms and lever arms of tens of cm, on the 3D drone path.

    ``pose_a``: 25 ms late, at (0.12, −0.08, 0.05) m, rotated (yaw 10°, pitch −5°, roll 3°).
    ``pose_b``: 20 ms early (delay −0.020 s), at (−0.20, 0.10, −0.06) m, rotated (yaw 90°,
    roll 180°), its grid shifted by 3 ms; noisier (2 mm, 0.004 rad).
    """
    imu = xsens_mti30("imu", rate_hz=200.0)
    pose_a = replace(
        optitrack("pose_a", rate_hz=100.0, delay_s=0.025),
        mounting=Mounting.from_euler_zyx_deg((0.12, -0.08, 0.05), 10.0, -5.0, 3.0),
    )
    pose_b = PoseSensor(
        name="pose_b",
        rate_hz=100.0,
        delay_s=-0.020,
        phase_s=0.003,
        mounting=Mounting.from_euler_zyx_deg((-0.20, 0.10, -0.06), 90.0, 0.0, 180.0),
        position_sigma_m=(0.002, 0.002, 0.002),
        rotation_sigma_rad=(0.004, 0.004, 0.004),
    )
    return Scenario(
        "calibration_imu_two_pose",
        duration_s,
        _drone,
        (imu, pose_a, pose_b),
        truth_rate_hz=200.0,
        description="IMU + two delayed, offset pose sensors on a 3D path",
    )


def calibration_imu_odom_beacon(duration_s: float = 60.0) -> Scenario:
    """The Pioneer with an IMU, wheel odometry and the Hexamite beacons, for planar
    calibration (body frame = odometry frame, reference clock = the IMU's).

    ``imu``: XSens 100 Hz at (0.05, 0.02, 0.25) m, yaw 3°. ``odom``: 10 Hz, 40 ms late, scale
    errors +2 % / −3 %. ``hexamite``: 10 Hz, 60 ms late, emitter at (−0.15, 0.05, 0.45) m.
    """
    return Scenario(
        "calibration_imu_odom_beacon",
        duration_s,
        _pioneer,
        (
            xsens_mti30("imu", mounting=Mounting.from_euler_zyx_deg((0.05, 0.02, 0.25), 3.0)),
            pioneer_odometry("odom", delay_s=0.040),
            hexamite_hx19r(
                "hexamite",
                delay_s=0.060,
                mounting=Mounting((-0.15, 0.05, _EMITTER_Z_M)),
                trilateration_height_m=_EMITTER_Z_M,
            ),
        ),
        description="Pioneer: IMU + wheel odometry + ultrasound beacons",
    )


def calibration_two_imus(duration_s: float = 30.0) -> Scenario:
    """Two IMUs on the 3D drone path: ``imu0`` (XSens, 200 Hz, the body frame and reference
    clock) and ``imu1`` (ArduIMU, 100 Hz) at (0.15, 0.05, −0.03) m, rotated (yaw 90°, roll
    180°), 12 ms late."""
    return Scenario(
        "calibration_two_imus",
        duration_s,
        _drone,
        (
            xsens_mti30("imu0", rate_hz=200.0),
            arduimu_v3(
                "imu1",
                delay_s=0.012,
                mounting=Mounting.from_euler_zyx_deg((0.15, 0.05, -0.03), 90.0, 0.0, 180.0),
            ),
        ),
        truth_rate_hz=200.0,
        description="two IMUs, one offset, rotated and delayed, on a 3D path",
    )


def calibration_pioneer_paper(duration_s: float = 30.0) -> Scenario:
    """The design paper's calibration experiment (its Figure 4): the Pioneer with the XSens
    (100 Hz, the body frame and reference clock), the Hexamite ultrasound positions and the
    OptiTrack rigid body, both mounted with offsets and delays the calibration must find.

    ``optitrack``: 120 Hz, 15 ms late, at (0.10, −0.06, 0.32) m, rotated (yaw 12°, pitch 2°,
    roll −3°). ``hexamite``: 10 Hz (x, y of the emitter), 30 ms late, emitter at
    (−0.15, 0.05, 0.45) m (its height is the trilateration's, so only x and y are seen).
    """
    return Scenario(
        "calibration_pioneer_paper",
        duration_s,
        _pioneer,
        (
            xsens_mti30("xsens"),
            replace(
                optitrack("optitrack", delay_s=0.015),
                mounting=Mounting.from_euler_zyx_deg((0.10, -0.06, 0.32), 12.0, 2.0, -3.0),
            ),
            hexamite_hx19r(
                "hexamite",
                delay_s=0.030,
                mounting=Mounting((-0.15, 0.05, _EMITTER_Z_M)),
                trilateration_height_m=_EMITTER_Z_M,
            ),
        ),
        description="Pioneer: XSens + OptiTrack + Hexamite with unknown mountings and delays",
    )
