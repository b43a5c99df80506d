"""The six sensor message kinds and their component layouts (covariance order).

Pure data, no protobuf: other packages (config, models) import the layouts from here.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

__all__ = ["KIND_SPECS", "KindSpec", "MessageKind", "Quantity", "kind_from_name"]


class Quantity(enum.Enum):
    """What a message measures."""

    POSE = "pose"
    TWIST = "twist"
    ACCEL = "accel"


class MessageKind(enum.Enum):
    """The six sensor message types; the value is the protobuf message name in ``vind.v1``."""

    POSE2D = "Pose2D"
    TWIST2D = "Twist2D"
    ACCEL2D = "Accel2D"
    POSE3D = "Pose3D"
    TWIST3D = "Twist3D"
    ACCEL3D = "Accel3D"

    @property
    def spec(self) -> KindSpec:
        return KIND_SPECS[self]

    @property
    def full_name(self) -> str:
        """Full protobuf name, e.g. ``vind.v1.Pose2D``."""
        return f"vind.v1.{self.value}"


@dataclass(frozen=True)
class KindSpec:
    """Layout of one message kind.

    Attributes:
        kind: the message kind.
        quantity: pose, twist or acceleration.
        is_3d: True for the 3D messages.
        components: component names in covariance (and mask bit) order.
        value_names: names of the entries of the value vector; equal to ``components`` except
            for Pose3D, whose values are position and the (w, x, y, z) quaternion (7 entries)
            while its covariance has 6 components (x, y, z, roll, pitch, yaw error).
        units: unit of each component.
    """

    kind: MessageKind
    quantity: Quantity
    is_3d: bool
    components: tuple[str, ...]
    value_names: tuple[str, ...]
    units: tuple[str, ...]

    @property
    def dim(self) -> int:
        """Number of covariance components (3 or 6)."""
        return len(self.components)

    @property
    def value_size(self) -> int:
        return len(self.value_names)

    @property
    def full_mask(self) -> int:
        """Bitfield with every component set."""
        return (1 << self.dim) - 1

    def mask_from_names(self, names: tuple[str, ...] | list[str]) -> int:
        """Bitfield from component names (``ValueError`` naming the unknown component)."""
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
        return tuple(c for i, c in enumerate(self.components) if mask >> i & 1)


_LIN2 = ("m", "m", "rad")
KIND_SPECS: dict[MessageKind, KindSpec] = {
    MessageKind.POSE2D: KindSpec(
        MessageKind.POSE2D, Quantity.POSE, False, ("x", "y", "yaw"), ("x", "y", "yaw"), _LIN2
    ),
    MessageKind.TWIST2D: KindSpec(
        MessageKind.TWIST2D,
        Quantity.TWIST,
        False,
        ("vx", "vy", "yaw_rate"),
        ("vx", "vy", "yaw_rate"),
        ("m/s", "m/s", "rad/s"),
    ),
    MessageKind.ACCEL2D: KindSpec(
        MessageKind.ACCEL2D,
        Quantity.ACCEL,
        False,
        ("ax", "ay", "yaw_accel"),
        ("ax", "ay", "yaw_accel"),
        ("m/s²", "m/s²", "rad/s²"),
    ),
    MessageKind.POSE3D: KindSpec(
        MessageKind.POSE3D,
        Quantity.POSE,
        True,
        ("x", "y", "z", "roll", "pitch", "yaw"),
        ("x", "y", "z", "qw", "qx", "qy", "qz"),
        ("m", "m", "m", "rad", "rad", "rad"),
    ),
    MessageKind.TWIST3D: KindSpec(
        MessageKind.TWIST3D,
        Quantity.TWIST,
        True,
        ("vx", "vy", "vz", "roll_rate", "pitch_rate", "yaw_rate"),
        ("vx", "vy", "vz", "roll_rate", "pitch_rate", "yaw_rate"),
        ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"),
    ),
    MessageKind.ACCEL3D: KindSpec(
        MessageKind.ACCEL3D,
        Quantity.ACCEL,
        True,
        ("ax", "ay", "az", "roll_accel", "pitch_accel", "yaw_accel"),
        ("ax", "ay", "az", "roll_accel", "pitch_accel", "yaw_accel"),
        ("m/s²", "m/s²", "m/s²", "rad/s²", "rad/s²", "rad/s²"),
    ),
}


def kind_from_name(name: str) -> MessageKind:
    """``MessageKind`` from ``"Pose2D"`` or ``"vind.v1.Pose2D"`` (``ValueError`` otherwise)."""
    short = name.removeprefix("vind.v1.")
    for kind in MessageKind:
        if kind.value == short:
            return kind
    raise ValueError(
        f"unknown message type {name!r}; expected one of " + ", ".join(k.value for k in MessageKind)
    )
