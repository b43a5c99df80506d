"""The calibration configuration of ``vind calibrate``: a valid file loads and binds to a
recording; every kind of mistake is one problem at the exact file:line:col, all reported at once.

Each case breaks ``BASE`` in one place; the marker ``@@`` in the edited text stands where the
problem must point (it is removed before loading).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from vind.apps.demo import to_recording
from vind.calibration import (
    CalibrationResult,
    CrossValidationPoint,
    Modality,
    ResidualStats,
    SensorCalibration,
    SplineTrajectory,
)
from vind.calibration.io import apply_offset_shifts, bind_setup, load_setup, load_setup_text
from vind.errors import ConfigError
from vind.interop import Recording
from vind.interop.asl_write import write_asl
from vind.sim import calibration_imu_two_pose, simulate

ROOT = Path(__file__).resolve().parents[4]

BASE = """\
version: 1
reference: imu
sensors:
  imu:
    modality: imu
    noise: {gyro_noise_density: 1.7e-4, accel_noise_density: 6.0e-4}
  pose_a:
    modality: pose3d
    noise: {std: [0.001, 0.001, 0.001, 0.002, 0.002, 0.002]}
    estimate: [rotation, translation, time_offset]
    initial: {time_offset_s: 0.0, time_offset_search_s: 0.5}
  pose_b:
    modality: pose3d
    stream: pose_b#pose
    noise: {std: [0.002, 0.002, 0.002, 0.004, 0.004, 0.004]}
options:
  knot_spacings_s: [0.1, 0.05]
  spline_order: 4
report:
  window_s: [2.0, 4.0]
"""


def _edit(changes: list[tuple[str, str]]) -> tuple[str, str]:
    """The edited text and the ``line:col`` of its ``@@`` marker."""
    text = BASE
    for old, new in changes:
        assert old in text, old
        text = text.replace(old, new, 1)
    i = text.index("@@")
    line = text.count("\n", 0, i) + 1
    col = i - (text.rfind("\n", 0, i) + 1) + 1
    return text.replace("@@", ""), f"{line}:{col}"


def _problems(text: str) -> list[str]:
    with pytest.raises(ConfigError) as info:
        load_setup_text(text, "calib.yaml")
    return info.value.problems


_POSE_A = "  pose_a:\n    modality: pose3d\n"
_POSE_A_NOISE = "    noise: {std: [0.001, 0.001, 0.001, 0.002, 0.002, 0.002]}\n"
_POSE_A_EST = "    estimate: [rotation, translation, time_offset]\n"
_POSE_A_INI = "    initial: {time_offset_s: 0.0, time_offset_search_s: 0.5}\n"
_IMU = "    modality: imu\n"
_IMU_NOISE = "    noise: {gyro_noise_density: 1.7e-4, accel_noise_density: 6.0e-4}\n"
_SPACINGS = "  knot_spacings_s: [0.1, 0.05]\n"
_SENSOR_B = "    stream: pose_b#pose\n"
_MODALITIES = "'imu', 'gyro', 'accel', 'pose3d', 'position' or 'twist'"

# (id, changes, key path, message)
CASES: list[tuple[str, list[tuple[str, str]], str, str]] = [
    (
        "unknown top-level option",
        [("options:\n", "@@optoins:\n")],
        "optoins",
        "unknown option, did you mean 'options'?",
    ),
    (
        "unknown sensor option",
        [(_SENSOR_B, "    @@steam: pose_b#pose\n")],
        "sensors.pose_b.steam",
        "unknown option, did you mean 'stream'?",
    ),
    (
        "wrong type",
        [(_SPACINGS, "  knot_spacings_s: [0.1, @@fast]\n")],
        "options.knot_spacings_s[1]",
        "expected a number, got 'fast'",
    ),
    (
        "quoted number is a string",
        [("  spline_order: 4\n", '  spline_order: @@"4"\n')],
        "options.spline_order",
        "expected an integer, got '4'",
    ),
    (
        "negative knot spacing",
        [(_SPACINGS, "  knot_spacings_s: [0.1, @@-0.05]\n")],
        "options.knot_spacings_s[1]",
        "expected a positive number, got -0.05",
    ),
    (
        "spline order out of range",
        [("  spline_order: 4\n", "  spline_order: @@7\n")],
        "options.spline_order",
        "expected an integer <= 6, got 7",
    ),
    (
        "unknown modality",
        [(_POSE_A, "  pose_a:\n    modality: @@pose\n")],
        "sensors.pose_a.modality",
        f"expected one of {_MODALITIES}, got 'pose', did you mean 'pose3d'?",
    ),
    (
        "missing modality",
        [(_POSE_A, "  @@pose_a:\n    stream: pose_a\n")],
        "sensors.pose_a.modality",
        "missing required option",
    ),
    (
        "unknown reference",
        [("reference: imu\n", "reference: @@imu0\n")],
        "reference",
        "expected one of the sensors (imu, pose_a, pose_b), got 'imu0', did you mean 'imu'?",
    ),
    (
        "unknown rigid_with",
        [(_SENSOR_B, _SENSOR_B + "    rigid_with: @@pose_c\n")],
        "sensors.pose_b.rigid_with",
        "expected one of the sensors (imu, pose_a, pose_b), got 'pose_c', did you mean 'pose_a'?",
    ),
    (
        "noise std of the wrong length",
        [(_POSE_A_NOISE, "    noise: {@@std: [0.001, 0.001, 0.001]}\n")],
        "sensors.pose_a.noise.std",
        "expected 6 standard deviations for a pose3d sensor, got 3",
    ),
    (
        "imu noise density without its pair",
        [(_IMU_NOISE, "    @@noise: {gyro_noise_density: 1.7e-4}\n")],
        "sensors.imu.noise",
        "missing accel_noise_density (expected with gyro_noise_density)",
    ),
    (
        "two noise forms",
        [(_POSE_A_NOISE, "    @@noise: {std: [1, 1, 1, 1, 1, 1], from_recording: true}\n")],
        "sensors.pose_a.noise",
        "expected one form of noise (from_recording, std, gyro_std_rad_s + accel_std_m_s2, "
        "gyro_noise_density + accel_noise_density, or sensor_yaml), got std and from_recording",
    ),
    (
        "not a unit quaternion",
        [(_POSE_A_INI, "    initial: {@@rotation_wxyz: [1.0, 0.2, 0.0, 0.0]}\n")],
        "sensors.pose_a.initial.rotation_wxyz",
        "expected a unit quaternion [w, x, y, z] (norm within 0.001 of 1), got [1.0, 0.2, 0.0, "
        "0.0] of norm 1.0198",
    ),
    (
        "unobservable quantity",
        [
            (_POSE_A, "  pose_a:\n    modality: position\n"),
            (_POSE_A_NOISE, "    noise: {std: [0.001, 0.001, 0.001]}\n"),
            (_POSE_A_EST, "    estimate: [@@rotation, translation, time_offset]\n"),
        ],
        "sensors.pose_a.estimate[0]",
        "expected one of 'time_offset', 'translation' or 'world_frame' for a position sensor (a "
        "position sensor cannot observe its rotation), got 'rotation'",
    ),
    (
        "unknown quantity",
        [(_POSE_A_EST, "    estimate: [rotation, @@lever_arm]\n")],
        "sensors.pose_a.estimate[1]",
        "expected one of 'rotation', 'translation', 'time_offset', 'bias' or 'world_frame', got "
        "'lever_arm'",
    ),
    (
        "the reference's clock estimated",
        [(_IMU, _IMU + "    estimate: [bias, @@time_offset]\n")],
        "sensors.imu.estimate[1]",
        "expected no rotation, translation or time_offset for the reference (it defines the "
        "body frame and the clock), got 'time_offset'",
    ),
    (
        "a reference that sees no rotation",
        [
            ("reference: imu\n", "reference: pose_c\n"),
            ("options:\n", "  pose_c:\n    modality: @@accel\noptions:\n"),
        ],
        "sensors.pose_c.modality",
        "expected a reference that sees rotation (imu, gyro, pose3d or twist), got 'accel'",
    ),
    (
        "empty time window",
        [("report:\n", "@@window_s: [30.0, 10.0]\nreport:\n")],
        "window_s",
        "expected [start, end] with start < end (s), got [30.0, 10.0]",
    ),
    (
        "a bias for a pose sensor",
        [(_POSE_A_INI, "    initial: {@@gyro_bias_rad_s: [0.0, 0.0, 0.0]}\n")],
        "sensors.pose_a.initial.gyro_bias_rad_s",
        "expected no gyro_bias_rad_s for a pose3d sensor (only imu, gyro), got one",
    ),
    (
        "a rigid_with cycle",
        [
            (_SENSOR_B, _SENSOR_B + "    rigid_with: @@pose_a\n"),
            (_POSE_A_NOISE, _POSE_A_NOISE + "    rigid_with: pose_b\n"),
        ],
        "sensors.pose_b.rigid_with",
        "expected no cycle of rigid_with, got pose_b -> pose_a -> pose_b",
    ),
    (
        "a duplicate key",
        [(_SENSOR_B, _SENSOR_B + "    @@stream: pose_b\n")],
        "sensors.pose_b.stream",
        "expected each key once in a mapping, got a duplicate key (first at line 14, column 5)",
    ),
]


@pytest.mark.parametrize(
    ("changes", "path", "message"),
    [c[1:] for c in CASES],
    ids=[c[0] for c in CASES],
)
def test_each_mistake_is_one_problem_at_its_position(
    changes: list[tuple[str, str]], path: str, message: str
) -> None:
    text, where = _edit(changes)
    problems = _problems(text)
    expected = f"calib.yaml:{where}: {path}: {message}"
    assert expected in problems, "\n".join(problems)
    # nothing else, except the cycle (reported from both ends)
    assert len(problems) == (2 if "cycle" in message else 1), "\n".join(problems)


MANY_MISTAKES = """\
version: 1
reference: imu0
optoins: {}
window_s: [30.0, 10.0]
sensors:
  imu:
    modality: imu
    noise: {gyro_noise_density: 1.7e-4}
  pose_a:
    modality: pose
    initial: {rotation_wxyz: [1.0, 0.1, 0.0, 0.0]}
  pose_b:
    modalty: pose3d
    rigid_with: pose_c
  beacon:
    modality: position
    estimate: [rotation, translation]
    noise: {std: [0.1, 0.1, big]}
options:
  knot_spacings_s: [0.1, -0.05]
  spline_order: 7
"""


def test_every_problem_is_reported_at_once() -> None:
    problems = _problems(MANY_MISTAKES)
    sensors = "(imu, pose_a, pose_b, beacon)"
    assert problems == [
        f"calib.yaml:2:12: reference: expected one of the sensors {sensors}, got 'imu0', did you "
        "mean 'imu'?",
        "calib.yaml:3:1: optoins: unknown option, did you mean 'options'?",
        "calib.yaml:4:1: window_s: expected [start, end] with start < end (s), got [30.0, 10.0]",
        "calib.yaml:8:5: sensors.imu.noise: missing accel_noise_density (expected with "
        "gyro_noise_density)",
        f"calib.yaml:10:15: sensors.pose_a.modality: expected one of {_MODALITIES}, got 'pose', "
        "did you mean 'pose3d'?",
        "calib.yaml:11:15: sensors.pose_a.initial.rotation_wxyz: expected a unit quaternion [w, "
        "x, y, z] (norm within 0.001 of 1), got [1.0, 0.1, 0.0, 0.0] of norm 1.00499",
        "calib.yaml:12:3: sensors.pose_b.modality: missing required option",
        "calib.yaml:13:5: sensors.pose_b.modalty: unknown option, did you mean 'modality'?",
        f"calib.yaml:14:17: sensors.pose_b.rigid_with: expected one of the sensors {sensors}, "
        "got 'pose_c', did you mean 'pose_a'?",
        "calib.yaml:17:16: sensors.beacon.estimate[0]: expected one of 'time_offset', "
        "'translation' or 'world_frame' for a position sensor (a position sensor cannot "
        "observe its rotation), got 'rotation'",
        "calib.yaml:18:29: sensors.beacon.noise.std[2]: expected a number, got 'big'",
        "calib.yaml:20:26: options.knot_spacings_s[1]: expected a positive number, got -0.05",
        "calib.yaml:21:17: options.spline_order: expected an integer <= 6, got 7",
    ]
    with pytest.raises(ConfigError, match=r"^13 problems in the calibration configuration:"):
        load_setup_text(MANY_MISTAKES, "calib.yaml")


def test_yaml_syntax_error_and_missing_file(tmp_path: Path) -> None:
    assert _problems("sensors: [\n") == [
        "calib.yaml:2:1: invalid YAML: while parsing a flow sequence (started at 1:10)"
    ] or _problems("sensors: [\n")[0].startswith("calib.yaml:2:1: invalid YAML")
    with pytest.raises(ConfigError, match=r"nope.yaml:1:1: expected an existing calibration"):
        load_setup(tmp_path / "nope.yaml")


def test_the_examples_are_valid() -> None:
    for name in ("calibration", "calibration_first_half", "calibration_second_half"):
        loaded = load_setup(ROOT / "examples" / "euroc" / f"{name}.yaml")
        assert loaded.setup.reference == "imu0"
        assert set(loaded.setup.sensors) == {"imu0", "vicon0"}
    first = load_setup(ROOT / "examples" / "euroc" / "calibration_first_half.yaml")
    assert first.setup.window_s == (0.0, 58.4)
    assert first.setup.sensors["vicon0"].initial.time_offset_search_s == 2.0


@pytest.fixture(scope="module")
def recording() -> Recording:
    return to_recording(simulate(calibration_imu_two_pose(8.0), seed=0))


def test_a_valid_setup_binds_to_a_recording(recording: Recording) -> None:
    loaded = load_setup_text(BASE.replace("  window_s: [2.0, 4.0]\n", "  window_s: [1.0, 3.0]\n"))
    bound = bind_setup(loaded, recording)
    p = bound.problem
    assert p.reference == "imu.gyro"
    assert set(p.sensors) == {"imu.gyro", "imu.accel", "pose_a", "pose_b"}
    assert p.sensors["imu.accel"].rigid_with == "imu.gyro"
    assert p.sensors["imu.accel"].modality is Modality.ACCEL
    assert bound.parts["imu"] == ("imu.gyro", "imu.accel")
    assert bound.streams == {
        "imu.gyro": "imu#gyro",
        "imu.accel": "imu#accel",
        "pose_a": "pose_a#pose",
        "pose_b": "pose_b#pose",
    }
    # noise densities at the measured rate (200 Hz): σ = density·√rate
    assert p.sensors["imu.gyro"].noise_std == pytest.approx((1.7e-4 * math.sqrt(200),) * 3, 1e-3)
    assert p.sensors["pose_a"].noise_std == (0.001, 0.001, 0.001, 0.002, 0.002, 0.002)
    # the reference is fixed; pose_b estimates everything observable; pose_a as listed
    assert not p.sensors["imu.gyro"].estimate_time_offset
    assert p.sensors["imu.gyro"].has_bias and p.sensors["imu.accel"].has_bias
    assert p.sensors["pose_a"].estimate_time_offset and p.sensors["pose_b"].estimate_rotation
    # pose_a searches 0 ± 0.5 s, pose_b (no guess) within 5 s: the widest window applies
    assert p.options.max_time_offset_s == 5.0 and p.options.init_time_offsets
    assert p.options.knot_spacings_s == (0.1, 0.05)
    assert len(bound.series["pose_a"]) == pytest.approx(800, abs=5)


def test_time_offset_search_around_a_guess_shifts_the_stamps(recording: Recording) -> None:
    text = BASE.replace(
        _POSE_A_INI, "    initial: {time_offset_s: 0.3, time_offset_search_s: 0.1}\n"
    )
    text = text.replace(_SENSOR_B, _SENSOR_B + "    initial: {time_offset_s: -0.02}\n")
    bound = bind_setup(load_setup_text(text), recording)
    raw = recording.streams["pose_a#pose"].stamps_ns
    assert bound.series["pose_a"].stamps_ns[0] == raw[0] + 300_000_000
    assert bound.shifts_s["pose_a"] == pytest.approx(0.3)
    # a guess without a search: the initial value, stamps untouched
    assert bound.shifts_s["pose_b"] == 0.0
    assert bound.problem.sensors["pose_b"].initial.time_offset_s == -0.02
    assert bound.problem.sensors["pose_a"].initial.time_offset_s is None
    assert bound.problem.options.max_time_offset_s == pytest.approx(0.1)


def test_binding_problems_point_into_the_file(recording: Recording, tmp_path: Path) -> None:
    text = BASE.replace(_SENSOR_B, "    stream: pose_c\n")
    text = text.replace(_IMU_NOISE, "    noise: {sensor_yaml: imu/sensor.yaml}\n")
    with pytest.raises(ConfigError) as info:
        bind_setup(load_setup_text(text, "calib.yaml"), recording, tmp_path)
    assert info.value.problems == [
        "calib.yaml:14:13: sensors.pose_b.stream: expected a stream of the recording (imu#accel, "
        "imu#gyro, pose_a#pose, pose_b#pose), got 'pose_c#pose', did you mean 'pose_b#pose'?",
    ]
    text = BASE.replace(_IMU_NOISE, "    noise: {sensor_yaml: imu/sensor.yaml}\n")
    with pytest.raises(ConfigError) as info:
        bind_setup(load_setup_text(text, "calib.yaml"), recording, tmp_path)
    (line,) = info.value.problems
    assert line.startswith(
        "calib.yaml:6:26: sensors.imu.noise.sensor_yaml: expected an existing sensor.yaml, got "
        "'imu/sensor.yaml' (looked at "
    )
    # an ASL folder: poses carry no covariance (noise from the recording is refused), the IMU's
    # sensor.yaml is found in the recording folder
    write_asl(recording, tmp_path / "asl")
    from vind.interop import open_recording

    asl = open_recording(tmp_path / "asl")
    text = BASE.replace(_POSE_A_NOISE, "").replace(
        _IMU_NOISE, "    noise: {sensor_yaml: imu/sensor.yaml}\n"
    )
    with pytest.raises(ConfigError) as info:
        bind_setup(load_setup_text(text, "calib.yaml"), asl, tmp_path / "asl")
    assert info.value.problems == [
        "calib.yaml:7:3: sensors.pose_a.noise: expected covariances in the stream 'pose_a#pose' "
        "(noise from_recording), got zero variances: give noise.std (or noise densities / "
        "sensor_yaml for an IMU)"
    ]
    text = BASE.replace(_IMU_NOISE, "    noise: {sensor_yaml: imu/sensor.yaml}\n")
    bound = bind_setup(load_setup_text(text), asl, tmp_path / "asl")
    sim_imu = simulate(calibration_imu_two_pose(1.0), seed=0).sensors["imu"].parameters
    expected = float(sim_imu["gyro_noise_density"]) * math.sqrt(200.0)
    assert bound.problem.sensors["imu.gyro"].noise_std == pytest.approx((expected,) * 3, 1e-3)
    assert bound.noise_notes["imu"] == "noise densities of imu/sensor.yaml"
    # a window outside the data
    text = BASE.replace("report:\n", "window_s: [100.0, 200.0]\nreport:\n")
    with pytest.raises(ConfigError, match=r"<string>:\d+:1: window_s: expected a window within"):
        bind_setup(load_setup_text(text), recording)


def test_apply_offset_shifts_adds_the_search_centre_back() -> None:
    stats = ResidualStats(1, (0.0,), (0.0,), 1.0)
    zero = (0.0, 0.0, 0.0)
    s = SensorCalibration("a", Modality.POSE3D, "a", zero, zero, (1.0, 0.0, 0.0, 0.0), zero,
                          0.01, 0.001, (), (), ("time_offset",), stats, stats)  # fmt: skip
    cv = CrossValidationPoint(0.1, 6, 1.0, 1.0, 1, {"a": {"time_offset_s": 0.02}})
    traj = SplineTrajectory.__new__(SplineTrajectory)  # never evaluated here
    res = CalibrationResult({"a": s}, "a", None, None, 0.1, (cv,), 1.0, 1.0, 1, 0.0, (), traj)
    out = apply_offset_shifts(res, {"a": 0.3})
    assert out.sensors["a"].time_offset_s == pytest.approx(0.31)
    assert out.cross_validation[0].calibration["a"]["time_offset_s"] == pytest.approx(0.32)
    assert apply_offset_shifts(res, {"a": 0.0}) is res
