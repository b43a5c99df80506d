"""Planar angles: wrapping to [-π, π) and signed differences.

Angles are in radians. Both functions accept a Python float (and return one) or any array-like
(and return a float64 array of the same shape).
"""

from __future__ import annotations

import math
from typing import overload

import numpy as np
from numpy.typing import ArrayLike

from vind.geometry.checks import FloatArray, as_float_array

__all__ = ["angle_diff", "wrap_angle"]

_TWO_PI = 2.0 * math.pi


def _wrap(a: FloatArray) -> FloatArray:
    out = np.mod(a + math.pi, _TWO_PI) - math.pi
    # np.mod can round a tiny negative remainder up to exactly 2π, giving +π: fold it back.
    return np.where(out >= math.pi, out - _TWO_PI, out)


@overload
def wrap_angle(angle_rad: float) -> float: ...
@overload
def wrap_angle(angle_rad: ArrayLike) -> FloatArray: ...
def wrap_angle(angle_rad: ArrayLike) -> float | FloatArray:
    """Wraps angles to the half-open interval [-π, π).

    Args:
        angle_rad: Angle(s) in radians, any shape.

    Returns:
        The wrapped angle(s): a float for a float input, else an array of the input's shape.
        ``wrap_angle(π) == -π``.

    Raises:
        GeometryError: Non-numeric or non-finite input.

    Example:
        >>> wrap_angle(3 * math.pi / 2)
        -1.5707963267948966
    """
    out = _wrap(as_float_array(angle_rad, "angle_rad"))
    if isinstance(angle_rad, float | int):
        return float(out)
    return out


@overload
def angle_diff(a_rad: float, b_rad: float) -> float: ...
@overload
def angle_diff(a_rad: ArrayLike, b_rad: ArrayLike) -> FloatArray: ...
def angle_diff(a_rad: ArrayLike, b_rad: ArrayLike) -> float | FloatArray:
    """Signed smallest difference ``a - b`` of two angles, in [-π, π).

    Args:
        a_rad: Angle(s) in radians; broadcasts with ``b_rad``.
        b_rad: Angle(s) in radians.

    Returns:
        ``wrap_angle(a - b)``: the rotation that takes ``b`` to ``a`` the short way round.

    Raises:
        GeometryError: Non-numeric or non-finite input.
    """
    a = as_float_array(a_rad, "a_rad")
    b = as_float_array(b_rad, "b_rad")
    out = _wrap(a - b)
    if isinstance(a_rad, float | int) and isinstance(b_rad, float | int):
        return float(out)
    return out
