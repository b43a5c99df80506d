"""End-to-end calibration on simulated recordings with known extrinsics, delays and biases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vind.calibration import (
    CalibrationOptions,
    CalibrationProblem,
    CalibrationResult,
    InitialGuess,
    Modality,
    SensorSpec,
    StepInfo,
    calibrate,
)
from vind.calibration.io import series_from_messages
from vind.errors import CalibrationError
from vind.geometry import matrix_from_quat, so3_log
from vind.sim.recording import simulate
from vind.sim.scenarios import calibration_imu_two_pose

from ._simdata import Motion, Recording, TrueSensor, imu_two_pose, pose_and, pose_series

# the compiled kernels compile once per machine: keep these tests on one xdist worker
pytestmark = pytest.mark.xdist_group("calibration")

#: Accuracy the brief asks for on the 30 s IMU + two pose sensors recording.
MAX_DELAY_ERR_S = 0.5e-3
MAX_TRANSLATION_ERR_M = 3e-3
MAX_ROTATION_ERR_DEG = 0.1


def _errors(
    result: CalibrationResult, name: str, R: np.ndarray, t: np.ndarray, offset_s: float
) -> tuple[float, float, float]:
    s = result.sensors[name]
    dR = so3_log(R.T @ matrix_from_quat(s.rotation_wxyz))
    return (
        abs(s.time_offset_s - offset_s),
        float(np.linalg.norm(np.array(s.translation) - t)),
        math.degrees(float(np.linalg.norm(dR))),
    )


IMU_PROBLEM = {
    "gyro": SensorSpec(Modality.GYRO),
    "accel": SensorSpec(Modality.ACCEL, rigid_with="gyro"),
}


@pytest.mark.slow
def test_sim_scenario_imu_two_pose_30s() -> None:
    """vind.sim's calibration_imu_two_pose: 200 Hz IMU (body, reference clock) and two 100 Hz
    pose sensors 25 ms late / 20 ms early with lever arms of 10-25 cm."""
    rec = simulate(calibration_imu_two_pose(30.0), seed=0)
    series = {
        "gyro": series_from_messages(rec.streams["imu"], "gyro"),
        "accel": series_from_messages(rec.streams["imu"], "accel"),
        "pose_a": series_from_messages(rec.streams["pose_a"], "pose3d"),
        "pose_b": series_from_messages(rec.streams["pose_b"], "pose3d"),
    }
    problem = CalibrationProblem(
        "gyro",
        {
            **IMU_PROBLEM,
            "pose_a": SensorSpec(Modality.POSE3D),
            "pose_b": SensorSpec(Modality.POSE3D),
        },
    )
    stages: set[str] = set()
    result = calibrate(series, problem, progress=lambda s: stages.add(s.stage.split()[0]))
    assert stages == {"init", "cv", "final"}
    for name in ("pose_a", "pose_b"):
        truth = rec.sensors[name]
        d_tau, d_t, d_R = _errors(
            result,
            name,
            matrix_from_quat(truth.mounting.rotation_wxyz),
            np.array(truth.mounting.translation_m),
            truth.time_offset_s,
        )
        assert d_tau < MAX_DELAY_ERR_S, (name, d_tau)
        assert d_t < MAX_TRANSLATION_ERR_M, (name, d_t)
        assert d_R < MAX_ROTATION_ERR_DEG, (name, d_R)
        s = result.sensors[name]
        # the reported standard deviations are consistent with the errors (loosely: 6σ)
        assert d_tau < 6 * s.time_offset_std_s + 1e-5
        assert 0 < s.time_offset_std_s < 1e-3 and max(s.translation_std) < 1e-3
        assert s.residuals_after.whitened_rms == pytest.approx(1.0, abs=0.1)
        assert s.estimated == ("rotation", "translation", "time_offset")
    imu = rec.sensors["imu"].parameters
    np.testing.assert_allclose(result.sensors["gyro"].bias, imu["gyro_bias_rad_s"], atol=2e-4)
    np.testing.assert_allclose(result.sensors["accel"].bias, imu["accel_bias_m_s2"], atol=5e-3)
    assert result.sensors["gyro"].estimated == ("bias",)
    assert result.gravity_m_s2 is not None
    assert result.gravity_m_s2[2] == pytest.approx(-9.80665, abs=1e-3)
    # the model-selection curve: coarse to fine, the validation cost falls then flattens
    cv = result.cross_validation
    assert len(cv) >= 3
    assert [p.knot_spacing_s for p in cv] == sorted((p.knot_spacing_s for p in cv), reverse=True)
    assert cv[1].validation_cost < cv[0].validation_cost
    assert result.knot_spacing_s in [p.knot_spacing_s for p in cv]
    assert result.warnings == ()
    frag = result.to_config_fragment()
    assert set(frag) == {"sensors", "knot_spacing_s", "gravity_m_s2"}
    entry = frag["sensors"]["pose_b"]
    assert set(entry) == {"extrinsic", "time_offset_s"}
    assert len(entry["extrinsic"]["rotation_wxyz"]) == 4
    assert frag["sensors"]["gyro"]["biases"]["gyro_rad_s"] == list(result.sensors["gyro"].bias)


def test_large_delays_found_from_zero_initial_guess() -> None:
    """Delays of 0.3 s and 1.7 s (many samples) from no initial guess, by cross-correlation;
    the IMU is the body frame (the generator in _simdata.py, 15 s)."""
    rec = imu_two_pose(15.0, seed=5, mocap_offset_s=0.3, vio_offset_s=-1.7)
    problem = CalibrationProblem(
        "imu_gyro",
        {
            "imu_gyro": SensorSpec(Modality.GYRO),
            "imu_accel": SensorSpec(Modality.ACCEL, rigid_with="imu_gyro"),
            "mocap": SensorSpec(Modality.POSE3D),
            "vio": SensorSpec(Modality.POSE3D),
        },
        CalibrationOptions(knot_spacings_s=(0.1, 0.05)),
    )
    result = calibrate(rec.series, problem)
    for name in ("mocap", "vio"):
        tr = rec.truth[name]
        d_tau, d_t, d_R = _errors(result, name, tr.R, tr.translation, tr.time_offset_s)
        assert d_tau < MAX_DELAY_ERR_S and d_t < MAX_TRANSLATION_ERR_M
        assert d_R < MAX_ROTATION_ERR_DEG


@pytest.mark.parametrize(
    ("kind", "modality"), [("twist", Modality.TWIST), ("accel", Modality.ACCEL)]
)
def test_twist_only_and_accel_only_sensors(kind: str, modality: Modality) -> None:
    """A 100 Hz mocap (the body frame) and a wheel-odometry-like twist sensor (50 Hz) or a
    lone accelerometer (200 Hz, with bias): extrinsic, delay (30 ms) and bias."""
    rec = pose_and(kind, duration_s=20.0)
    problem = CalibrationProblem(
        "mocap",
        {"mocap": SensorSpec(Modality.POSE3D), kind: SensorSpec(modality)},
        CalibrationOptions(knot_spacings_s=(0.2, 0.1, 0.05)),
    )
    result = calibrate(rec.series, problem)
    tr = rec.truth[kind]
    d_tau, d_t, d_R = _errors(result, kind, tr.R, tr.translation, tr.time_offset_s)
    assert d_tau < MAX_DELAY_ERR_S, d_tau
    assert d_t < MAX_TRANSLATION_ERR_M, d_t
    assert d_R < MAX_ROTATION_ERR_DEG, d_R
    if kind == "accel":
        np.testing.assert_allclose(result.sensors[kind].bias, tr.bias, atol=1e-2)
    assert result.sensors["mocap"].estimated == ()


def test_degenerate_motion_is_reported() -> None:
    """Rotation about the vertical only: an accelerometer's lever arm along z is not
    observable (ω × (ω × t) and α × t do not depend on it); the calibration says so."""
    rng = np.random.default_rng(11)
    motion = Motion.random(rng)
    amp = motion.rot_amp.copy()
    amp[:, :2] = 0.0
    motion = Motion(
        motion.pos_amp, motion.pos_freq, motion.pos_phase, amp, motion.rot_freq, motion.rot_phase
    )
    from ._simdata import accel_series, extrinsic, stamps

    R, t = extrinsic((40.0, 0.0, 0.0), (0.1, 0.2, 0.15))
    acc = TrueSensor(t, R, 0.0, np.zeros(3))
    rec = Recording(
        {
            "mocap": pose_series(
                motion,
                TrueSensor(np.zeros(3), np.eye(3), 0.0),
                stamps(100.0, 0.5, 12.5, rng),
                1e-3,
                1e-3,
                rng,
            ),
            "acc": accel_series(motion, acc, stamps(100.0, 0.5, 12.5, rng), 0.02, rng),
        },
        {},
    )
    problem = CalibrationProblem(
        "mocap",
        {"mocap": SensorSpec(Modality.POSE3D), "acc": SensorSpec(Modality.ACCEL)},
        CalibrationOptions(knot_spacings_s=(0.1,)),
    )
    result = calibrate(rec.series, problem)
    text = "\n".join(result.warnings)
    assert "little rotation about body axis" in text
    assert "sensor 'acc': lever arm poorly observable" in text
    assert result.sensors["acc"].translation_std[2] > 0.01


def test_fixed_quantities_stay_fixed_and_errors_name_the_sensor() -> None:
    rec = pose_and("twist", duration_s=10.0, seed=4)
    tr = rec.truth["twist"]
    guess = InitialGuess(translation=tuple(float(x) for x in tr.translation))  # type: ignore[arg-type]
    problem = CalibrationProblem(
        "mocap",
        {
            "mocap": SensorSpec(Modality.POSE3D),
            "twist": SensorSpec(Modality.TWIST, estimate_translation=False, initial=guess),
        },
        CalibrationOptions(knot_spacings_s=(0.1,)),
    )
    steps: list[StepInfo] = []
    result = calibrate(rec.series, problem, progress=steps.append)
    s = result.sensors["twist"]
    assert s.translation == guess.translation and s.translation_std == (0.0, 0.0, 0.0)
    assert s.estimated == ("rotation", "time_offset")
    assert result.cross_validation == ()
    assert steps and all(np.isfinite(x.cost) for x in steps)
    text = result.report()
    assert "twist (twist; estimated: rotation, time_offset):" in text
    assert "time offset [s]" in text and "whitened RMS" in text
    assert result.iterations >= len([x for x in steps if x.stage.startswith("final")])
    with pytest.raises(CalibrationError, match="missing: twist"):
        calibrate({"mocap": rec.series["mocap"]}, problem)


def test_position_only_and_planar_odometry_like_twist() -> None:
    """A 20 Hz position sensor (GNSS-like: no rotation, its clock found from speeds) and a
    50 Hz twist that measures only vx, vy and the yaw rate (wheel odometry's components)."""
    from ._simdata import extrinsic, stamps, twist_series

    rng = np.random.default_rng(8)
    motion = Motion.random(rng)
    mocap = pose_series(
        motion,
        TrueSensor(np.zeros(3), np.eye(3), 0.0),
        stamps(100.0, 0.5, 20.5, rng),
        1e-3,
        np.radians(0.1),
        rng,
    )
    R, t = extrinsic((-30.0, 15.0, 160.0), (0.15, 0.22, -0.12))
    gnss = TrueSensor(t, R, 0.08)
    st = stamps(20.0, 0.5, 20.5, rng)
    tt = (st * 1e-9 + gnss.time_offset_s).astype(np.float64)
    p = motion.sensor_position(tt, gnss.translation) + rng.normal(0, 0.002, (tt.size, 3))
    from vind.calibration import SensorSeries

    odom_truth = TrueSensor(t, R, 0.03)
    odom = twist_series(motion, odom_truth, stamps(50.0, 0.5, 20.5, rng), 0.01, 0.005, rng)
    mask = np.zeros((len(odom), 6), dtype=bool)
    mask[:, [0, 1, 5]] = True
    series = {
        "mocap": mocap,
        "gnss": SensorSeries.build(st, p, np.eye(3) * 0.002**2),
        "odom": SensorSeries.build(odom.stamps_ns, odom.values, odom.covariance, mask),
    }
    problem = CalibrationProblem(
        "mocap",
        {
            "mocap": SensorSpec(Modality.POSE3D),
            "gnss": SensorSpec(Modality.POSITION),
            "odom": SensorSpec(Modality.TWIST),
        },
        CalibrationOptions(knot_spacings_s=(0.2, 0.1)),
    )
    result = calibrate(series, problem)
    assert result.sensors["gnss"].estimated == ("translation", "time_offset")
    d_tau, d_t, _ = _errors(result, "gnss", R, t, gnss.time_offset_s)
    assert d_tau < MAX_DELAY_ERR_S and d_t < MAX_TRANSLATION_ERR_M
    d_tau, d_t, d_R = _errors(result, "odom", R, t, odom_truth.time_offset_s)
    assert d_tau < MAX_DELAY_ERR_S and d_t < MAX_TRANSLATION_ERR_M
    assert d_R < MAX_ROTATION_ERR_DEG


@pytest.mark.slow
def test_sim_two_imus_without_any_pose_sensor() -> None:
    """vind.sim's calibration_two_imus: an Xsens (200 Hz, the body frame and clock) and an
    ArduIMU (100 Hz) 15 cm away, rotated (yaw 90°, roll 180°) and 12 ms late; no pose sensor.
    The trajectory comes from integrating the reference IMU; the reference's own biases are not
    observable then (it is said, and they stay fixed), the other IMU's biases are relative."""
    from vind.sim.scenarios import calibration_two_imus

    rec = simulate(calibration_two_imus(20.0), seed=1)
    series = {
        "g0": series_from_messages(rec.streams["imu0"], "gyro"),
        "a0": series_from_messages(rec.streams["imu0"], "accel"),
        "g1": series_from_messages(rec.streams["imu1"], "gyro"),
        "a1": series_from_messages(rec.streams["imu1"], "accel"),
    }
    problem = CalibrationProblem(
        "g0",
        {
            "g0": SensorSpec(Modality.GYRO),
            "a0": SensorSpec(Modality.ACCEL, rigid_with="g0"),
            "g1": SensorSpec(Modality.GYRO),
            "a1": SensorSpec(Modality.ACCEL, rigid_with="g1"),
        },
        CalibrationOptions(knot_spacings_s=(0.05,)),  # no cross-validation: not the point here,
    )
    result = calibrate(series, problem)
    truth = rec.sensors["imu1"]
    d_tau, d_t, d_R = _errors(
        result,
        "g1",
        matrix_from_quat(truth.mounting.rotation_wxyz),
        np.array(truth.mounting.translation_m),
        truth.time_offset_s,
    )
    assert d_tau < MAX_DELAY_ERR_S and d_t < MAX_TRANSLATION_ERR_M, (d_tau, d_t)
    assert d_R < MAX_ROTATION_ERR_DEG
    assert result.sensors["a1"].translation == result.sensors["g1"].translation
    assert result.sensors["g0"].estimated == () and result.sensors["g0"].bias == (0.0, 0.0, 0.0)
    assert sum("its bias is not observable" in w for w in result.warnings) == 2
    assert result.gravity_m_s2 == (0.0, 0.0, -9.80665)  # the world is gravity-aligned


def test_imu_and_a_position_sensor_only() -> None:
    """An IMU (the body frame) and a GNSS-like position sensor 0.2 s late: no pose sensor, so
    the trajectory comes from the IMU and is turned onto the position frame; the clock from
    the position's twice-differentiated |a - g| against the accelerometer's |f|."""
    from vind.calibration import SensorSeries

    rec = imu_two_pose(15.0, seed=3, mocap_offset_s=0.2)
    m = rec.series["mocap"]
    series = {
        "imu_gyro": rec.series["imu_gyro"],
        "imu_accel": rec.series["imu_accel"],
        "gnss": SensorSeries.build(m.stamps_ns, m.values[:, :3], m.covariance[:, :3, :3]),
    }
    problem = CalibrationProblem(
        "imu_gyro",
        {
            "imu_gyro": SensorSpec(Modality.GYRO),
            "imu_accel": SensorSpec(Modality.ACCEL, rigid_with="imu_gyro"),
            "gnss": SensorSpec(Modality.POSITION),
        },
        CalibrationOptions(knot_spacings_s=(0.05,)),  # no cross-validation: not the point here,
    )
    result = calibrate(series, problem)
    tr = rec.truth["mocap"]
    s = result.sensors["gnss"]
    assert abs(s.time_offset_s - tr.time_offset_s) < MAX_DELAY_ERR_S
    assert np.linalg.norm(np.array(s.translation) - tr.translation) < MAX_TRANSLATION_ERR_M
    np.testing.assert_allclose(
        result.sensors["imu_gyro"].bias, rec.truth["imu_gyro"].bias, atol=5e-4
    )
    assert result.warnings == ()


@pytest.mark.slow
def test_pose_sensor_in_its_own_world_frame() -> None:
    """pose_b of vind.sim's scenario reporting in its own frame (a VIO-like odometry frame
    1-2 m and 30° away from the motion-capture world): its T_world_reference is estimated
    with its extrinsic and delay."""
    import dataclasses

    from vind.sim.sensors import Mounting

    sc = calibration_imu_two_pose(20.0)
    frame = Mounting.from_euler_zyx_deg((1.0, -2.0, 0.3), 30.0, 5.0, -3.0)
    from vind.sim.sensors import PoseSensor

    sensors = tuple(
        dataclasses.replace(s, reference=frame)
        if isinstance(s, PoseSensor) and s.name == "pose_b"
        else s
        for s in sc.sensors
    )
    rec = simulate(dataclasses.replace(sc, sensors=sensors), seed=2)
    series = {
        "gyro": series_from_messages(rec.streams["imu"], "gyro"),
        "accel": series_from_messages(rec.streams["imu"], "accel"),
        "pose_a": series_from_messages(rec.streams["pose_a"], "pose3d"),
        "pose_b": series_from_messages(rec.streams["pose_b"], "pose3d"),
    }
    problem = CalibrationProblem(
        "gyro",
        {
            **IMU_PROBLEM,
            "pose_a": SensorSpec(Modality.POSE3D),
            "pose_b": SensorSpec(Modality.POSE3D, estimate_world_frame=True),
        },
        CalibrationOptions(knot_spacings_s=(0.05,)),  # no cross-validation: not the point here,
    )
    result = calibrate(series, problem)
    truth = rec.sensors["pose_b"]
    d_tau, d_t, d_R = _errors(
        result,
        "pose_b",
        matrix_from_quat(truth.mounting.rotation_wxyz),
        np.array(truth.mounting.translation_m),
        truth.time_offset_s,
    )
    assert d_tau < MAX_DELAY_ERR_S and d_t < MAX_TRANSLATION_ERR_M and d_R < MAX_ROTATION_ERR_DEG
    s = result.sensors["pose_b"]
    assert s.estimated[-1] == "world_frame"
    assert s.world_translation is not None and s.world_rotation_wxyz is not None
    np.testing.assert_allclose(s.world_translation, frame.translation_m, atol=2e-3)
    dRa = so3_log(matrix_from_quat(frame.rotation_wxyz).T @ matrix_from_quat(s.world_rotation_wxyz))
    assert math.degrees(float(np.linalg.norm(dRa))) < 0.05
    frag = result.to_config_fragment()["sensors"]["pose_b"]
    assert set(frag["world_frame"]) == {"translation", "rotation_wxyz"}
    assert "world_frame" not in result.to_config_fragment()["sensors"]["pose_a"]
