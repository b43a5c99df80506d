"""Input validation for the geometry functions.

Every public geometry function funnels its array arguments through these helpers, so that a
malformed input fails early with a :class:`~vind.errors.GeometryError` that says which argument
was wrong, what was expected and what came, instead of a numpy broadcasting error three calls
later. The ``is_*`` predicates return a boolean and never raise on a well-shaped input.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import GeometryError

__all__ = [
    "FloatArray",
    "as_float_array",
    "as_quat_wxyz",
    "as_rotation_matrix",
    "as_vectors",
    "check_rotation_matrix",
    "check_unit_quat",
    "is_rotation_matrix",
    "is_unit_quat",
]

FloatArray = NDArray[np.float64]
"""A float64 numpy array; shapes are given in each function's docstring."""

ROTATION_ATOL = 1e-6
"""Default tolerance on ``max |RᵀR - I|`` and ``|det R - 1|`` when a rotation matrix is checked."""


def as_float_array(x: ArrayLike, name: str) -> FloatArray:
    """Converts ``x`` to a finite float64 array.

    Args:
        x: Any array-like of real numbers.
        name: Argument name used in the error message.

    Returns:
        ``x`` as a float64 array (a copy only when a conversion was needed).

    Raises:
        GeometryError: ``x`` is not numeric or holds NaN/inf.
    """
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise GeometryError(f"{name}: expected an array of real numbers, got {x!r}") from err
    if not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise GeometryError(
            f"{name}: expected finite values, got {bad} non-finite of {arr.size} "
            f"(shape {arr.shape})"
        )
    return arr


def as_vectors(x: ArrayLike, dim: int, name: str) -> FloatArray:
    """Converts ``x`` to a finite float64 array of shape ``(..., dim)``.

    Args:
        x: Array-like whose last axis has length ``dim``.
        dim: Required length of the last axis (2, 3, 6, ...).
        name: Argument name used in the error message.

    Returns:
        The float64 array, shape ``(..., dim)``.

    Raises:
        GeometryError: Wrong last-axis length, non-numeric or non-finite values.
    """
    arr = as_float_array(x, name)
    if arr.ndim == 0 or arr.shape[-1] != dim:
        raise GeometryError(f"{name}: expected shape (..., {dim}), got {arr.shape}")
    return arr


def as_quat_wxyz(q_wxyz: ArrayLike, name: str = "q_wxyz") -> FloatArray:
    """Converts ``q_wxyz`` to a float64 array of shape ``(..., 4)`` with no zero quaternion.

    The quaternion does not have to be unit length (callers that need it normalise); a zero
    quaternion has no rotation and is rejected.

    Args:
        q_wxyz: Quaternion(s) in (w, x, y, z) order, shape ``(..., 4)``.
        name: Argument name used in the error message.

    Returns:
        The float64 array, shape ``(..., 4)``.

    Raises:
        GeometryError: Wrong shape, non-finite values or a zero-norm quaternion.
    """
    q = as_vectors(q_wxyz, 4, name)
    norm = np.linalg.norm(q, axis=-1)
    if np.any(norm < 1e-300):
        raise GeometryError(
            f"{name}: expected non-zero quaternions (w, x, y, z), got "
            f"{int(np.count_nonzero(norm < 1e-300))} of zero norm"
        )
    return q


def _rotation_defects(R: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Returns ``max |RᵀR - I|`` and ``|det R - 1|`` per matrix, shapes ``(...)``."""
    eye = np.eye(3)
    ortho = np.max(np.abs(np.swapaxes(R, -1, -2) @ R - eye), axis=(-2, -1))
    det = np.abs(np.linalg.det(R) - 1.0)
    return ortho, det


def as_rotation_matrix(
    R: ArrayLike, name: str = "R", atol: float | None = ROTATION_ATOL
) -> FloatArray:
    """Converts ``R`` to a float64 array of shape ``(..., 3, 3)``, optionally checking SO(3).

    Args:
        R: Rotation matrix or stack of them, shape ``(..., 3, 3)``.
        name: Argument name used in the error message.
        atol: Tolerance on ``max |RᵀR - I|`` and ``|det R - 1|``; ``None`` checks only the shape
            and finiteness.

    Returns:
        The float64 array, shape ``(..., 3, 3)``.

    Raises:
        GeometryError: Wrong shape, non-finite values, or (with ``atol``) not a rotation.
    """
    arr = as_float_array(R, name)
    if arr.ndim < 2 or arr.shape[-2:] != (3, 3):
        raise GeometryError(f"{name}: expected shape (..., 3, 3), got {arr.shape}")
    if atol is not None:
        ortho, det = _rotation_defects(arr)
        bad = (ortho > atol) | (det > atol)
        if np.any(bad):
            worst = int(np.argmax(np.maximum(ortho, det).reshape(-1)))
            where = "" if arr.ndim == 2 else f" (first bad at flat index {worst})"
            raise GeometryError(
                f"{name}: expected a rotation matrix (max |RᵀR - I| <= {atol:g} and "
                f"|det R - 1| <= {atol:g}), got max |RᵀR - I| = "
                f"{float(ortho.reshape(-1)[worst]):.3g}, det R = "
                f"{float(np.linalg.det(arr).reshape(-1)[worst]):.6g}{where}"
            )
    return arr


def is_rotation_matrix(R: ArrayLike, atol: float = ROTATION_ATOL) -> bool:
    """Tells whether every matrix in ``R`` is a rotation (orthonormal, determinant +1).

    Args:
        R: Matrix or stack of matrices, shape ``(..., 3, 3)``.
        atol: Tolerance on ``max |RᵀR - I|`` and ``|det R - 1|``.

    Returns:
        ``True`` when all matrices are finite rotations within ``atol``; ``False`` otherwise
        (including a wrong shape).
    """
    arr = np.asarray(R, dtype=np.float64)
    if arr.ndim < 2 or arr.shape[-2:] != (3, 3) or not np.all(np.isfinite(arr)):
        return False
    ortho, det = _rotation_defects(arr)
    return bool(np.all(ortho <= atol) and np.all(det <= atol))


def check_rotation_matrix(R: ArrayLike, name: str = "R", atol: float = ROTATION_ATOL) -> None:
    """Raises unless every matrix in ``R`` is a rotation.

    Args:
        R: Matrix or stack of matrices, shape ``(..., 3, 3)``.
        name: Argument name used in the error message.
        atol: Tolerance on ``max |RᵀR - I|`` and ``|det R - 1|``.

    Raises:
        GeometryError: Wrong shape, non-finite values, or not a rotation.
    """
    as_rotation_matrix(R, name, atol)


def is_unit_quat(q_wxyz: ArrayLike, atol: float = 1e-9) -> bool:
    """Tells whether every quaternion in ``q_wxyz`` has unit norm.

    Args:
        q_wxyz: Quaternion(s) (w, x, y, z), shape ``(..., 4)``.
        atol: Tolerance on ``| |q| - 1 |``.

    Returns:
        ``True`` when all are finite and unit within ``atol``; ``False`` otherwise.
    """
    arr = np.asarray(q_wxyz, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != 4 or not np.all(np.isfinite(arr)):
        return False
    return bool(np.all(np.abs(np.linalg.norm(arr, axis=-1) - 1.0) <= atol))


def check_unit_quat(q_wxyz: ArrayLike, name: str = "q_wxyz", atol: float = 1e-9) -> None:
    """Raises unless every quaternion in ``q_wxyz`` has unit norm.

    Args:
        q_wxyz: Quaternion(s) (w, x, y, z), shape ``(..., 4)``.
        name: Argument name used in the error message.
        atol: Tolerance on ``| |q| - 1 |``.

    Raises:
        GeometryError: Wrong shape, non-finite values, or a norm farther than ``atol`` from 1.
    """
    q = as_quat_wxyz(q_wxyz, name)
    err = np.abs(np.linalg.norm(q, axis=-1) - 1.0)
    if np.any(err > atol):
        raise GeometryError(
            f"{name}: expected unit quaternions (| |q| - 1 | <= {atol:g}), got norm "
            f"{float(np.linalg.norm(q, axis=-1).reshape(-1)[int(np.argmax(err))]):.12g}"
        )
