"""Component and state layouts as the configuration names them: a view of :mod:`vind.layouts`.

Two tables live here, both derived from the one layout table :mod:`vind.layouts`:

* :data:`MESSAGE_COMPONENTS`: the components of each message type a sensor may declare, in
  covariance order (the order of the rows of its covariance matrix; ROS order for the 3D
  types). A *mask* selects a subset of them and travels as a bitfield: bit ``i`` set means
  component ``i`` is used (:func:`mask_from_names`, :func:`names_from_mask`).
* :data:`MOTION_MODELS`: the state layout of each motion model as a configuration file names it
  (names, size, 2D or 3D, whether an IMU drives its prediction, whether it is linear).

The pseudo message ``imu`` stands for a pair of streams published by one IMU sensor:
``<topic>/gyro`` (a ``Twist3D`` carrying the angular rates) and ``<topic>/accel`` (an
``Accel3D`` carrying the specific force). Its component list is the gyro triple followed by the
accelerometer triple (:data:`IMU_STREAMS`).

``Range`` stands for ranges from the sensor (a radio or UWB antenna) to beacons at known
positions, one beacon per range; it has one component, ``range`` [m].

This module imports nothing but the standard library and :mod:`vind.layouts`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Final, Literal, get_args

from vind.layouts import MESSAGE_LAYOUTS, MOTION_LAYOUTS, Quantity
from vind.layouts import MessageKind as _Kind

__all__ = [
    "IMU_STREAMS",
    "MESSAGE_COMPONENTS",
    "MESSAGE_DIM",
    "MOTION_MODELS",
    "RANGE_MESSAGE",
    "ConfigMessageName",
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
    "orientation_components",
    "position_components",
    "state_layout",
]

#: The message type names of the streams a sensor publishes (``imu`` is a pair of streams, see
#: :data:`IMU_STREAMS`). A static ``Literal`` for the schema's type checks; the assertions below
#: tie it to the table.
ConfigMessageName = Literal["Pose2D", "Twist2D", "Accel2D", "Pose3D", "Twist3D", "Accel3D", "imu"]

#: Every message type a sensor can declare: those of :data:`ConfigMessageName` and ``Range``.
SensorMessageKind = Literal[
    "Pose2D", "Twist2D", "Accel2D", "Pose3D", "Twist3D", "Accel3D", "imu", "Range"
]

#: The range sensor's message type: one range [m] to one of several beacons per reading.
RANGE_MESSAGE: Final = _Kind.RANGE.value

#: The motion models a filter can use (the table's built-in models).
MotionModelKind = Literal[
    "planar_imu",
    "imu3d",
    "omni3d",
    "cv2d",
    "unicycle2d",
    "point_cv2d",
    "point_ca2d",
    "point_cv3d",
    "point_ca3d",
]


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


def _imu_streams() -> tuple[StreamLayout, StreamLayout]:
    gyro = MESSAGE_LAYOUTS[_Kind.TWIST3D].components[3:]
    accel = MESSAGE_LAYOUTS[_Kind.ACCEL3D].components[:3]
    return (
        StreamLayout("/gyro", _Kind.TWIST3D.value, gyro),
        StreamLayout("/accel", _Kind.ACCEL3D.value, accel),
    )


#: The two streams of an ``imu`` sensor: the angular rates of a Twist3D, the linear part of an
#: Accel3D.
IMU_STREAMS: Final[tuple[StreamLayout, StreamLayout]] = _imu_streams()

#: Components of every message type, in covariance order.
MESSAGE_COMPONENTS: Final[Mapping[str, tuple[str, ...]]] = MappingProxyType(
    {
        **{kind.value: layout.components for kind, layout in MESSAGE_LAYOUTS.items()},
        "imu": IMU_STREAMS[0].components + IMU_STREAMS[1].components,
    }
)

#: Geometric dimension (2 or 3) of every message type (a range is a distance in space; planar
#: models consume it too, see ``vind.config.checks``).
MESSAGE_DIM: Final[Mapping[str, int]] = MappingProxyType(
    {
        **{kind.value: 3 if layout.is_3d else 2 for kind, layout in MESSAGE_LAYOUTS.items()},
        "imu": 3,
    }
)


@dataclass(frozen=True, slots=True)
class MotionModelLayout:
    """State layout of a motion model as a configuration names it (a view of the table's
    :class:`vind.layouts.MotionLayout`).

    Attributes:
        name: the model's configuration name.
        states: the configuration's names of the error states (initial state, process noise),
            in covariance order.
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


#: Every built-in motion model's configuration layout.
MOTION_MODELS: Final[Mapping[str, MotionModelLayout]] = MappingProxyType(
    {
        name: MotionModelLayout(name, m.configuration_states, m.dim, m.imu_driven, m.linear, m.doc)
        for name, m in MOTION_LAYOUTS.items()
    }
)

assert set(MESSAGE_COMPONENTS) == set(get_args(SensorMessageKind))
assert set(get_args(SensorMessageKind)) == {*get_args(ConfigMessageName), RANGE_MESSAGE}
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


def _quantity(message: str) -> Quantity | None:
    for kind, layout in MESSAGE_LAYOUTS.items():
        if kind.value == message:
            return layout.quantity
    return None


def is_pose(message: str) -> bool:
    """True for ``Pose2D`` and ``Pose3D``."""
    return _quantity(message) is Quantity.POSE


def is_twist(message: str) -> bool:
    """True for ``Twist2D`` and ``Twist3D``."""
    return _quantity(message) is Quantity.TWIST


def is_range(message: str) -> bool:
    """True for ``Range`` (ranges to beacons)."""
    return _quantity(message) is Quantity.RANGE


def is_accel(message: str) -> bool:
    """True for ``Accel2D`` and ``Accel3D``."""
    return _quantity(message) is Quantity.ACCEL


def orientation_components(message: str) -> tuple[str, ...]:
    """The rotational components of a pose message (``yaw`` or ``roll, pitch, yaw``).

    Raises:
        ValueError: ``message`` is not a pose type.
    """
    if not is_pose(message):
        raise ValueError(f"expected a pose message type, got {message!r}")
    return MESSAGE_COMPONENTS[message][MESSAGE_DIM[message] :]


def position_components(message: str) -> tuple[str, ...]:
    """The translational components of a pose message (``x, y`` or ``x, y, z``).

    Raises:
        ValueError: ``message`` is not a pose type.
    """
    if not is_pose(message):
        raise ValueError(f"expected a pose message type, got {message!r}")
    return MESSAGE_COMPONENTS[message][: MESSAGE_DIM[message]]
