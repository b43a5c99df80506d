"""The rotation group SO(3): hat/vee, exponential, logarithm and Jacobians.

Notation follows Solà, Deray & Atchuthan, "A micro Lie theory for state estimation in robotics"
(2018) and Barfoot, "State Estimation for Robotics" (2017). With ``φ`` a rotation vector (rad,
shape ``(..., 3)``), ``θ = |φ|`` and ``[φ]×`` its skew matrix:

- ``exp(φ) = I + (sin θ/θ)[φ]× + ((1 - cos θ)/θ²)[φ]×²`` (Rodrigues),
- right Jacobian ``J_r(φ)``: ``exp(φ + δ) ≈ exp(φ) exp(J_r(φ) δ)``,
- left Jacobian ``J_l(φ) = J_r(-φ) = exp(φ) J_r(φ)``: ``exp(φ + δ) ≈ exp(J_l(φ) δ) exp(φ)``.

Every coefficient switches to its Taylor series near θ = 0, so the functions are exact to
rounding at and around zero; the logarithm goes through a quaternion (Shepperd) so it stays
accurate near θ = π. All functions are vectorised over leading dimensions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from vind.errors import GeometryError
from vind.geometry.checks import ROTATION_ATOL, FloatArray, as_float_array, as_vectors
from vind.geometry.quaternions import rotvec_from_matrix

__all__ = [
    "skew",
    "so3_exp",
    "so3_left_jacobian",
    "so3_left_jacobian_inverse",
    "so3_log",
    "so3_right_jacobian",
    "so3_right_jacobian_inverse",
    "vee",
]

_SERIES_ANGLE = 0.05
"""Below this angle (rad) the Jacobian coefficients use Taylor series (truncation < 1e-18)."""


def skew(v: ArrayLike) -> FloatArray:
    """Skew-symmetric (hat) matrix ``[v]×`` such that ``[v]× u = v × u``.

    Args:
        v: Vector(s), shape ``(..., 3)``.

    Returns:
        Skew matrix(ces), shape ``(..., 3, 3)``.

    Raises:
        GeometryError: Wrong shape or non-finite values.
    """
    a = as_vectors(v, 3, "v")
    x, y, z = a[..., 0], a[..., 1], a[..., 2]
    zero = np.zeros_like(x)
    S = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], axis=-1)
    return S.reshape((*a.shape[:-1], 3, 3))


def vee(S: ArrayLike) -> FloatArray:
    """Inverse of :func:`skew`: the vector of the skew-symmetric part of ``S``.

    Takes ``(S - Sᵀ)/2`` first, so a matrix that is skew only to rounding maps to the nearest
    vector.

    Args:
        S: Matrix(ces), shape ``(..., 3, 3)``.

    Returns:
        Vector(s), shape ``(..., 3)``.

    Raises:
        GeometryError: Wrong shape or non-finite values.
    """
    M = as_float_array(S, "S")
    if M.ndim < 2 or M.shape[-2:] != (3, 3):
        raise GeometryError(f"S: expected shape (..., 3, 3), got {M.shape}")
    return 0.5 * np.stack(
        [
            M[..., 2, 1] - M[..., 1, 2],
            M[..., 0, 2] - M[..., 2, 0],
            M[..., 1, 0] - M[..., 0, 1],
        ],
        axis=-1,
    )


def _coefficients(phi: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Returns ``A = sin θ/θ``, ``B = (1-cos θ)/θ²``, ``C = (θ-sin θ)/θ³`` and
    ``D = 1/θ² - (1+cos θ)/(2θ sin θ)``, each of shape ``(...)``."""
    theta = np.linalg.norm(phi, axis=-1)
    t2 = theta * theta
    small = theta < _SERIES_ANGLE
    safe = np.where(small, 1.0, theta)
    s2 = safe * safe
    half = 0.5 * safe
    A = np.where(small, 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0)), np.sin(safe) / safe)
    # (1 - cos θ)/θ² = 2 sin²(θ/2)/θ², free of cancellation.
    B = np.where(
        small,
        0.5 - t2 / 24.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0)),
        2.0 * np.sin(half) ** 2 / s2,
    )
    C = np.where(
        small,
        1.0 / 6.0 - t2 / 120.0 + t2**2 / 5040.0 - t2**3 / 362880.0 + t2**4 / 39916800.0,
        (safe - np.sin(safe)) / (s2 * safe),
    )
    # (1 + cos θ)/(2θ sin θ) = cot(θ/2)/(2θ), finite at θ = π.
    D = np.where(
        small,
        1.0 / 12.0 + t2 / 720.0 + t2**2 / 30240.0 + t2**3 / 1209600.0 + t2**4 / 47900160.0,
        1.0 / s2 - np.cos(half) / (np.sin(half) * 2.0 * safe),
    )
    return A, B, C, D


def so3_exp(phi_rad: ArrayLike) -> FloatArray:
    """Exponential map: rotation matrix of a rotation vector (Rodrigues' formula).

    Args:
        phi_rad: Rotation vector(s) ``φ`` (rad), shape ``(..., 3)``.

    Returns:
        Rotation matrix(ces) ``exp([φ]×)``, shape ``(..., 3, 3)``.

    Raises:
        GeometryError: Wrong shape or non-finite values.
    """
    phi = as_vectors(phi_rad, 3, "phi_rad")
    A, B, _, _ = _coefficients(phi)
    K = skew(phi)
    return np.eye(3) + A[..., None, None] * K + B[..., None, None] * (K @ K)


def so3_log(R: ArrayLike, atol: float | None = ROTATION_ATOL) -> FloatArray:
    """Logarithm map: rotation vector (angle in [0, π]) of a rotation matrix.

    Args:
        R: Rotation matrix(ces), shape ``(..., 3, 3)``.
        atol: Tolerance for the SO(3) check; ``None`` skips it.

    Returns:
        Rotation vector(s) ``φ`` (rad), shape ``(..., 3)``, with ``so3_exp(φ) == R``.

    Raises:
        GeometryError: Wrong shape, non-finite values, or (with ``atol``) not a rotation.
    """
    return rotvec_from_matrix(R, atol)


def _jacobian(phi_rad: ArrayLike, sign: float, inverse: bool) -> FloatArray:
    phi = as_vectors(phi_rad, 3, "phi_rad")
    _, B, C, D = _coefficients(phi)
    K = skew(phi)
    K2 = K @ K
    if inverse:
        return np.eye(3) - sign * 0.5 * K + D[..., None, None] * K2
    return np.eye(3) + sign * B[..., None, None] * K + C[..., None, None] * K2


def so3_right_jacobian(phi_rad: ArrayLike) -> FloatArray:
    """Right Jacobian ``J_r(φ) = I - ((1-cos θ)/θ²)[φ]× + ((θ-sin θ)/θ³)[φ]×²``.

    ``exp(φ + δ) ≈ exp(φ) exp(J_r(φ) δ)`` for small ``δ``.

    Args:
        phi_rad: Rotation vector(s) (rad), shape ``(..., 3)``.

    Returns:
        Jacobian(s), shape ``(..., 3, 3)``.

    Raises:
        GeometryError: Wrong shape or non-finite values.
    """
    return _jacobian(phi_rad, -1.0, inverse=False)


def so3_left_jacobian(phi_rad: ArrayLike) -> FloatArray:
    """Left Jacobian ``J_l(φ) = I + ((1-cos θ)/θ²)[φ]× + ((θ-sin θ)/θ³)[φ]×² = J_r(-φ)``.

    ``exp(φ + δ) ≈ exp(J_l(φ) δ) exp(φ)``; also the ``V`` matrix of the SE(3) exponential.

    Args:
        phi_rad: Rotation vector(s) (rad), shape ``(..., 3)``.

    Returns:
        Jacobian(s), shape ``(..., 3, 3)``.

    Raises:
        GeometryError: Wrong shape or non-finite values.
    """
    return _jacobian(phi_rad, 1.0, inverse=False)


def so3_right_jacobian_inverse(phi_rad: ArrayLike) -> FloatArray:
    """Inverse right Jacobian ``J_r⁻¹(φ) = I + ½[φ]× + (1/θ² - (1+cos θ)/(2θ sin θ))[φ]×²``.

    Finite for θ < 2π (so for every output of :func:`so3_log`).

    Args:
        phi_rad: Rotation vector(s) (rad), shape ``(..., 3)``.

    Returns:
        Jacobian inverse(s), shape ``(..., 3, 3)``.

    Raises:
        GeometryError: Wrong shape or non-finite values.
    """
    return _jacobian(phi_rad, -1.0, inverse=True)


def so3_left_jacobian_inverse(phi_rad: ArrayLike) -> FloatArray:
    """Inverse left Jacobian ``J_l⁻¹(φ) = I - ½[φ]× + (1/θ² - (1+cos θ)/(2θ sin θ))[φ]×²``.

    Args:
        phi_rad: Rotation vector(s) (rad), shape ``(..., 3)``.

    Returns:
        Jacobian inverse(s), shape ``(..., 3, 3)``.

    Raises:
        GeometryError: Wrong shape or non-finite values.
    """
    return _jacobian(phi_rad, 1.0, inverse=True)
