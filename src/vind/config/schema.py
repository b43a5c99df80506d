"""The configuration schema: frozen, validated pydantic models.

A Vind configuration file has two parts: the **topology** (which sensors exist, what they
publish, on which host and node, and which filters consume them) and the **parameters** of each
sensor and filter. :class:`VindConfig` is the root. Every option carries a one-line doc
(``description``) and a default where one makes sense; :func:`vind.config.describe_options`
lists them all from these models.

The models check what one option can check on its own (types, ranges, lengths, "exactly one of").
Checks that relate several options (topology against parameters, masks against message types,
matrix sizes against motion models, ...) live in :mod:`vind.config.checks` and run when a
:class:`VindConfig` is built, so that no inconsistent configuration object can exist.

The system-wide sections (directory, transport, security, hosts) are in
:mod:`vind.config.system`, the strict scalar types and patterns in :mod:`vind.config.fields`.

Units are SI and carried by the option names (``rate_hz``, ``timeout_s``, ``gravity_m_s2``);
angles in configuration files are in degrees only where the name says ``_deg``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from annotated_types import Gt, Le
from pydantic import (
    AfterValidator,
    BeforeValidator,
    Field,
    SerializerFunctionWrapHandler,
    Strict,
    ValidationInfo,
    model_serializer,
    model_validator,
)

from vind.config.checks import LOCALHOST, Parts, cross_check
from vind.config.fields import (
    QUATERNION_REJECT_TOL,
    BeaconName,
    Bool,
    ConfigModel,
    DriverKind,
    FilterKind,
    FrameName,
    HostName,
    Matrix,
    Name,
    NonNegativeNumber,
    NonNegativeVector,
    Number,
    PositiveNumber,
    ProducerKind,
    Role,
    SensorMessageType,
    Text,
    TopicName,
    Vector,
    Vector3,
    Vector4,
    as_tuple,
    freeze_any,
)
from vind.config.frozen import FrozenDict
from vind.config.layouts import MotionModelKind
from vind.config.system import (
    DirectoryConfig,
    HostConfig,
    SecurityConfig,
    SystemConfig,
    TransportConfig,
)
from vind.config.text import dotted, show
from vind.geometry import matrix_from_quat, quat_from_euler_zyx

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from vind.config.views import Filter, NodeSpec, Sensor


__all__ = [
    "CovarianceSpec",
    "DriverConfig",
    "Extrinsic",
    "FilterParams",
    "FilterTopology",
    "Frames",
    "HeadingOffset",
    "ImuNoise",
    "Parameters",
    "ProducerOptions",
    "RangeModel",
    "SensorParams",
    "SensorTopology",
    "Topology",
    "UkfParams",
    "VindConfig",
]


# ---------------------------------------------------------------------------------------------
# topology


class SensorTopology(ConfigModel):
    """Where a sensor lives and who consumes its messages."""

    message: SensorMessageType = Field(
        description="Message type it publishes (imu = <topic>/gyro Twist3D + <topic>/accel "
        "Accel3D), or Range: ranges to beacons, fused from a recording.",
        json_schema_extra={"example": "imu"},
    )
    topic: TopicName | None = Field(
        default=None, description="Topic it publishes on; null = the sensor's name."
    )
    host: HostName = Field(
        default=LOCALHOST,
        description="Host its driver runs on (declared under hosts, or localhost).",
    )
    node: Name | None = Field(
        default=None, description="Node (process) running its driver; null = the sensor's name."
    )
    consumers: FrozenDict[Name, Role] = Field(
        default=FrozenDict(),
        description="Filter name -> role: input (drives the prediction) or measurement (update).",
        json_schema_extra={"key": "filter", "example": {"ekf": "input"}},
    )
    producer: ProducerKind = Field(
        default="none",
        description="Producer in the sensor node turning raw data into a pose: none, "
        "trilateration (ranges to beacons), gnss (lat/lon/alt to local), mahony or attitude "
        "(an IMU's gyro and accelerometer to orientation: Mahony's observer or Vind's "
        "attitude filter).",
    )


class FilterTopology(ConfigModel):
    """Where a filter lives."""

    host: HostName = Field(default=LOCALHOST, description="Host the filter runs on.")
    node: Name | None = Field(
        default=None, description="Node (process) running the filter; null = the filter's name."
    )
    topic: TopicName | None = Field(
        default=None, description="Topic its estimates are published on; null = the filter's name."
    )


class Topology(ConfigModel):
    """Part one of a configuration: the sensors, the filters and how they connect."""

    sensors: FrozenDict[Name, SensorTopology] = Field(
        description="Every sensor, by name.",
        json_schema_extra={"key": "sensor", "example_key": "imu0"},
    )
    filters: FrozenDict[Name, FilterTopology] = Field(
        default=FrozenDict(),
        description="Every filter, by name.",
        json_schema_extra={"key": "filter", "example_key": "ekf"},
    )


# ---------------------------------------------------------------------------------------------
# parameters


class DriverConfig(ConfigModel):
    """The program that produces a sensor's data."""

    kind: DriverKind = Field(
        description="Driver kind: a registered kind (sim, replay, or one an installed package "
        "declares in the entry point group vind.drivers), or module:callable naming a "
        "DriverSpec or a driver factory.",
        json_schema_extra={"example": "sim"},
    )
    options: Annotated[FrozenDict[Text, Any], AfterValidator(freeze_any)] = Field(
        default=FrozenDict(),
        description="Driver options, free-form; the driver validates them when it starts.",
        json_schema_extra={"key": "option", "example": {"seed": 1}},
    )


class CovarianceSpec(ConfigModel):
    """A covariance matrix given in one of four forms (exactly one)."""

    std: NonNegativeVector | None = Field(
        default=None, description="Standard deviations; the matrix is diag(std²)."
    )
    diagonal: NonNegativeVector | None = Field(
        default=None, description="Variances on the diagonal."
    )
    covariance: Matrix | None = Field(
        default=None, description="Full symmetric positive semi-definite matrix (list of rows)."
    )
    scalar_identity: NonNegativeNumber | None = Field(
        default=None, description="One variance for every component: the matrix is value·I."
    )

    @model_validator(mode="after")
    def _exactly_one(self) -> CovarianceSpec:
        given = [name for name in _COV_FORMS if getattr(self, name) is not None]
        if len(given) != 1:
            got = " and ".join(given) if given else "none"
            raise ValueError(f"expected exactly one of {', '.join(_COV_FORMS)}, got {got}")
        return self

    @model_serializer(mode="wrap")
    def _only_the_given_form(self, handler: SerializerFunctionWrapHandler) -> Any:
        data = handler(self)
        if isinstance(data, dict):
            return {k: v for k, v in data.items() if v is not None}
        return data  # pragma: no cover - models always serialise to a dict

    @property
    def form(self) -> str:
        """Which form is given: std, diagonal, covariance or scalar_identity."""
        return next(name for name in _COV_FORMS if getattr(self, name) is not None)

    @property
    def size(self) -> int | None:
        """Matrix size, or ``None`` for ``scalar_identity`` (fits any size)."""
        if self.std is not None:
            return len(self.std)
        if self.diagonal is not None:
            return len(self.diagonal)
        if self.covariance is not None:
            return len(self.covariance)
        return None

    def matrix(self, n: int | None = None) -> NDArray[np.float64]:
        """The ``n × n`` covariance matrix (``n`` needed only for ``scalar_identity``).

        Raises:
            ValueError: ``n`` disagrees with the given size, or is missing for scalar_identity.
        """
        size = self.size
        if size is None:
            if n is None:
                raise ValueError("scalar_identity needs the matrix size n")
            assert self.scalar_identity is not None
            return np.eye(n) * self.scalar_identity
        if n is not None and n != size:
            raise ValueError(f"expected a {n}x{n} covariance, got {size}x{size}")
        if self.std is not None:
            return np.diag(np.square(np.asarray(self.std, dtype=np.float64)))
        if self.diagonal is not None:
            return np.diag(np.asarray(self.diagonal, dtype=np.float64))
        return np.array(self.covariance, dtype=np.float64)


_COV_FORMS = ("std", "diagonal", "covariance", "scalar_identity")


def _check_quaternion(value: tuple[float, ...]) -> tuple[float, ...]:
    norm = math.sqrt(sum(c * c for c in value))
    if abs(norm - 1.0) > QUATERNION_REJECT_TOL:
        raise ValueError(
            f"expected a unit quaternion [w, x, y, z] (norm within {QUATERNION_REJECT_TOL:g} of "
            f"1), got {show(list(value))} of norm {norm:.6g}"
        )
    if abs(norm - 1.0) > 1e-12:
        value = tuple(c / norm for c in value)
    return value


class Extrinsic(ConfigModel):
    """Pose of the sensor frame in the body frame: p_body = R p_sensor + t."""

    translation: Vector3 = Field(
        default=(0.0, 0.0, 0.0), description="t: sensor origin in the body frame [x, y, z] (m)."
    )
    rotation_wxyz: Annotated[Vector4, AfterValidator(_check_quaternion)] | None = Field(
        default=None,
        description="R as a unit quaternion [w, x, y, z] (normalised if within 1e-3 of unit).",
    )
    rotation_euler_zyx_deg: Vector3 | None = Field(
        default=None,
        description="R as intrinsic z-y-x Euler angles [yaw, pitch, roll] (deg); null = identity.",
    )

    @model_validator(mode="after")
    def _one_rotation(self) -> Extrinsic:
        if self.rotation_wxyz is not None and self.rotation_euler_zyx_deg is not None:
            raise ValueError(
                "expected at most one of rotation_wxyz, rotation_euler_zyx_deg, got both"
            )
        return self

    @property
    def q_wxyz(self) -> tuple[float, float, float, float]:
        """The rotation as a unit quaternion (w, x, y, z); identity by default."""
        if self.rotation_wxyz is not None:
            w, x, y, z = self.rotation_wxyz
            return (w, x, y, z)
        if self.rotation_euler_zyx_deg is not None:
            yaw, pitch, roll = map(math.radians, self.rotation_euler_zyx_deg)
            w, x, y, z = (float(c) for c in quat_from_euler_zyx(yaw, pitch, roll))
            return (w, x, y, z)
        return (1.0, 0.0, 0.0, 0.0)

    def rotation_matrix(self) -> NDArray[np.float64]:
        """R (3×3): rotates sensor-frame vectors into the body frame."""
        return matrix_from_quat(self.q_wxyz)

    def translation_vector(self) -> NDArray[np.float64]:
        """t (3,): the sensor origin in the body frame (m)."""
        return np.array(self.translation, dtype=np.float64)

    def T_body_sensor(self) -> NDArray[np.float64]:
        """The 4×4 homogeneous transform mapping sensor-frame points to the body frame."""
        T = np.eye(4)
        T[:3, :3] = self.rotation_matrix()
        T[:3, 3] = self.translation
        return T

    @property
    def is_identity(self) -> bool:
        """True when the sensor frame is the body frame."""
        return self.translation == (0.0, 0.0, 0.0) and self.q_wxyz == (1.0, 0.0, 0.0, 0.0)


class ImuNoise(ConfigModel):
    """Continuous-time IMU noise (datasheet or Allan-variance values)."""

    gyro_noise_density: PositiveNumber = Field(
        description="Gyro white noise density (rad/s/√Hz); std per sample = value·√rate_hz.",
        json_schema_extra={"example": 1.7e-4},
    )
    accel_noise_density: PositiveNumber = Field(
        description="Accelerometer white noise density (m/s²/√Hz).",
        json_schema_extra={"example": 2.0e-3},
    )
    gyro_random_walk: NonNegativeNumber = Field(
        default=0.0, description="Gyro bias random walk (rad/s²/√Hz)."
    )
    accel_random_walk: NonNegativeNumber = Field(
        default=0.0, description="Accelerometer bias random walk (m/s³/√Hz)."
    )


def _check_datum(value: tuple[float, ...]) -> tuple[float, ...]:
    lat, lon, _alt = value
    if not -90.0 <= lat <= 90.0 or not -180.0 <= lon <= 180.0:
        raise ValueError(
            "expected [latitude (deg, -90..90), longitude (deg, -180..180), altitude (m)], "
            f"got {show(list(value))}"
        )
    return value


class ProducerOptions(ConfigModel):
    """Options of the measurement producer running in the sensor node."""

    beacons: FrozenDict[BeaconName, Vector] | None = Field(
        default=None,
        description="trilateration: beacon name -> position [x, y] or [x, y, z] in the world "
        "frame (m); Range sensors: beacon id -> position (replaces the recording's beacons).",
        json_schema_extra={"key": "beacon"},
    )
    datum: Annotated[Vector3, AfterValidator(_check_datum)] | None = Field(
        default=None,
        description="gnss: origin of the local frame [latitude deg, longitude deg, altitude m]; "
        "absent: the first valid fix.",
    )
    kp: NonNegativeNumber | None = Field(
        default=None, description="mahony: proportional gain k_P (1/s); absent: 1.0."
    )
    ki: NonNegativeNumber | None = Field(
        default=None, description="mahony: integral gain k_I (1/s^2); absent: 0.3."
    )
    tau_acc_s: PositiveNumber | None = Field(
        default=None,
        description="attitude: accelerometer low-pass time constant (s); absent: the filter's "
        "default (tuned on BROAD).",
    )
    gyro_noise_density: PositiveNumber | None = Field(
        default=None,
        description="mahony, attitude: gyro white noise (rad/s/sqrt(Hz)) for the published "
        "covariance; absent: the sensor's imu.gyro_noise_density, else 1e-3.",
    )
    gyro_bias_sigma_rad_s: NonNegativeNumber | None = Field(
        default=None,
        description="mahony, attitude: uncertainty of the gyro bias about the vertical (rad/s), "
        "which makes the heading's variance grow; absent: 1e-3.",
    )
    initial_yaw_rad: Number | None = Field(
        default=None,
        description="mahony, attitude: the heading at the first sample in the filter's world "
        "frame (rad); absent: 0.",
    )


class HeadingOffset(ConfigModel):
    """The heading reference of a pose sensor's orientation, as a turn about z from the
    filter's world frame (navsat_transform's ``yaw_offset`` plus ``magnetic_declination``).

    An AHRS referenced to magnetic north (or to wherever it was switched on) reads its yaw
    against that reference; a filter whose world is ENU (a GNSS-fused one) needs the turn
    between the two. Given (``yaw_deg``), it is applied; with ``estimate`` it becomes a filter
    state (``<sensor>.yaw_offset``, starting at ``yaw_deg`` with ``sigma_deg``), learned from
    the sensors that fix the heading in the world (a GNSS track).
    """

    @property
    def total_deg(self) -> float:
        """The whole turn: ``yaw_deg`` plus ``magnetic_declination_deg``."""
        return float(self.yaw_deg) + float(self.magnetic_declination_deg)

    yaw_deg: Number = Field(
        default=0.0,
        description="Turn (deg, about z, counter-clockwise) from the filter's world to the "
        "sensor's heading reference (world yaw = sensor yaw + yaw_deg + "
        "magnetic_declination_deg, navsat_transform's yaw_offset); the initial value when "
        "estimate is true.",
    )
    magnetic_declination_deg: Number = Field(
        default=0.0,
        description="Magnetic declination (deg, east positive) of a sensor referenced to "
        "magnetic north, added to yaw_deg as navsat_transform adds its "
        "magnetic_declination_radians.",
    )
    estimate: Bool = Field(
        default=False, description="Estimate the offset online as a filter state."
    )
    sigma_deg: PositiveNumber = Field(
        default=180.0,
        description="Initial sigma (deg) of the estimated offset (the default: unknown).",
    )
    random_walk_deg: NonNegativeNumber = Field(
        default=0.0,
        description="Random-walk density (deg/sqrt(s)) of the estimated offset (0: a constant).",
    )


class RangeModel(ConfigModel):
    """How a Range sensor's readings relate to the true distance: r = scale · d + bias_m.

    Fixed (the default), a reading is corrected to (r − bias_m) / scale before fusion. With
    ``estimate_scale`` / ``estimate_bias`` the scale and bias become states of the filter
    (appended to the motion model's, named ``<sensor>.range_scale`` and
    ``<sensor>.range_bias_m``), starting at ``scale`` / ``bias_m`` with the given sigmas and
    following a random walk, and the raw readings are fused with h = scale · d + bias.
    """

    scale: PositiveNumber = Field(
        default=1.0,
        description="Range scale: a reading r is corrected to (r - bias_m) / scale before fusion; "
        "the initial value of the scale state when estimate_scale is true.",
    )
    bias_m: Number = Field(
        default=0.0,
        description="Range bias (m) subtracted from each reading; the initial value of the bias "
        "state when estimate_bias is true.",
    )
    height_difference_m: Number = Field(
        default=0.0,
        description="Height of the beacons above the antenna (m) for beacons given in the plane "
        "([x, y], and a recording's planar beacons); the range is the 3D distance.",
    )
    estimate_scale: Bool = Field(
        default=False,
        description="Estimate the range scale online as a filter state (initial value scale).",
    )
    estimate_bias: Bool = Field(
        default=False,
        description="Estimate the range bias online as a filter state (initial value bias_m).",
    )
    scale_sigma: PositiveNumber = Field(
        default=0.1,
        description="Initial standard deviation of the estimated scale (0.1 = 10 %).",
    )
    bias_sigma_m: PositiveNumber = Field(
        default=0.5, description="Initial standard deviation of the estimated bias (m)."
    )
    scale_random_walk: NonNegativeNumber = Field(
        default=0.0,
        description="Random-walk density of the estimated scale (1/sqrt(s)); 0 = a constant.",
    )
    bias_random_walk_m: NonNegativeNumber = Field(
        default=0.0,
        description="Random-walk density of the estimated bias (m/sqrt(s)); 0 = a constant.",
    )
    robust: Literal["none", "huber"] = Field(
        default="none",
        description="What the sensor's mahalanobis_threshold does to a range beyond it: none = "
        "reject it, huber = fuse it down-weighted (R inflated so that its innovation "
        "covariance grows by sqrt(NIS / threshold)); huber needs mahalanobis_threshold.",
    )

    @property
    def estimated(self) -> bool:
        """True if the scale or the bias is a filter state."""
        return self.estimate_scale or self.estimate_bias


class SensorParams(ConfigModel):
    """Part two, per sensor: rate, driver, noise, geometry, timing and processing options."""

    rate_hz: PositiveNumber = Field(
        description="Nominal publishing rate (Hz).", json_schema_extra={"example": 100}
    )
    driver: DriverConfig = Field(description="Which driver produces the data.")
    noise: CovarianceSpec | None = Field(
        default=None,
        description="Measurement noise in the covariance order of the message, or of the mask's "
        "components; required unless message is imu and imu noise densities are given, or "
        "use_message_covariance is true.",
        json_schema_extra={"example": {"std": [0.01, 0.05, 0.05]}},
    )
    mask: tuple[Text, ...] | None = Field(
        default=None,
        description="Components used, by name (see the component tables); null = all.",
        json_schema_extra={"example": ["yaw_rate", "ax", "ay"]},
    )
    extrinsic: Extrinsic = Field(
        default=Extrinsic(), description="Pose of the sensor frame in the body frame."
    )
    time_offset_s: Number = Field(
        default=0.0, description="Added to the sensor's stamps (s): t_true = t_stamp + offset."
    )
    timeout_s: PositiveNumber = Field(
        default=1.0, description="Silence after which the sensor is reported stale (s)."
    )
    mahalanobis_threshold: PositiveNumber | None = Field(
        default=None,
        description="Reject updates whose normalised innovation squared exceeds this; null = "
        "no gating.",
    )
    differential: Bool = Field(
        default=False, description="Pose sensors: use differences of consecutive poses (velocity)."
    )
    relative: Bool = Field(
        default=False, description="Pose sensors: use poses relative to the first reading."
    )
    remove_gravity: Bool = Field(
        default=False, description="Accel/imu sensors: subtract gravity from the readings."
    )
    use_message_covariance: Bool = Field(
        default=False,
        description="Fuse each message with its own covariance instead of `noise` (as "
        "robot_localization does); zero variances are raised to 1e-9.",
    )
    imu: ImuNoise | None = Field(
        default=None, description="Noise densities of an imu sensor (message: imu only)."
    )
    producer_options: ProducerOptions | None = Field(
        default=None,
        description="Options of the producer named in the topology (and a Range sensor's beacons).",
    )
    range_model: RangeModel | None = Field(
        default=None,
        description="Range sensors: scale and bias of the readings, beacon height; null = "
        "ranges taken as they are.",
    )
    heading_offset: HeadingOffset | None = Field(
        default=None,
        description="Pose sensors: the turn about z from the filter's world to the heading "
        "reference of the orientation they read, fixed or estimated; null = the same frame.",
    )

    @model_validator(mode="after")
    def _differential_or_relative(self) -> SensorParams:
        if self.differential and self.relative:
            raise ValueError("expected at most one of differential, relative, got both true")
        if (
            self.range_model is not None
            and self.range_model.robust == "huber"
            and self.mahalanobis_threshold is None
        ):
            raise ValueError(
                "range_model.robust: huber down-weights the ranges beyond "
                "mahalanobis_threshold: give mahalanobis_threshold (e.g. 9.0), or robust: none"
            )
        return self


class Frames(ConfigModel):
    """Frame names of the estimate (as in REP 105)."""

    world: FrameName = Field(default="odom", description="Fixed frame the pose is expressed in.")
    body: FrameName = Field(default="base_link", description="Frame attached to the robot body.")

    @model_validator(mode="after")
    def _distinct(self) -> Frames:
        if self.world == self.body:
            raise ValueError(f"expected different world and body frames, got {self.world!r} twice")
        return self


class UkfParams(ConfigModel):
    """Unscented transform parameters (type ukf)."""

    alpha: Annotated[float, Strict(), Gt(0), Le(1)] = Field(
        default=1e-3, description="Spread of the sigma points, in (0, 1]."
    )
    beta: NonNegativeNumber = Field(
        default=2.0, description="Prior knowledge of the distribution (2 is optimal for Gaussians)."
    )
    kappa: Number = Field(default=0.0, description="Secondary scaling parameter.")


class ValueLimits(ConfigModel):
    """Plausibility bounds on what a filter takes: a measured value beyond its bound (by unit)
    is rejected as ``implausible`` before it reaches the filter, so one finite outlier (1e300)
    cannot make the belief non-finite or wrong for good."""

    position_m: PositiveNumber = Field(
        default=1e7, description="Largest |position| or |range| (m) of a message."
    )
    angle_rad: PositiveNumber = Field(default=1e3, description="Largest |angle| (rad).")
    velocity_m_s: PositiveNumber = Field(default=1e4, description="Largest |velocity| (m/s).")
    angular_rate_rad_s: PositiveNumber = Field(
        default=1e3, description="Largest |angular rate| (rad/s)."
    )
    accel_m_s2: PositiveNumber = Field(default=1e4, description="Largest |acceleration| (m/s²).")
    angular_accel_rad_s2: PositiveNumber = Field(
        default=1e5, description="Largest |angular acceleration| (rad/s²)."
    )
    variance: PositiveNumber = Field(
        default=1e12, description="Largest variance of a used component (unit²)."
    )


class FilterParams(ConfigModel):
    """Part two, per filter: the estimator, its motion model and its tuning."""

    type: FilterKind = Field(
        default="ekf", description="Filter: kf (linear models only), ekf or ukf."
    )
    motion_model: MotionModelKind = Field(
        description="Motion model (see the state layouts).",
        json_schema_extra={"example": "planar_imu"},
    )
    two_d: Bool = Field(
        default=False,
        description="Constrain a 3D motion model to the plane (z, roll, pitch fixed).",
    )
    process_noise: CovarianceSpec = Field(
        description="Process noise Q per second, one entry per state of the motion model.",
        json_schema_extra={"example": {"diagonal": [0.01, 0.01, 0.1, 0.1, 0.01, 1e-4, 1e-4, 1e-5]}},
    )
    initial_state: tuple[Number, ...] | FrozenDict[Text, Number] | None = Field(
        default=None,
        description="Initial state: a list (one value per state) or state name -> value "
        "(others 0); null = zeros.",
    )
    initial_covariance: CovarianceSpec = Field(
        default=CovarianceSpec(scalar_identity=1.0),
        description="Initial state covariance P0, one entry per state.",
    )
    output_rate_hz: PositiveNumber = Field(
        default=30.0, description="Rate at which estimates are published (Hz)."
    )
    predict_to_now: Bool = Field(
        default=False,
        description="Predict each published estimate to the publishing time instead of the last "
        "measurement.",
    )
    publish_on_update: Bool = Field(
        default=False,
        description="Live, also publish an estimate right after the messages that move the "
        "belief forward (at the driving IMU's rate; one per batch when the node falls behind): "
        "the least latency from a sensor to the estimate; the output_rate_hz timer then "
        "publishes only when no message did for a period.",
    )
    lag_window_s: NonNegativeNumber = Field(
        default=1.0,
        description="How late a measurement may arrive and still be fused in order (s); 0 = none.",
    )
    resume_max_age_s: NonNegativeNumber = Field(
        default=10.0,
        description="Under vind run, a restarted filter resumes from its last published "
        "estimate if that is at most this old (s); 0 = always start from initial_state.",
    )
    stamp_ahead_s: NonNegativeNumber = Field(
        default=1.0,
        description="How far ahead of the receiving node's clock a stamp may be (s); later "
        "ones are rejected as 'future' (a sensor clock off).",
    )
    stamp_max_age_s: PositiveNumber = Field(
        default=60.0,
        description="How old a stamp may be at arrival (s); older ones are rejected as "
        "'stale' before they reach the filter.",
    )
    limits: ValueLimits = Field(
        default=ValueLimits(), description="Plausibility bounds on measured values."
    )
    frames: Frames = Field(default=Frames(), description="Frame names of the estimate.")
    ukf: UkfParams = Field(
        default=UkfParams(),
        description="Sigma-point parameters (type ukf only).",
        json_schema_extra={"example_commented": True},
    )
    gravity_m_s2: PositiveNumber = Field(
        default=9.80665, description="Magnitude of gravity (m/s²) for IMU-driven models."
    )


class Parameters(ConfigModel):
    """Part two of a configuration: the parameters of every sensor and filter."""

    sensors: FrozenDict[Name, SensorParams] = Field(
        description="Parameters of every sensor of the topology, by name.",
        json_schema_extra={"key": "sensor", "example_key": "imu0"},
    )
    filters: FrozenDict[Name, FilterParams] = Field(
        default=FrozenDict(),
        description="Parameters of every filter of the topology, by name.",
        json_schema_extra={"key": "filter", "example_key": "ekf"},
    )


# ---------------------------------------------------------------------------------------------
# root


class VindConfig(ConfigModel):
    """A whole, validated Vind configuration (topology + parameters + system-wide sections).

    Build it with :func:`vind.config.load_config`; constructing it directly (``model_validate``)
    runs the same cross-checks but cannot name file positions.
    """

    version: Literal[1] = Field(default=1, description="Schema version of the file (only 1).")
    extends: Annotated[tuple[Text, ...], BeforeValidator(as_tuple)] = Field(
        default=(),
        description="Base files (relative to this file) deep-merged under this one, in order; "
        "later wins.",
        json_schema_extra={"example": []},
    )
    system: SystemConfig = Field(default=SystemConfig(), description="The system as a whole.")
    directory: DirectoryConfig = Field(default=DirectoryConfig(), description="Directory service.")
    transport: TransportConfig = Field(
        default=TransportConfig(), description="Message transport between nodes."
    )
    security: SecurityConfig = Field(
        default=SecurityConfig(), description="Authentication and publishing rights."
    )
    hosts: FrozenDict[HostName, HostConfig] = Field(
        default=FrozenDict(),
        description="Machines by name; 'localhost' (127.0.0.1) always exists.",
        json_schema_extra={"key": "host", "example_key": "lab-pc"},
    )
    topology: Topology = Field(description="Part one: sensors, filters and their connections.")
    parameters: Parameters = Field(description="Part two: parameters of every sensor and filter.")

    @model_validator(mode="after")
    def _cross_check(self, info: ValidationInfo) -> VindConfig:
        if info.context and info.context.get("vind.config.checked"):
            return self  # the loader already ran the checks, with file positions
        problems = cross_check(Parts.from_config(self))
        if problems:
            lines = [f"{dotted(p.path)}: {p.message}" for p in problems]
            raise ValueError("; ".join(lines))
        return self

    # ---- accessors ---------------------------------------------------------------------------

    @property
    def sensor_names(self) -> tuple[str, ...]:
        """Sensor names in file order."""
        return tuple(self.topology.sensors)

    @property
    def filter_names(self) -> tuple[str, ...]:
        """Filter names in file order."""
        return tuple(self.topology.filters)

    @property
    def host_names(self) -> tuple[str, ...]:
        """Declared hosts, with ``localhost`` first if not declared."""
        names = tuple(self.hosts)
        return names if LOCALHOST in names else (LOCALHOST, *names)

    def host_address(self, host: str) -> str:
        """The address of ``host`` (``127.0.0.1`` for an undeclared ``localhost``).

        Raises:
            KeyError: unknown host.
        """
        if host in self.hosts:
            return self.hosts[host].address
        if host == LOCALHOST:
            return "127.0.0.1"
        raise KeyError(f"no host named {host!r}; hosts: {', '.join(self.host_names)}")

    def sensor(self, name: str) -> Sensor:
        """The resolved view of sensor ``name`` (topology and parameters together).

        Raises:
            KeyError: unknown sensor.
        """
        from vind.config.views import make_sensor

        if name not in self.topology.sensors:
            raise KeyError(f"no sensor named {name!r}; sensors: {', '.join(self.sensor_names)}")
        return make_sensor(name, self.topology.sensors[name], self.parameters.sensors[name])

    def filter(self, name: str) -> Filter:
        """The resolved view of filter ``name``, with the sensors it consumes.

        Raises:
            KeyError: unknown filter.
        """
        from vind.config.views import make_filter

        if name not in self.topology.filters:
            raise KeyError(f"no filter named {name!r}; filters: {', '.join(self.filter_names)}")
        return make_filter(name, self)

    def sensors(self) -> tuple[Sensor, ...]:
        """Every sensor, in file order."""
        return tuple(self.sensor(name) for name in self.topology.sensors)

    def filters(self) -> tuple[Filter, ...]:
        """Every filter, in file order."""
        return tuple(self.filter(name) for name in self.topology.filters)

    def sensors_for_filter(self, name: str, role: Role | None = None) -> tuple[Sensor, ...]:
        """The sensors filter ``name`` consumes (only those of ``role`` if given), in file order.

        Raises:
            KeyError: unknown filter.
        """
        if name not in self.topology.filters:
            raise KeyError(f"no filter named {name!r}; filters: {', '.join(self.filter_names)}")
        return tuple(
            self.sensor(sensor)
            for sensor, topo in self.topology.sensors.items()
            if name in topo.consumers and (role is None or topo.consumers[name] == role)
        )

    def sensors_on_host(self, host: str) -> tuple[Sensor, ...]:
        """The sensors whose drivers run on ``host``."""
        return tuple(s for s in self.sensors() if s.host == host)

    def filters_on_host(self, host: str) -> tuple[Filter, ...]:
        """The filters running on ``host``."""
        return tuple(f for f in self.filters() if f.host == host)

    def nodes(self) -> FrozenDict[str, NodeSpec]:
        """Every node (process), by name, with its host and what runs in it."""
        from vind.config.views import make_nodes

        return make_nodes(self)
