"""The calibration configuration file's schema (``vind calibrate``): the sensors, each bound to
a recording stream, the reference, what to estimate, initial guesses, noise, solver and report
options. docs/calibration.md ("Using vind calibrate") shows a file; :mod:`.loading` reads one.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from annotated_types import Ge, Gt, Le
from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from vind.config.fields import fixed_length, non_empty
from vind.config.text import show

__all__ = [
    "OBSERVABLE",
    "STREAM_PARTS",
    "CalibrationSetup",
    "InitialSetup",
    "NoiseSetup",
    "OptionsSetup",
    "Quantity",
    "ReportSetup",
    "SensorSetup",
]

Number = Annotated[float, Field(strict=True)]
PositiveNumber = Annotated[float, Field(strict=True), Gt(0)]
NonNegativeNumber = Annotated[float, Field(strict=True), Ge(0)]
PositiveInt = Annotated[int, Field(strict=True), Gt(0)]
Bool = Annotated[bool, Field(strict=True)]
Text = Annotated[str, Field(strict=True)]

ModalityName = Literal["imu", "gyro", "accel", "pose3d", "position", "twist"]
Quantity = Literal["rotation", "translation", "time_offset", "bias", "world_frame"]

#: Stream suffix each modality reads (an imu reads two).
STREAM_PARTS: dict[str, tuple[str, ...]] = {
    "imu": ("gyro", "accel"),
    "gyro": ("gyro",),
    "accel": ("accel",),
    "pose3d": ("pose",),
    "position": ("pose",),
    "twist": ("twist",),
}


def _unit_quaternion(value: tuple[float, ...]) -> tuple[float, ...]:
    norm = math.sqrt(sum(c * c for c in value))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(
            f"expected a unit quaternion [w, x, y, z] (norm within 0.001 of 1), got "
            f"{show(list(value))} of norm {norm:.6g}"
        )
    return tuple(c / norm for c in value)


def _window(value: tuple[float, ...]) -> tuple[float, ...]:
    if len(value) != 2 or not value[0] < value[1]:
        raise ValueError(f"expected [start, end] with start < end (s), got {show(list(value))}")
    return value


Vector3 = Annotated[tuple[Number, ...], fixed_length(3)]
Quaternion = Annotated[tuple[Number, ...], fixed_length(4), AfterValidator(_unit_quaternion)]
PositiveVector = Annotated[tuple[PositiveNumber, ...], AfterValidator(non_empty)]
Window = Annotated[tuple[NonNegativeNumber, ...], AfterValidator(_window)]


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class NoiseSetup(_Model):
    """Measurement noise of a sensor, in one of these forms (exactly one)."""

    from_recording: Bool | None = Field(
        default=None,
        description="true: each message's own covariance (an ASL IMU's comes from its "
        "sensor.yaml); the default when no other form is given.",
    )
    std: PositiveVector | None = Field(
        default=None,
        description="Standard deviation per residual component: pose3d x y z (m) then rotation "
        "x y z (rad, sensor frame); position x y z; twist vx vy vz wx wy wz; gyro, accel: 3.",
    )
    gyro_std_rad_s: PositiveVector | None = Field(
        default=None, description="imu: gyro std per sample and axis (rad/s), with accel_std_m_s2."
    )
    accel_std_m_s2: PositiveVector | None = Field(
        default=None, description="imu: accel std per sample and axis (m/s²), with gyro_std_rad_s."
    )
    gyro_noise_density: PositiveNumber | None = Field(
        default=None,
        description="imu/gyro: white-noise density (rad/s/√Hz); std = density·√rate.",
    )
    accel_noise_density: PositiveNumber | None = Field(
        default=None, description="imu/accel: white-noise density (m/s²/√Hz)."
    )
    rate_hz: PositiveNumber | None = Field(
        default=None,
        description="Rate for the noise densities (Hz); null = measured from the stamps.",
    )
    sensor_yaml: Text | None = Field(
        default=None,
        description="imu/gyro/accel: an ASL sensor.yaml with rate_hz and the noise densities; "
        "relative to the recording folder (or to this file).",
    )


class InitialSetup(_Model):
    """Initial guesses (fixed values for quantities not estimated)."""

    translation: Vector3 | None = Field(
        default=None, description="Lever arm t of T_body_sensor (m); null = 0."
    )
    rotation_wxyz: Quaternion | None = Field(
        default=None, description="Rotation of T_body_sensor (w, x, y, z); null = from the data."
    )
    rotation_euler_zyx_deg: Vector3 | None = Field(
        default=None, description="The rotation as [yaw, pitch, roll] (deg), R = Rz Ry Rx."
    )
    time_offset_s: Number | None = Field(
        default=None,
        description="Added to the sensor's stamps to put them on the reference clock (s).",
    )
    time_offset_search_s: NonNegativeNumber | None = Field(
        default=None,
        description="Cross-correlate the clocks within time_offset_s ± this (s); 0 = start at "
        "time_offset_s. Default 5 s without time_offset_s, 0 with it. The widest window of all "
        "sensors applies to every searched sensor.",
    )
    gyro_bias_rad_s: Vector3 | None = Field(default=None, description="imu/gyro bias (rad/s).")
    accel_bias_m_s2: Vector3 | None = Field(default=None, description="imu/accel bias (m/s²).")
    twist_bias: Annotated[tuple[Number, ...], fixed_length(6)] | None = Field(
        default=None, description="twist bias: vx vy vz (m/s), wx wy wz (rad/s)."
    )
    world_translation: Vector3 | None = Field(
        default=None, description="world_frame: T_world_sensorframe translation (m)."
    )
    world_rotation_wxyz: Quaternion | None = Field(
        default=None, description="world_frame: T_world_sensorframe rotation (w, x, y, z)."
    )


class SensorSetup(_Model):
    """One sensor to calibrate."""

    modality: ModalityName = Field(
        description="What it measures: imu (gyro + accel, one frame and clock), gyro, accel, "
        "pose3d, position or twist."
    )
    stream: Text | None = Field(
        default=None,
        description="Recording stream: '<source>' (the part follows from the modality: "
        "#gyro/#accel, #pose, #twist) or '<source>#<part>'; null = the sensor's name.",
    )
    rigid_with: Text | None = Field(
        default=None, description="Another sensor whose frame and clock this one shares."
    )
    noise: NoiseSetup = Field(default=NoiseSetup(), description="Measurement noise.")
    estimate: tuple[Quantity, ...] | None = Field(
        default=None,
        description="What to estimate, of rotation, translation, time_offset, bias, world_frame; "
        "the others stay at their initial values. null = every observable quantity (not "
        "world_frame); the reference's extrinsic and clock are always fixed.",
    )
    initial: InitialSetup = Field(default=InitialSetup(), description="Initial guesses.")
    known_translation: tuple[Literal["x", "y", "z"], ...] = Field(
        default=(),
        description="Lever-arm components held at initial.translation (0 without it) while the "
        "others are estimated: e.g. [z], a sensor's height on a robot that only drives on a "
        "floor.",
    )
    bias_random_walk: PositiveVector | None = Field(
        default=None,
        description="A time-varying bias (gyro, accel, twist): its random-walk density, one or "
        "one per component (bias unit per √s); for an imu the gyro's and the accelerometer's "
        "are gyro_bias_random_walk / accel_bias_random_walk.",
    )
    gyro_bias_random_walk: PositiveNumber | None = Field(
        default=None, description="imu: a time-varying gyro bias, its density (rad/s/√s)."
    )
    accel_bias_random_walk: PositiveNumber | None = Field(
        default=None, description="imu: a time-varying accelerometer bias (m/s²/√s)."
    )
    bias_knot_spacing_s: PositiveNumber = Field(
        default=5.0, description="Knot spacing of a time-varying bias (s)."
    )


class OptionsSetup(_Model):
    """Solver and model-selection options (see CalibrationOptions)."""

    knot_spacings_s: PositiveVector = Field(
        default=(0.2, 0.1, 0.05, 0.025),
        description="Candidate knot spacings (s) for cross-validation; one value skips it.",
    )
    spline_order: Annotated[int, Field(strict=True), Ge(3), Le(6)] = Field(
        default=4, description="B-spline order (4 = cubic)."
    )
    cv_block_s: PositiveNumber | None = Field(default=None, description="CV block length (s).")
    cv_rel_tol: NonNegativeNumber = Field(default=0.02, description="CV improvement needed.")
    cv_exhaustive: Bool = Field(default=False, description="Evaluate every candidate spacing.")
    max_iterations: PositiveInt = Field(default=30, description="LM iterations of the final fit.")
    cv_max_iterations: PositiveInt = Field(default=12, description="LM iterations per CV fit.")
    rel_tolerance: PositiveNumber = Field(default=1e-7, description="Relative cost decrease.")
    cv_rel_tolerance: PositiveNumber = Field(default=1e-5, description="The same for CV fits.")
    cal_step_tolerance: PositiveNumber = Field(default=1e-5, description="Calibration step.")
    gravity_m_s2: PositiveNumber = Field(default=9.80665, description="Gravity magnitude.")
    estimate_gravity: Bool = Field(default=True, description="Estimate gravity's direction.")
    xcorr_dt_s: PositiveNumber = Field(default=0.005, description="Cross-correlation grid (s).")
    threads: PositiveInt = Field(default=2, description="Threads evaluating the sensors.")
    uncertainty: Literal["residuals", "fisher"] = Field(
        default="residuals",
        description="Standard deviations: scaled by the residuals (sandwich), or the Fisher "
        "figure of the configured noise.",
    )
    warn_rotation_std_deg: PositiveNumber = Field(default=0.5, description="Warning limit.")
    warn_translation_std_m: PositiveNumber = Field(default=0.01, description="Warning limit.")
    warn_time_offset_std_s: PositiveNumber = Field(default=0.002, description="Warning limit.")
    warn_rotation_rate_rad_s: PositiveNumber = Field(default=0.1, description="Warning limit.")
    warn_gyro_bias_std_rad_s: PositiveNumber = Field(default=0.005, description="Warning limit.")
    warn_accel_bias_std_m_s2: PositiveNumber = Field(default=0.05, description="Warning limit.")


class ReportSetup(_Model):
    """What the report (--report) shows."""

    window_s: Window | None = Field(
        default=None,
        description="Time window of raw_vs_calibrated.png, s from the reference's first sample "
        "in the data used (the start of window_s); null = 5 s in the middle.",
    )


class CalibrationSetup(_Model):
    """A calibration configuration file (validated; positions are kept by load_setup)."""

    version: Literal[1] = Field(default=1, description="Schema version (only 1).")
    reference: Text = Field(
        description="The sensor that defines the body frame and the reference clock."
    )
    window_s: Window | None = Field(
        default=None,
        description="Part of the recording to use: [start, end], s from the reference's first "
        "sample; null = all of it.",
    )
    sensors: dict[Text, SensorSetup] = Field(description="The sensors, by name.")
    options: OptionsSetup = Field(default=OptionsSetup(), description="Solver options.")
    report: ReportSetup = Field(default=ReportSetup(), description="Report options.")


# --- loading ----------------------------------------------------------------------------------


#: What each modality can estimate.
OBSERVABLE: dict[str, frozenset[str]] = {
    "imu": frozenset({"rotation", "translation", "time_offset", "bias"}),
    "gyro": frozenset({"rotation", "time_offset", "bias"}),
    "accel": frozenset({"rotation", "translation", "time_offset", "bias"}),
    "pose3d": frozenset({"rotation", "translation", "time_offset", "world_frame"}),
    "position": frozenset({"translation", "time_offset", "world_frame"}),
    "twist": frozenset({"rotation", "translation", "time_offset", "bias"}),
}
