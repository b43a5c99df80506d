"""The building blocks of the configuration schema: strict scalar types, name patterns, small
validators and the base model every section derives from.

Strict, so that YAML's ``"100"`` (a string) or ``yes`` (a string in YAML 1.2) is not taken for a
number or a boolean. Public, so that other configuration files of Vind (the calibration's) are
validated with the same types and report problems in the same words.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING, Annotated, Any, Literal

from annotated_types import Ge, Gt
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Strict,
    StringConstraints,
    ValidatorFunctionWrapHandler,
    WrapValidator,
)

from vind.config.frozen import freeze
from vind.config.layouts import RANGE_MESSAGE, ConfigMessageName, SensorMessageKind
from vind.config.text import show

__all__ = [
    "BEACON_PATTERN",
    "DRIVER_KIND_PATTERN",
    "ENDPOINT_RE",
    "FRAME_PATTERN",
    "HOST_PATTERN",
    "NAME_PATTERN",
    "PATTERN_TEXT",
    "QUATERNION_NORMALISE_TOL",
    "QUATERNION_REJECT_TOL",
    "TOPIC_PATTERN",
    "BeaconName",
    "Bool",
    "ConfigModel",
    "DriverKind",
    "FilterKind",
    "FrameName",
    "HostName",
    "Matrix",
    "Name",
    "NonNegativeInt",
    "NonNegativeNumber",
    "NonNegativeVector",
    "Number",
    "PositiveInt",
    "PositiveNumber",
    "ProducerKind",
    "Role",
    "SensorMessageType",
    "Text",
    "TopicName",
    "TransportKind",
    "Vector",
    "Vector3",
    "Vector4",
    "as_tuple",
    "fixed_length",
    "freeze_any",
    "non_empty",
]

#: A quaternion whose norm is further than this from 1 is rejected.
QUATERNION_REJECT_TOL = 1e-3
#: A quaternion whose norm is further than this from 1 (but within the reject tolerance) is
#: normalised with a warning.
QUATERNION_NORMALISE_TOL = 1e-6

NAME_PATTERN = r"^[A-Za-z_][A-Za-z0-9_\-]*$"
TOPIC_PATTERN = r"^[A-Za-z_][A-Za-z0-9_\-]*(/[A-Za-z0-9_\-]+)*$"
FRAME_PATTERN = r"^[A-Za-z_][A-Za-z0-9_\-/]*$"
HOST_PATTERN = r"^[A-Za-z0-9]([A-Za-z0-9_\-.]*[A-Za-z0-9])?$"
_DOTTED = r"[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*"
#: A driver kind: a registered name, or ``module:callable`` (dotted module, dotted attribute).
DRIVER_KIND_PATTERN = rf"^(?:[A-Za-z_][A-Za-z0-9_\-]*|{_DOTTED}:{_DOTTED})$"
#: A beacon: a name, or a non-negative integer id (the ids range data sets give their beacons).
BEACON_PATTERN = r"^([A-Za-z_][A-Za-z0-9_\-]*|[0-9]+)$"
ENDPOINT_RE = re.compile(
    r"^(tcp://(?P<host>[^\s:/]+|\*|\[[0-9a-fA-F:]+\]):(?P<port>\d+)|ipc://\S+|inproc://\S+)$"
)

#: Human descriptions of the string patterns, used in problem messages.
PATTERN_TEXT: dict[str, str] = {
    NAME_PATTERN: "a name of letters, digits, '_' or '-' starting with a letter or '_'",
    TOPIC_PATTERN: "a topic: names of letters, digits, '_' or '-' separated by '/'",
    FRAME_PATTERN: "a frame name of letters, digits, '_', '-' or '/'",
    HOST_PATTERN: "a host name or IP address",
    DRIVER_KIND_PATTERN: "a driver kind (a registered name) or module:callable",
    BEACON_PATTERN: "a beacon name (letters, digits, '_' or '-' starting with a letter or '_') "
    "or a beacon id (a non-negative integer)",
}

# ---- scalar types: strict, so that YAML's "100" (a string) or yes (a string in YAML 1.2) is not
# silently taken for a number or a boolean; integers are accepted where a number is expected.
Number = Annotated[float, Strict()]
PositiveNumber = Annotated[float, Strict(), Gt(0)]
NonNegativeNumber = Annotated[float, Strict(), Ge(0)]
PositiveInt = Annotated[int, Strict(), Gt(0)]
NonNegativeInt = Annotated[int, Strict(), Ge(0)]
Bool = Annotated[bool, Strict()]
Text = Annotated[str, Strict()]
Name = Annotated[str, Strict(), StringConstraints(pattern=NAME_PATTERN)]
DriverKind = Annotated[str, Strict(), StringConstraints(pattern=DRIVER_KIND_PATTERN)]
TopicName = Annotated[str, Strict(), StringConstraints(pattern=TOPIC_PATTERN)]
FrameName = Annotated[str, Strict(), StringConstraints(pattern=FRAME_PATTERN)]
HostName = Annotated[str, Strict(), StringConstraints(pattern=HOST_PATTERN)]
BeaconName = Annotated[str, Strict(), StringConstraints(pattern=BEACON_PATTERN)]


def _range_or_message(value: Any, handler: ValidatorFunctionWrapHandler) -> Any:
    """``Range``, or one of the wire message types (whose error lists those types)."""
    if value == RANGE_MESSAGE:
        return value
    if isinstance(value, str) and value.lower().startswith("range"):
        raise ValueError(f"expected {RANGE_MESSAGE!r} (ranges to beacons), got {show(value)}")
    return handler(value)


# A sensor's message type: the names of ConfigMessageName, which a bad value's problem lists,
# or Range (checked first). Type checkers see the whole set.
if TYPE_CHECKING:
    SensorMessageType = SensorMessageKind
else:
    SensorMessageType = Annotated[ConfigMessageName, WrapValidator(_range_or_message)]

Role = Literal["input", "measurement"]
ProducerKind = Literal["none", "trilateration", "gnss", "mahony", "attitude"]
FilterKind = Literal["kf", "ekf", "ukf"]
TransportKind = Literal["tcp", "ipc", "inproc"]


def fixed_length(n: int) -> AfterValidator:
    """A validator of lists of exactly ``n`` numbers (the option docs read ``n`` from it)."""

    def check(value: tuple[float, ...]) -> tuple[float, ...]:
        if len(value) != n:
            raise ValueError(f"expected a list of {n} numbers, got {show(list(value))}")
        return value

    check.vind_length = n  # type: ignore[attr-defined]  # read by the option docs
    return AfterValidator(check)


def non_empty(value: tuple[Any, ...]) -> tuple[Any, ...]:
    """A non-empty list, unchanged (an ``AfterValidator`` function)."""
    if not value:
        raise ValueError("expected a non-empty list, got []")
    return value


Vector = Annotated[tuple[Number, ...], AfterValidator(non_empty)]
Vector3 = Annotated[tuple[Number, ...], fixed_length(3)]
Vector4 = Annotated[tuple[Number, ...], fixed_length(4)]
NonNegativeVector = Annotated[tuple[NonNegativeNumber, ...], AfterValidator(non_empty)]


def _square(value: tuple[tuple[float, ...], ...]) -> tuple[tuple[float, ...], ...]:
    n = len(value)
    if n == 0:
        raise ValueError("expected a non-empty square matrix (a list of rows), got []")
    for i, row in enumerate(value):
        if len(row) != n:
            raise ValueError(
                f"expected a square matrix ({n} rows of {n} numbers), got row {i} of length "
                f"{len(row)}"
            )
    return value


Matrix = Annotated[tuple[tuple[Number, ...], ...], AfterValidator(_square)]


def as_tuple(value: Any) -> Any:
    return (value,) if isinstance(value, str) else value


def freeze_any(value: Any) -> Any:
    return freeze(value)


class ConfigModel(BaseModel):
    """Base of every configuration model: immutable, unknown keys rejected, finite numbers."""

    model_config = ConfigDict(
        frozen=True,
        extra="forbid",
        allow_inf_nan=False,
        validate_default=False,
        protected_namespaces=(),
    )
