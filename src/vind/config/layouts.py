"""Component and state layouts shared by the configuration, the messages and the filters.

Two tables live here so that every package agrees on one order:

* :data:`MESSAGE_COMPONENTS`: the components of each message type, in covariance order (the
  order of the rows of its covariance matrix; ROS order for the 3D types). A *mask* selects a
  subset of them and travels as a bitfield: bit ``i`` set means component ``i`` is used
  (:func:`mask_from_names`, :func:`names_from_mask`).
* :data:`MOTION_MODELS`: the state vector of each motion model (names, size, 2D or 3D, whether an
  IMU drives its prediction, whether it is linear).

The pseudo message ``imu`` stands for a pair of streams published by one IMU sensor:
``<topic>/gyro`` (a ``Twist3D`` carrying the angular rates) and ``<topic>/accel`` (an
``Accel3D`` carrying the specific force). Its component list is the gyro triple followed by the
accelerometer triple (:data:`IMU_STREAMS`).

The pseudo message ``Range`` stands for ranges from the sensor (a radio or UWB antenna) to
beacons at known positions, one beacon per range; it has one component, ``range`` [m]. Ranges
come from recordings (``vind replay``) and are fused directly, never published as messages.

This module imports nothing but the standard library.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Final, Literal, get_args

__all__ = [
    "IMU_STREAMS",
    "MESSAGE_COMPONENTS",
    "MESSAGE_DIM",
    "MOTION_MODELS",
    "RANGE_MESSAGE",
    "MessageKind",
    "MotionModelKind",
    "MotionModelLayout",
    "SensorMessageKind",
    "StreamLayout",
    "components",
    "is_accel",
    "is_pose",
    "is_range",
    "is_twist",
    "mask_from_names",
    "names_from_mask",
    "position_components",
    "state_layout",
]

#: The message types that travel between nodes (``imu`` is a pair of streams, see
#: :data:`IMU_STREAMS`).
MessageKind = Literal["Pose2D", "Twist2D", "Accel2D", "Pose3D", "Twist3D", "Accel3D", "imu"]

#: Every message type a sensor can declare: those of :data:`MessageKind` and ``Range`` (ranges to
#: beacons, read from recordings and fused directly, see :data:`RANGE_MESSAGE`).
SensorMessageKind = Literal[
    "Pose2D", "Twist2D", "Accel2D", "Pose3D", "Twist3D", "Accel3D", "imu", "Range"
]

#: The range sensor's message type: one range [m] to one of several beacons per reading.
RANGE_MESSAGE: Final = "Range"

#: The motion models a filter can use.
MotionModelKind = Literal["planar_imu", "imu3d", "omni3d", "cv2d", "unicycle2d"]

#: Components of every message type, in covariance order.
MESSAGE_COMPONENTS: Final[Mapping[str, tuple[str, ...]]] = MappingProxyType(
    {
        "Pose2D": ("x", "y", "yaw"),
        "Twist2D": ("vx", "vy", "yaw_rate"),
        "Accel2D": ("ax", "ay", "yaw_accel"),
        "Pose3D": ("x", "y", "z", "roll", "pitch", "yaw"),
        "Twist3D": ("vx", "vy", "vz", "roll_rate", "pitch_rate", "yaw_rate"),
        "Accel3D": ("ax", "ay", "az", "roll_accel", "pitch_accel", "yaw_accel"),
        "imu": ("roll_rate", "pitch_rate", "yaw_rate", "ax", "ay", "az"),
        "Range": ("range",),
    }
)

#: Geometric dimension (2 or 3) of every message type (a range is a distance in space; planar
#: models consume it too, see ``vind.config.checks``).
MESSAGE_DIM: Final[Mapping[str, int]] = MappingProxyType(
    {
        "Pose2D": 2,
        "Twist2D": 2,
        "Accel2D": 2,
        "Pose3D": 3,
        "Twist3D": 3,
        "Accel3D": 3,
        "imu": 3,
        "Range": 3,
    }
)


@dataclass(frozen=True, slots=True)
class StreamLayout:
    """One stream of a sensor: the topic suffix, its message type and the components it carries.

    Attributes:
        suffix: appended to the sensor's topic (``""`` for single-stream sensors, else ``"/gyro"``).
        message: message type of the stream (a key of :data:`MESSAGE_COMPONENTS`, never ``imu``).
        components: the sensor-level component names this stream carries, in covariance order.
    """

    suffix: str
    message: str
    components: tuple[str, ...]


#: The two streams of an ``imu`` sensor.
IMU_STREAMS: Final[tuple[StreamLayout, StreamLayout]] = (
    StreamLayout("/gyro", "Twist3D", ("roll_rate", "pitch_rate", "yaw_rate")),
    StreamLayout("/accel", "Accel3D", ("ax", "ay", "az")),
)


@dataclass(frozen=True, slots=True)
class MotionModelLayout:
    """State layout of a motion model.

    Attributes:
        name: the model's configuration name.
        states: state names in state-vector order.
        dim: 2 for planar models, 3 for spatial ones.
        imu_driven: the prediction is driven by IMU readings (sensors with role ``input``).
        linear: the transition and the usual measurement models are linear (a plain KF suffices).
        doc: one-line description.
    """

    name: str
    states: tuple[str, ...]
    dim: int
    imu_driven: bool
    linear: bool
    doc: str

    @property
    def size(self) -> int:
        """Number of states."""
        return len(self.states)


MOTION_MODELS: Final[Mapping[str, MotionModelLayout]] = MappingProxyType(
    {
        "planar_imu": MotionModelLayout(
            "planar_imu",
            ("x", "y", "vx", "vy", "yaw", "b_accx", "b_accy", "b_r"),
            2,
            True,
            False,
            "planar IMU-driven model: position, world velocity, yaw, accel and yaw-rate biases",
        ),
        "imu3d": MotionModelLayout(
            "imu3d",
            (
                *("px", "py", "pz"),
                *("vx", "vy", "vz"),
                *("theta_x", "theta_y", "theta_z"),
                *("b_ax", "b_ay", "b_az"),
                *("b_gx", "b_gy", "b_gz"),
            ),
            3,
            True,
            False,
            "3D IMU-driven error-state model: position, velocity, attitude error (rotation "
            "vector), accel and gyro biases",
        ),
        "omni3d": MotionModelLayout(
            "omni3d",
            (
                *("x", "y", "z", "roll", "pitch", "yaw"),
                *("vx", "vy", "vz", "vroll", "vpitch", "vyaw"),
                *("ax", "ay", "az"),
            ),
            3,
            False,
            False,
            "3D omnidirectional model (robot_localization): pose, body velocities, body accels",
        ),
        "cv2d": MotionModelLayout(
            "cv2d",
            ("x", "y", "yaw", "vx", "vy", "yaw_rate"),
            2,
            False,
            True,
            "planar constant-velocity model with world-frame velocities",
        ),
        "unicycle2d": MotionModelLayout(
            "unicycle2d",
            ("x", "y", "yaw", "v", "yaw_rate"),
            2,
            False,
            False,
            "planar unicycle: forward speed along the heading and yaw rate",
        ),
    }
)

assert set(MESSAGE_COMPONENTS) == set(get_args(SensorMessageKind))
assert set(get_args(SensorMessageKind)) == {*get_args(MessageKind), RANGE_MESSAGE}
assert set(MOTION_MODELS) == set(get_args(MotionModelKind))


def components(message: str) -> tuple[str, ...]:
    """Component names of ``message`` in covariance order.

    Raises:
        KeyError: ``message`` is not a known message type.
    """
    return MESSAGE_COMPONENTS[message]


def state_layout(model: str) -> MotionModelLayout:
    """State layout of motion model ``model``.

    Raises:
        KeyError: ``model`` is not a known motion model.
    """
    return MOTION_MODELS[model]


def mask_from_names(message: str, names: Iterable[str] | None = None) -> int:
    """Bitfield of the components ``names`` of ``message`` (bit i = component i).

    Args:
        message: a message type (key of :data:`MESSAGE_COMPONENTS`).
        names: component names; ``None`` means all components.

    Raises:
        KeyError: unknown message type.
        ValueError: a name is not a component of ``message``.
    """
    order = MESSAGE_COMPONENTS[message]
    if names is None:
        return (1 << len(order)) - 1
    bits = 0
    for name in names:
        if name not in order:
            raise ValueError(
                f"expected a component of {message} ({', '.join(order)}), got {name!r}"
            )
        bits |= 1 << order.index(name)
    return bits


def names_from_mask(message: str, bits: int) -> tuple[str, ...]:
    """Component names selected by bitfield ``bits`` of ``message``, in covariance order.

    Raises:
        KeyError: unknown message type.
        ValueError: ``bits`` has bits beyond the message's components, or is negative.
    """
    order = MESSAGE_COMPONENTS[message]
    if bits < 0 or bits >> len(order):
        raise ValueError(f"expected a mask of {len(order)} bits for {message}, got {bits:#x}")
    return tuple(name for i, name in enumerate(order) if bits >> i & 1)


def is_pose(message: str) -> bool:
    """True for ``Pose2D`` and ``Pose3D``."""
    return message.startswith("Pose")


def is_twist(message: str) -> bool:
    """True for ``Twist2D`` and ``Twist3D``."""
    return message.startswith("Twist")


def is_range(message: str) -> bool:
    """True for ``Range`` (ranges to beacons)."""
    return message == RANGE_MESSAGE


def is_accel(message: str) -> bool:
    """True for ``Accel2D`` and ``Accel3D``."""
    return message.startswith("Accel")


def position_components(message: str) -> tuple[str, ...]:
    """The translational components of a pose message (``x, y`` or ``x, y, z``).

    Raises:
        ValueError: ``message`` is not a pose type.
    """
    if not is_pose(message):
        raise ValueError(f"expected a pose message type, got {message!r}")
    return ("x", "y") if MESSAGE_DIM[message] == 2 else ("x", "y", "z")
