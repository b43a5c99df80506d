"""The error root of Vind.

Every error Vind raises on purpose derives from :class:`VindError`; each subclass also inherits
the builtin it resembles so that callers who do not know Vind still catch it naturally. The CLI
turns a ``VindError`` into one line ``vind: error: ...`` and exit code 1; anything else is a bug.
"""

from __future__ import annotations

__all__ = [
    "CalibrationError",
    "ConfigError",
    "DeviceError",
    "DirectoryError",
    "EstimationError",
    "GeometryError",
    "InteropError",
    "MessageError",
    "ReceiveTimeout",
    "SecurityError",
    "TransportError",
    "VindError",
]


class VindError(Exception):
    """Root of every error Vind raises on purpose."""


class MessageError(VindError, ValueError):
    """A message (protobuf or its numpy view) holds an invalid value; names the field."""


class GeometryError(VindError, ValueError):
    """An input to a geometric function is malformed (shape, non-finite, not a rotation)."""


class ConfigError(VindError, ValueError):
    """A configuration is invalid. ``problems`` holds one line per problem found."""

    def __init__(self, message: str, problems: list[str] | None = None) -> None:
        super().__init__(message)
        self.problems: list[str] = list(problems) if problems else [message]


class TransportError(VindError, OSError):
    """A socket-level problem: bind/connect failure, bad endpoint, malformed frames."""


class ReceiveTimeout(TransportError, TimeoutError):
    """A receive waited longer than its timeout."""


class DirectoryError(TransportError):
    """The directory service did not answer or refused a request."""


class SecurityError(VindError, PermissionError):
    """Keys missing or unreadable, or an identity not allowed by the policy."""


class DeviceError(VindError, OSError):
    """A sensor device (serial port, socket, file) is missing, went away or cannot be read."""


class EstimationError(VindError, ArithmeticError):
    """A filter could not proceed (non-positive-definite covariance, bad dimensions)."""


class CalibrationError(VindError, RuntimeError):
    """Calibration failed or its problem is degenerate."""


class InteropError(VindError, ValueError):
    """An outside format (bag, mat, CSV, TUM) could not be read or written."""
