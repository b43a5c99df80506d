"""``vind config init``: a commented starting configuration from a few answers.

:func:`starter_config` writes the text of a configuration for a chosen set of sensors (the
catalogue :data:`SENSOR_KINDS`: ``imu``, ``odom``, ``gnss``, ``pose``, ``vo``), planar or 3D,
with one filter fusing them all. The text explains each choice in comments and is checked by
the loader before it is returned, so what ``config init`` writes is what ``config check``
accepts. :func:`questionnaire` asks the same choices one by one through a callable (the CLI
passes ``input``), so it runs in a terminal, from a pipe or in a test alike.

The filter is robot_localization's model (``omni3d``; ``two_d`` for a planar robot), with every
sensor a measurement: it takes any mix of these sensors, and a user coming from
robot_localization finds the same parameters. Each sensor is read from a recording
(``driver.kind: replay`` with the topic the answers give), the way ``vind replay`` runs it;
the comments say what to change for a live driver.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

from vind.config.layouts import MOTION_MODELS
from vind.config.loader import load_config_text

__all__ = [
    "SENSOR_KINDS",
    "InitAnswers",
    "SensorChoice",
    "parse_sensor_list",
    "questionnaire",
    "starter_config",
]


@dataclass(frozen=True)
class SensorChoice:
    """One kind of sensor ``config init`` knows how to configure.

    Attributes:
        key: the name used on the command line and as the sensor's name.
        what: one line for the questionnaire.
        topic: the usual ROS topic it is recorded on.
        rate_hz: a usual rate.
        message_3d, message_2d: message type in a 3D and a planar set-up.
        mask_3d, mask_2d: components fused.
        noise_3d, noise_2d: standard deviations over the mask, or None to take each
            message's own covariance.
        part: the recorded message's part to replay (None: the message type's default).
        producer: the sensor node's producer (``gnss``), or ``none``.
        note: comment written above the sensor's parameters.
    """

    key: str
    what: str
    topic: str
    rate_hz: float
    message_3d: str
    message_2d: str
    mask_3d: tuple[str, ...]
    mask_2d: tuple[str, ...]
    noise_3d: tuple[float, ...] | None
    noise_2d: tuple[float, ...] | None
    part: str | None = None
    producer: str = "none"
    note: str = ""


#: The sensors ``config init`` can write, by key.
SENSOR_KINDS: dict[str, SensorChoice] = {
    c.key: c
    for c in (
        SensorChoice(
            "imu",
            "IMU (gyro + accelerometer; sensor_msgs/Imu)",
            "/imu/data",
            100.0,
            "imu",
            "imu",
            ("roll_rate", "pitch_rate", "yaw_rate", "ax", "ay", "az"),
            ("yaw_rate", "ax", "ay"),
            None,
            None,
            note="angular rates and specific force; remove_gravity: the accelerometer reads "
            "gravity, the filter subtracts it (robot_localization's "
            "imuN_remove_gravitational_acceleration)",
        ),
        SensorChoice(
            "odom",
            "wheel odometry (body velocities; nav_msgs/Odometry twist)",
            "/odom",
            50.0,
            "Twist3D",
            "Twist2D",
            ("vx", "vy", "vz", "yaw_rate"),
            ("vx", "vy", "yaw_rate"),
            (0.05, 0.05, 0.05, 0.05),
            (0.05, 0.05, 0.05),
            part="twist",
            note="the velocities, not the integrated pose: a wheeled robot does not slip "
            "sideways, so vy (and vz) = 0 is a measurement too",
        ),
        SensorChoice(
            "gnss",
            "GNSS receiver (sensor_msgs/NavSatFix), turned into local east/north/up positions",
            "/fix",
            5.0,
            "Pose3D",
            "Pose2D",
            ("x", "y", "z"),
            ("x", "y"),
            (1.5, 1.5, 3.0),
            (1.5, 1.5),
            producer="gnss",
            note="latitude/longitude/altitude -> position about the datum (the local frame's "
            "origin); the filter's world frame is then east-north-up",
        ),
        SensorChoice(
            "pose",
            "absolute pose (motion capture, a localiser on a map; PoseWithCovarianceStamped)",
            "/pose",
            30.0,
            "Pose3D",
            "Pose2D",
            ("x", "y", "z", "roll", "pitch", "yaw"),
            ("x", "y", "yaw"),
            (0.05, 0.05, 0.05, 0.02, 0.02, 0.02),
            (0.05, 0.05, 0.02),
            part="pose",
            note="an absolute pose in the world frame",
        ),
        SensorChoice(
            "vo",
            "visual or lidar odometry (body velocities; TwistWithCovarianceStamped)",
            "/vo",
            30.0,
            "Twist3D",
            "Twist2D",
            ("vx", "vy", "vz", "roll_rate", "pitch_rate", "yaw_rate"),
            ("vx", "vy", "yaw_rate"),
            None,
            None,
            part="twist",
            note="velocities with each message's own covariance",
        ),
    )
}

#: robot_localization's default process noise diagonal for its 15-state model (x y z, roll
#: pitch yaw, vx vy vz, vroll vpitch vyaw, ax ay az), the starting point its users know.
_OMNI_PROCESS_NOISE = (
    *(0.05, 0.05, 0.06, 0.03, 0.03, 0.06),
    *(0.025, 0.025, 0.04, 0.01, 0.01, 0.02),
    *(0.01, 0.01, 0.015),
)


@dataclass(frozen=True)
class InitAnswers:
    """The choices of a starting configuration.

    Attributes:
        sensors: keys of :data:`SENSOR_KINDS`, in the order they are written.
        planar: a ground robot in the plane (``two_d``) rather than free 3D motion.
        name: the system's name.
        filter_name: the filter's name.
        filter_type: ``ekf`` or ``ukf``.
        output_rate_hz: the estimate's rate.
        topics: topic to replay per sensor (default: the sensor kind's usual one).
        rates: rate per sensor (Hz; default: the kind's usual one).
        datum: the GNSS datum [lat deg, lon deg, alt m], None: not known yet.
    """

    sensors: tuple[str, ...]
    planar: bool = False
    name: str = "robot"
    filter_name: str = "ekf"
    filter_type: str = "ekf"
    output_rate_hz: float = 30.0
    topics: dict[str, str] = field(default_factory=dict)
    rates: dict[str, float] = field(default_factory=dict)
    datum: tuple[float, float, float] | None = None


def parse_sensor_list(text: str) -> tuple[str, ...]:
    """``imu,odom,gnss`` -> the keys, checked against :data:`SENSOR_KINDS`.

    Raises:
        ValueError: an unknown or repeated sensor, or none at all.
    """
    keys = tuple(k.strip() for k in text.split(",") if k.strip())
    if not keys:
        raise ValueError(f"expected at least one sensor of {', '.join(SENSOR_KINDS)}")
    for k in keys:
        if k not in SENSOR_KINDS:
            raise ValueError(f"unknown sensor {k!r}; expected one of {', '.join(SENSOR_KINDS)}")
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise ValueError(f"sensor {', '.join(dup)} given twice")
    return keys


def _num(value: float) -> str:
    return f"{value:g}" if abs(value) >= 1e-3 or value == 0 else f"{value:.1e}"


def _list(values: Sequence[float]) -> str:
    return "[" + ", ".join(_num(v) for v in values) + "]"


def _initial_covariance(gnss: bool) -> list[str]:
    if not gnss:
        return [
            "      initial_covariance: {scalar_identity: 1.0e-3}   # the start pose is the origin"
        ]
    # the first fix may be far from the datum and the heading is unknown until the robot has
    # moved: wide position and yaw variances let the fixes set them
    diag = [10.0, 10.0, 10.0, 1.0e-3, 1.0e-3, 9.87, *([1.0e-3] * 9)]
    return [
        "      # position and heading unknown at the start: the GNSS fixes set them",
        f"      initial_covariance: {{diagonal: {_list(diag)}}}",
    ]


def starter_config(answers: InitAnswers) -> str:
    """The commented configuration text for ``answers``, validated by the loader.

    Raises:
        ValueError: an unknown sensor key or filter type.
        ConfigError: the text would not load (a bug: the test suite loads every combination).
    """
    keys = parse_sensor_list(",".join(answers.sensors))
    if answers.filter_type not in ("ekf", "ukf"):
        raise ValueError(f"expected filter type ekf or ukf, got {answers.filter_type!r}")
    planar = answers.planar
    fname = answers.filter_name
    model = "omni3d"
    states = MOTION_MODELS[model].states
    setup = "a planar robot (two_d: z, roll and pitch held at zero)" if planar else "3D motion"
    out: list[str] = [
        f"# Vind configuration written by `vind config init --sensors {','.join(keys)}"
        f"{' --planar' if planar else ''}`",
        f"# {setup}; one {answers.filter_type.upper()} fuses every sensor as a measurement.",
        "#",
        "# Next steps:",
        "#   vind config check THIS_FILE      every problem with file:line:col",
        "#   vind config explain THIS_FILE    what each sensor observes, what the filter cannot",
        "#   vind replay THIS_FILE RECORDING  run it on a recording (the topics below)",
        "# Each sensor is replayed from a recording (driver.kind: replay); for a live system",
        "# give each sensor the driver that reads it (`vind config show` lists the options).",
        "version: 1",
        f"system: {{name: {answers.name}}}",
        "",
        "topology:",
        "  sensors:",
    ]
    choices = [SENSOR_KINDS[k] for k in keys]
    for c in choices:
        message = c.message_2d if planar else c.message_3d
        extra = f", producer: {c.producer}" if c.producer != "none" else ""
        out.append(
            f"    {c.key}: {{message: {message}{extra}, consumers: {{{fname}: measurement}}}}"
        )
    out += ["  filters:", f"    {fname}: {{}}", "", "parameters:", "  sensors:"]
    for c in choices:
        mask = c.mask_2d if planar else c.mask_3d
        noise = c.noise_2d if planar else c.noise_3d
        topic = answers.topics.get(c.key, c.topic)
        rate = answers.rates.get(c.key, c.rate_hz)
        opts = f"topic: {topic}" + (f", part: {c.part}" if c.part else "")
        out.extend(
            textwrap.wrap(
                f"{c.what}: {c.note}", 96, initial_indent="    # ", subsequent_indent="    #   "
            )
        )
        out.append(f"    {c.key}:")
        out.append(f"      rate_hz: {_num(rate)}")
        out.append(f"      driver: {{kind: replay, options: {{{opts}}}}}")
        out.append(f"      mask: [{', '.join(mask)}]")
        if noise is None:
            out.append("      use_message_covariance: true   # each message's own covariance")
        else:
            out.append(f"      noise: {{std: {_list(noise)}}}   # one std per mask component")
        if c.key == "imu":
            out.append("      remove_gravity: true")
        out.append(
            "      extrinsic: {translation: [0.0, 0.0, 0.0]}   # the sensor's pose on the body: "
            "measure it"
        )
        if c.producer == "gnss":
            if answers.datum is None:
                out.append(
                    "      # datum: the local frame's origin [latitude deg, longitude deg, "
                    "altitude m]; 0, 0, 0 is a"
                )
                out.append("      # stand-in: set it to a point near your site")
                datum: tuple[float, float, float] = (0.0, 0.0, 0.0)
            else:
                datum = answers.datum
            out.append(
                f"      producer_options: {{datum: [{', '.join(repr(float(v)) for v in datum)}]}}"
            )
            out.append(
                "      mahalanobis_threshold: 16.27   # chi-square, 3 dof, 99.9 %: drop jumps"
            )
    world = "enu" if "gnss" in keys else "odom"
    out += [
        "  filters:",
        f"    {fname}:",
        f"      type: {answers.filter_type}",
        f"      motion_model: {model}   # {', '.join(states)}",
        f"      two_d: {'true' if planar else 'false'}",
        "      # process noise per second, robot_localization's defaults: tune them with the NIS",
        f"      process_noise: {{diagonal: {_list(_OMNI_PROCESS_NOISE)}}}",
        *_initial_covariance("gnss" in keys),
        f"      output_rate_hz: {_num(answers.output_rate_hz)}",
        "      lag_window_s: 0.5   # a measurement up to 0.5 s late is still fused in order",
        f"      frames: {{world: {world}, body: base_link}}",
    ]
    if answers.filter_type == "ukf":
        out.append("      ukf: {alpha: 1.0e-3, beta: 2.0, kappa: 0.0}")
    text = "\n".join(out) + "\n"
    load_config_text(text, "<config init>")
    return text


Ask = Callable[[str], str]
Tell = Callable[[str], object]


def _asker(ask: Ask, tell: Tell) -> Callable[[str, str, Callable[[str], str | None]], str]:
    def choice(prompt: str, default: str, check: Callable[[str], str | None]) -> str:
        """Ask until ``check`` accepts the answer (it returns None) or the input ends."""
        while True:
            answer = ask(f"{prompt} [{default}]: ").strip() or default
            problem = check(answer)
            if problem is None:
                return answer
            tell(f"  {problem}; try again")

    return choice


def name_problem(answer: str) -> str | None:
    """Why ``answer`` is no system name (None: it is one)."""
    if answer and answer[0].isalpha() and answer.replace("_", "").replace("-", "").isalnum():
        return None
    return f"expected a name (a letter, then letters, digits, _ or -), got {answer!r}"


def _positive(answer: str) -> str | None:
    try:
        value = float(answer)
    except ValueError:
        return f"expected a number, got {answer!r}"
    return None if value > 0 else f"expected a positive number, got {answer!r}"


def questionnaire(ask: Ask, tell: Tell, defaults: InitAnswers | None = None) -> InitAnswers:
    """Ask for the choices of a starting configuration, one question at a time.

    ``ask(prompt)`` returns the user's answer (``input`` in a terminal); an empty answer takes
    the default shown in brackets; a wrong answer is explained through ``tell`` and asked
    again. ``EOFError`` from ``ask`` ends the questionnaire (the CLI turns it into an error
    message).
    """
    choice = _asker(ask, tell)
    d = defaults or InitAnswers(sensors=("imu", "odom"))
    kinds = ", ".join(SENSOR_KINDS)

    def sensors_ok(answer: str) -> str | None:
        try:
            parse_sensor_list(answer)
        except ValueError as err:
            return str(err)
        return None

    name = choice("System name", d.name, name_problem)
    keys = parse_sensor_list(
        choice(f"Sensors, comma-separated ({kinds})", ",".join(d.sensors), sensors_ok)
    )
    planar = (
        choice(
            "Planar ground robot (two_d) or free 3D motion? (2d/3d)",
            "2d" if d.planar else "3d",
            lambda a: None if a.lower() in ("2d", "3d") else "expected 2d or 3d",
        ).lower()
        == "2d"
    )
    ftype = choice(
        "Filter (ekf/ukf)",
        d.filter_type,
        lambda a: None if a in ("ekf", "ukf") else "expected ekf or ukf",
    )
    out_rate = float(choice("Estimate rate (Hz)", _num(d.output_rate_hz), _positive))
    topics: dict[str, str] = {}
    rates: dict[str, float] = {}
    datum: tuple[float, float, float] | None = None
    for k in keys:
        c = SENSOR_KINDS[k]
        topics[k] = choice(
            f"{k}: recorded topic",
            d.topics.get(k, c.topic),
            lambda a: None if a and " " not in a else "expected a topic without spaces",
        )
        rates[k] = float(choice(f"{k}: rate (Hz)", _num(d.rates.get(k, c.rate_hz)), _positive))
        if c.producer == "gnss":

            def datum_ok(answer: str) -> str | None:
                if answer == "later":
                    return None
                parts = answer.replace(",", " ").split()
                try:
                    lat, lon, _alt = (float(p) for p in parts)
                except ValueError:
                    return "expected latitude, longitude, altitude (or 'later')"
                if not (-90 <= lat <= 90 and -180 <= lon <= 180):
                    return "expected latitude in [-90, 90] and longitude in [-180, 180]"
                return None

            text = choice(f"{k}: datum 'lat, lon, alt' or 'later'", "later", datum_ok)
            if text != "later":
                a, b, c3 = (float(p) for p in text.replace(",", " ").split())
                datum = (a, b, c3)
    return replace(
        d,
        sensors=keys,
        planar=planar,
        name=name,
        filter_type=ftype,
        output_rate_hz=out_rate,
        topics=topics,
        rates=rates,
        datum=datum,
    )
