"""The one table of Vind's layouts: sensor message kinds and motion-model states.

Everything else that needs to know which components a message has, in which order, with which
unit and where they live in the protobuf message, or what a motion model's state vector holds,
reads it from here: ``vind.msg`` (kinds, validation, wire codec), ``vind.config`` (masks,
component names in configuration files), ``vind.models`` (measurement components, state names,
kernel ids) and the tools built on them. Tests assert that each of those views equals this
table, so a layout is changed (or a kind or a model added) in one place.

This module is pure data: it imports nothing but the standard library, so it loads without
protobuf, numpy or numba.

Conventions:

* Components are in covariance order (the rows of a message's covariance matrix and the bits of
  its mask); for the 3D kinds that is ROS order: x, y, z, rotation about x, y, z (roll, pitch,
  yaw). A mask is a bitfield, bit ``i`` set meaning component ``i`` may be used.
* Values are the entries of a message's value vector; they equal the components except for
  Pose3D (position then the ``q_wxyz`` quaternion: 7 values for 6 components) and Range (the
  range, the beacon's id, then the beacon's optional position in the world frame).
* Motion-model states are the entries of x; error states are the entries of δx and the rows of
  P. Manifold blocks say which slices of δx are Euclidean, wrapped angles or an SO(3) rotation
  vector (whose state block is a ``q_wxyz`` quaternion, one entry longer).
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Final

__all__ = [
    "COMPONENT_KINEMATICS",
    "MESSAGE_LAYOUTS",
    "MOTION_AUGMENTED_OFFSET",
    "MOTION_LAYOUTS",
    "MOTION_LINEAR_KERNEL_ID",
    "OUT_OF_PLANE_COMPONENTS",
    "Manifold",
    "ManifoldBlock",
    "MessageKind",
    "MessageLayout",
    "MotionLayout",
    "Quantity",
    "kind_from_name",
    "message_layout",
    "motion_layout",
]


class Quantity(enum.Enum):
    """What a message measures."""

    POSE = "pose"
    TWIST = "twist"
    ACCEL = "accel"
    RANGE = "range"


class MessageKind(enum.Enum):
    """The sensor message kinds; the value is the protobuf message name in ``vind.v1``."""

    POSE2D = "Pose2D"
    TWIST2D = "Twist2D"
    ACCEL2D = "Accel2D"
    POSE3D = "Pose3D"
    TWIST3D = "Twist3D"
    ACCEL3D = "Accel3D"
    RANGE = "Range"

    @property
    def spec(self) -> MessageLayout:
        """This kind's entry of :data:`MESSAGE_LAYOUTS`."""
        return MESSAGE_LAYOUTS[self]

    @property
    def full_name(self) -> str:
        """Full protobuf name, e.g. ``vind.v1.Pose2D``."""
        return f"vind.v1.{self.value}"


@dataclass(frozen=True)
class MessageLayout:
    """Layout of one sensor message kind.

    Attributes:
        kind: the message kind.
        quantity: pose, twist, acceleration or range.
        is_3d: True for the kinds that live in 3D space (the 3D kinds and Range).
        components: component names in covariance (and mask bit) order.
        units: unit of each component.
        value_names: names of the entries of the value vector.
        value_fields: protobuf field path of each value (``position.x``).
        value_units: unit of each value.
        optional_values: values that may be absent as a group (all NaN) whatever the mask:
            Range's beacon position.
        required_values: values that must be finite whatever the mask (a Range without its
            range or beacon is no message).
        nonnegative_values: values that must be ≥ 0.
        integer_values: values that hold an unsigned 32-bit integer (Range's beacon id: the
            value vector is float64, which holds every such integer exactly).
        variance_optional: the covariance may be NaN, meaning "not given" (a range without a
            variance: the sensor's configured noise applies).
        doc: one-line description.
    """

    kind: MessageKind
    quantity: Quantity
    is_3d: bool
    components: tuple[str, ...]
    units: tuple[str, ...]
    value_names: tuple[str, ...]
    value_fields: tuple[str, ...]
    value_units: tuple[str, ...]
    optional_values: tuple[str, ...] = ()
    required_values: tuple[str, ...] = ()
    nonnegative_values: tuple[str, ...] = ()
    integer_values: tuple[str, ...] = ()
    variance_optional: bool = False
    doc: str = ""

    def __post_init__(self) -> None:
        if len(self.units) != len(self.components):
            raise ValueError(f"{self.kind.value}: one unit per component")
        if not len(self.value_names) == len(self.value_fields) == len(self.value_units):
            raise ValueError(f"{self.kind.value}: one field and one unit per value")
        extra = {*self.optional_values, *self.required_values, *self.nonnegative_values}
        if not extra | set(self.integer_values) <= set(self.value_names):
            raise ValueError(f"{self.kind.value}: value rules must name values")

    @property
    def name(self) -> str:
        """The protobuf message name (``Pose2D``)."""
        return self.kind.value

    @property
    def dim(self) -> int:
        """Number of covariance components."""
        return len(self.components)

    @property
    def value_size(self) -> int:
        """Number of entries of the value vector."""
        return len(self.value_names)

    @property
    def full_mask(self) -> int:
        """Bitfield with every component set."""
        return (1 << self.dim) - 1

    @property
    def has_quaternion(self) -> bool:
        """True if the values hold a ``q_wxyz`` orientation (Pose3D)."""
        return "qw" in self.value_names

    @property
    def component_values(self) -> tuple[tuple[int, ...], ...]:
        """Per component, the indices of the values it is measured by (Pose3D's three
        rotation components share the four quaternion values)."""
        out: list[tuple[int, ...]] = []
        quat = tuple(i for i, n in enumerate(self.value_names) if n in _QUATERNION)
        for c in self.components:
            if c in self.value_names:
                out.append((self.value_names.index(c),))
            elif self.has_quaternion and c in _ROTATIONS:
                out.append(quat)
            else:
                raise ValueError(f"{self.kind.value}: component {c!r} has no value")
        return tuple(out)

    @property
    def component_fields(self) -> tuple[str, ...]:
        """Protobuf field path of each component (``orientation`` for a quaternion's)."""
        return tuple(
            self.value_fields[v[0]].partition(".")[0] if len(v) > 1 else self.value_fields[v[0]]
            for v in self.component_values
        )

    def mask_from_names(self, names: Iterable[str] | None = None) -> int:
        """Bitfield from component names (None: all; ``ValueError`` naming an unknown one)."""
        if names is None:
            return self.full_mask
        bits = 0
        for name in names:
            if name not in self.components:
                raise ValueError(
                    f"{self.kind.value} has no component {name!r}; "
                    f"expected one of {', '.join(self.components)}"
                )
            bits |= 1 << self.components.index(name)
        return bits

    def names_from_mask(self, mask: int) -> tuple[str, ...]:
        """Component names selected by a bitfield, in covariance order."""
        return tuple(c for i, c in enumerate(self.components) if mask >> i & 1)


_QUATERNION = ("qw", "qx", "qy", "qz")
_ROTATIONS = ("roll", "pitch", "yaw")


def _xyz(prefix: str) -> tuple[str, str, str]:
    return (f"{prefix}.x", f"{prefix}.y", f"{prefix}.z")


def _layout(
    kind: MessageKind,
    quantity: Quantity,
    is_3d: bool,
    components: tuple[str, ...],
    units: tuple[str, ...],
    fields: tuple[str, ...],
    doc: str,
) -> MessageLayout:
    """A layout whose values are its components."""
    return MessageLayout(
        kind, quantity, is_3d, components, units, components, fields, units, doc=doc
    )


_M, _RAD = "m", "rad"
_MS, _RADS = "m/s", "rad/s"
_MS2, _RADS2 = "m/s²", "rad/s²"

#: Every sensor message kind's layout.
#: The 3D message components a planar (``two_d``) filter does not fuse: height, roll, pitch and
#: their rates and accelerations, as robot_localization's ``two_d_mode`` drops them. Fused
#: against states held at zero they would only add large innovations.
OUT_OF_PLANE_COMPONENTS: Final = frozenset(
    {"z", "roll", "pitch", "vz", "roll_rate", "pitch_rate", "az", "roll_accel", "pitch_accel"}
)

MESSAGE_LAYOUTS: Final[Mapping[MessageKind, MessageLayout]] = MappingProxyType(
    {
        MessageKind.POSE2D: _layout(
            MessageKind.POSE2D,
            Quantity.POSE,
            False,
            ("x", "y", "yaw"),
            (_M, _M, _RAD),
            ("x", "y", "yaw"),
            "planar pose in the sensor's frame",
        ),
        MessageKind.TWIST2D: _layout(
            MessageKind.TWIST2D,
            Quantity.TWIST,
            False,
            ("vx", "vy", "yaw_rate"),
            (_MS, _MS, _RADS),
            ("vx", "vy", "yaw_rate"),
            "planar twist in the body frame",
        ),
        MessageKind.ACCEL2D: _layout(
            MessageKind.ACCEL2D,
            Quantity.ACCEL,
            False,
            ("ax", "ay", "yaw_accel"),
            (_MS2, _MS2, _RADS2),
            ("ax", "ay", "yaw_accel"),
            "planar acceleration",
        ),
        MessageKind.POSE3D: MessageLayout(
            MessageKind.POSE3D,
            Quantity.POSE,
            True,
            ("x", "y", "z", "roll", "pitch", "yaw"),
            (_M, _M, _M, _RAD, _RAD, _RAD),
            ("x", "y", "z", *_QUATERNION),
            (*_xyz("position"), "orientation.w", *_xyz("orientation")),
            (_M, _M, _M, "", "", "", ""),
            doc="pose in 3D: position and q_wxyz orientation, rotation-vector covariance",
        ),
        MessageKind.TWIST3D: _layout(
            MessageKind.TWIST3D,
            Quantity.TWIST,
            True,
            ("vx", "vy", "vz", "roll_rate", "pitch_rate", "yaw_rate"),
            (_MS, _MS, _MS, _RADS, _RADS, _RADS),
            (*_xyz("linear"), *_xyz("angular")),
            "twist in 3D: linear and angular velocity",
        ),
        MessageKind.ACCEL3D: _layout(
            MessageKind.ACCEL3D,
            Quantity.ACCEL,
            True,
            ("ax", "ay", "az", "roll_accel", "pitch_accel", "yaw_accel"),
            (_MS2, _MS2, _MS2, _RADS2, _RADS2, _RADS2),
            (*_xyz("linear"), *_xyz("angular")),
            "acceleration in 3D: linear (or specific force) and angular",
        ),
        MessageKind.RANGE: MessageLayout(
            MessageKind.RANGE,
            Quantity.RANGE,
            True,
            ("range",),
            (_M,),
            ("range", "beacon_id", "beacon_x", "beacon_y", "beacon_z"),
            ("range_m", "beacon_id", *_xyz("beacon_position")),
            (_M, "", _M, _M, _M),
            optional_values=("beacon_x", "beacon_y", "beacon_z"),
            required_values=("range", "beacon_id"),
            nonnegative_values=("range", "beacon_id"),
            integer_values=("beacon_id",),
            variance_optional=True,
            doc="range from the sensor to one beacon (optional beacon position, world frame)",
        ),
    }
)


_POS = "position"
_ORI = "orientation"
_LIN = "linear_velocity"
_ANG = "angular_velocity"
_ACC = "linear_acceleration"

#: The body quantity a motion model must expose (``MotionLayout.kinematics``) for each component
#: of a message kind to be predicted, in component order; None: never predicted (an
#: accelerometer's angular accelerations).
COMPONENT_KINEMATICS: Final[Mapping[MessageKind, tuple[str | None, ...]]] = MappingProxyType(
    {
        MessageKind.POSE2D: (_POS, _POS, _ORI),
        MessageKind.POSE3D: (_POS,) * 3 + (_ORI,) * 3,
        MessageKind.TWIST2D: (_LIN, _LIN, _ANG),
        MessageKind.TWIST3D: (_LIN,) * 3 + (_ANG,) * 3,
        MessageKind.ACCEL2D: (_ACC, _ACC, None),
        MessageKind.ACCEL3D: (_ACC,) * 3 + (None,) * 3,
        MessageKind.RANGE: (_POS,),
    }
)
assert all(
    len(COMPONENT_KINEMATICS[k]) == len(MESSAGE_LAYOUTS[k].components) for k in MessageKind
), "one kinematic quantity per component"


def message_layout(kind: MessageKind | str) -> MessageLayout:
    """The layout of a kind, given as a :class:`MessageKind` or its name (``"Pose2D"``)."""
    return MESSAGE_LAYOUTS[kind if isinstance(kind, MessageKind) else kind_from_name(kind)]


def kind_from_name(name: str) -> MessageKind:
    """``MessageKind`` from ``"Pose2D"`` or ``"vind.v1.Pose2D"`` (``ValueError`` otherwise)."""
    short = name.removeprefix("vind.v1.")
    for kind in MessageKind:
        if kind.value == short:
            return kind
    raise ValueError(
        f"unknown message type {name!r}; expected one of " + ", ".join(k.value for k in MessageKind)
    )


# --- motion models ----------------------------------------------------------------------------


class Manifold(enum.Enum):
    """How a block of the error state is added to the state (``⊞``)."""

    EUCLIDEAN = "euclidean"  # x + δx
    ANGLE = "angle"  # wrap(x + δx)
    SO3 = "so3"  # q ⊗ Exp(δθ): three error entries, four state entries (q_wxyz)


@dataclass(frozen=True)
class ManifoldBlock:
    """A slice ``[start, stop)`` of the error state δx and how it is added to x."""

    manifold: Manifold
    start: int
    stop: int


#: Offset of an augmented model's kernel id: ``base id + MOTION_AUGMENTED_OFFSET`` is the base
#: model with random-walk states appended (``vind.models.Augmented``).
MOTION_AUGMENTED_OFFSET: Final = 100


@dataclass(frozen=True)
class MotionLayout:
    """State layout of a motion model.

    Attributes:
        name: the model's configuration name.
        kernel_id: the ``MOTION_*`` id the numba kernels dispatch on (< 100).
        states: names of the entries of x.
        error_states: names of the entries of δx (and of the rows of P).
        blocks: the manifold blocks covering δx, in order.
        inputs: names of the entries of u (empty: no input).
        kinematics: the body quantities rigid-body measurement models can read.
        dim: 2 for planar models, 3 for spatial ones.
        imu_driven: the prediction is driven by IMU readings (sensors with role ``input``).
        linear: the transition and the usual measurement models are linear (a plain KF suffices).
        config_states: the names a configuration file gives the error states (initial state,
            process noise); None: ``error_states``.
        doc: one-line description.
        position_states: the error states holding the body's position in the world frame,
            axis by axis (``dim`` of them, for a model whose ``kinematics`` has ``position``;
            empty: not known): what a tool reading a state CSV plots and scores as the
            position.
    """

    name: str
    kernel_id: int
    states: tuple[str, ...]
    error_states: tuple[str, ...]
    blocks: tuple[ManifoldBlock, ...]
    inputs: tuple[str, ...]
    kinematics: frozenset[str]
    dim: int
    imu_driven: bool
    linear: bool
    config_states: tuple[str, ...] | None = None
    doc: str = ""
    position_states: tuple[str, ...] = ()
    # derived in __post_init__
    angle_indices: tuple[int, ...] = field(init=False)

    def __post_init__(self) -> None:
        at = 0
        n_x = 0
        angles: list[int] = []
        for b in self.blocks:
            if b.start != at or b.stop <= b.start:
                raise ValueError(f"{self.name}: manifold blocks must tile the error state")
            if b.manifold is Manifold.SO3 and b.stop - b.start != 3:
                raise ValueError(f"{self.name}: an SO(3) block has 3 error entries")
            if b.manifold is Manifold.ANGLE:
                angles.extend(range(b.start, b.stop))
            n_x += b.stop - b.start + (1 if b.manifold is Manifold.SO3 else 0)
            at = b.stop
        if at != len(self.error_states) or n_x != len(self.states):
            raise ValueError(
                f"{self.name}: blocks cover {at} error states and {n_x} states, expected "
                f"{len(self.error_states)} and {len(self.states)}"
            )
        if self.config_states is not None and len(self.config_states) != len(self.error_states):
            raise ValueError(f"{self.name}: one configuration name per error state")
        if self.position_states and (
            "position" not in self.kinematics
            or len(self.position_states) != self.dim
            or not set(self.position_states) <= set(self.error_states)
        ):
            raise ValueError(
                f"{self.name}: position_states must be {self.dim} of the error states of a "
                f"model with a position, got {self.position_states}"
            )
        if not 0 <= self.kernel_id < MOTION_AUGMENTED_OFFSET:
            raise ValueError(f"{self.name}: kernel id must be in 0..{MOTION_AUGMENTED_OFFSET - 1}")
        object.__setattr__(self, "angle_indices", tuple(angles))

    @property
    def size(self) -> int:
        """Number of configuration states (the error state's size)."""
        return len(self.error_states)

    @property
    def configuration_states(self) -> tuple[str, ...]:
        """The error states as a configuration file names them."""
        return self.error_states if self.config_states is None else self.config_states

    @property
    def angle_range(self) -> tuple[int, int]:
        """``[lo, hi)`` of the wrapped angles of a vector-state model (``lo == hi``: none)."""
        if not self.angle_indices:
            return 0, 0
        lo, hi = self.angle_indices[0], self.angle_indices[-1] + 1
        if hi - lo != len(self.angle_indices):
            raise ValueError(f"{self.name}: angles are not one contiguous block")
        return lo, hi


def _euclid(start: int, stop: int) -> ManifoldBlock:
    return ManifoldBlock(Manifold.EUCLIDEAN, start, stop)


def _angle(start: int, stop: int) -> ManifoldBlock:
    return ManifoldBlock(Manifold.ANGLE, start, stop)


_ALL_KINEMATICS = frozenset(
    {"position", "orientation", "linear_velocity", "angular_velocity", "linear_acceleration"}
)
_PLANAR_KINEMATICS = frozenset({"position", "orientation", "linear_velocity", "angular_velocity"})
_IMU_KINEMATICS = frozenset({"position", "orientation", "linear_velocity"})

_OMNI = (
    *("x", "y", "z", "roll", "pitch", "yaw"),
    *("vx", "vy", "vz", "vroll", "vpitch", "vyaw"),
    *("ax", "ay", "az"),
)
_PLANAR_IMU = ("x", "y", "vx", "vy", "yaw", "b_accx", "b_accy", "b_r")


def _point_states(dim: int, order: int) -> tuple[str, ...]:
    """A point-mass model's states: the position, then each derivative, axis by axis."""
    axes = ("x", "y", "z")[:dim]
    return tuple(f"{prefix}{a}" for prefix in ("", "v", "a")[:order] for a in axes)


#: what a point-mass model's sensors may read, by the number of derivatives it carries: it has
#: no orientation (its body axes are the world's), so velocities and accelerations it is
#: measured by are world-frame ones
_POINT_KINEMATICS = {
    2: frozenset({"position", "linear_velocity"}),
    3: frozenset({"position", "linear_velocity", "linear_acceleration"}),
}

#: Every built-in motion model's layout (``linear`` has no fixed layout: its states come with F).
MOTION_LAYOUTS: Final[Mapping[str, MotionLayout]] = MappingProxyType(
    {
        "planar_imu": MotionLayout(
            "planar_imu",
            1,
            _PLANAR_IMU,
            _PLANAR_IMU,
            (_euclid(0, 4), _angle(4, 5), _euclid(5, 8)),
            ("a_x", "a_y", "omega_z"),
            _IMU_KINEMATICS,
            2,
            True,
            False,
            doc="planar IMU-driven model: position, world velocity, yaw, accel and yaw-rate biases",
            position_states=("x", "y"),
        ),
        "imu3d": MotionLayout(
            "imu3d",
            2,
            (
                *("px", "py", "pz", "vx", "vy", "vz"),
                *_QUATERNION,
                *("b_ax", "b_ay", "b_az", "b_gx", "b_gy", "b_gz"),
            ),
            (
                *("px", "py", "pz", "vx", "vy", "vz", "rx", "ry", "rz"),
                *("b_ax", "b_ay", "b_az", "b_gx", "b_gy", "b_gz"),
            ),
            (_euclid(0, 6), ManifoldBlock(Manifold.SO3, 6, 9), _euclid(9, 15)),
            ("a_x", "a_y", "a_z", "omega_x", "omega_y", "omega_z"),
            _IMU_KINEMATICS,
            3,
            True,
            False,
            config_states=(
                *("px", "py", "pz", "vx", "vy", "vz", "theta_x", "theta_y", "theta_z"),
                *("b_ax", "b_ay", "b_az", "b_gx", "b_gy", "b_gz"),
            ),
            doc="3D IMU-driven error-state model: position, velocity, attitude error (rotation "
            "vector), accel and gyro biases",
            position_states=("px", "py", "pz"),
        ),
        "omni3d": MotionLayout(
            "omni3d",
            3,
            _OMNI,
            _OMNI,
            (_euclid(0, 3), _angle(3, 6), _euclid(6, 15)),
            (),
            _ALL_KINEMATICS,
            3,
            False,
            False,
            doc="3D omnidirectional model (robot_localization): pose, body velocities, body accels",
            position_states=("x", "y", "z"),
        ),
        "cv2d": MotionLayout(
            "cv2d",
            4,
            ("x", "y", "yaw", "vx", "vy", "yaw_rate"),
            ("x", "y", "yaw", "vx", "vy", "yaw_rate"),
            (_euclid(0, 2), _angle(2, 3), _euclid(3, 6)),
            (),
            _PLANAR_KINEMATICS,
            2,
            False,
            False,
            doc="planar constant-velocity model with body-frame velocities",
            position_states=("x", "y"),
        ),
        "unicycle2d": MotionLayout(
            "unicycle2d",
            5,
            ("x", "y", "yaw", "v", "yaw_rate"),
            ("x", "y", "yaw", "v", "yaw_rate"),
            (_euclid(0, 2), _angle(2, 3), _euclid(3, 5)),
            (),
            _PLANAR_KINEMATICS,
            2,
            False,
            False,
            doc="planar unicycle: forward speed along the heading and yaw rate",
            position_states=("x", "y"),
        ),
        **{
            name: MotionLayout(
                name,
                kernel_id,
                _point_states(dim, order),
                _point_states(dim, order),
                (_euclid(0, dim * order),),
                (),
                _POINT_KINEMATICS[order],
                dim,
                False,
                True,
                doc=f"point mass in {dim}D, constant {what} (world-frame derivatives of the "
                "position; truly linear: a plain KF runs it)",
                position_states=_point_states(dim, 1),
            )
            for name, kernel_id, dim, order, what in (
                ("point_cv2d", 6, 2, 2, "velocity"),
                ("point_ca2d", 7, 2, 3, "acceleration"),
                ("point_cv3d", 8, 3, 2, "velocity"),
                ("point_ca3d", 9, 3, 3, "acceleration"),
            )
        },
    }
)

#: The kernel id of the ``linear`` model (x' = F x + B u; its layout comes with F).
MOTION_LINEAR_KERNEL_ID: Final = 0


def motion_layout(name: str) -> MotionLayout:
    """The layout of a built-in motion model (``KeyError`` if unknown)."""
    return MOTION_LAYOUTS[name]


assert (
    len({m.kernel_id for m in MOTION_LAYOUTS.values()} | {MOTION_LINEAR_KERNEL_ID})
    == len(MOTION_LAYOUTS) + 1
), "kernel ids must be unique"
