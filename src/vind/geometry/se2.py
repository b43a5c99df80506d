"""Rigid transforms in the plane: :class:`Transform2D` and the SE(2) exponential/logarithm.

Convention: ``T_a_b`` maps points of frame b into frame a, ``p_a = R(yaw_a_b) p_b + t_a_b``,
``T_a_b @ T_b_c == T_a_c``. Yaw is counter-clockwise about +z (rad), kept in [-π, π).

Tangent vectors are ordered ``ξ = (ρx, ρy, θ)``, the (x, y, yaw) order of Vind's 2D
covariances. ``exp(ξ) = [[R(θ), V(θ) ρ], [0, 1]]`` with
``V(θ) = [[sin θ/θ, -(1-cos θ)/θ], [(1-cos θ)/θ, sin θ/θ]]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from vind.errors import GeometryError
from vind.geometry.angles import wrap_angle
from vind.geometry.checks import FloatArray, as_float_array, as_vectors
from vind.geometry.se3 import Transform3D

__all__ = ["Transform2D", "rotation_2d", "se2_adjoint", "se2_exp", "se2_log"]

_SMALL_ANGLE = 1e-4
"""Below this angle (rad) the V-matrix coefficients use Taylor series."""


def rotation_2d(yaw_rad: ArrayLike) -> FloatArray:
    """Planar rotation matrix ``[[cos, -sin], [sin, cos]]``.

    Args:
        yaw_rad: Angle(s) (rad), shape ``(...)``.

    Returns:
        Rotation matrix(ces), shape ``(..., 2, 2)``.
    """
    a = as_float_array(yaw_rad, "yaw_rad")
    c, s = np.cos(a), np.sin(a)
    return np.stack([c, -s, s, c], axis=-1).reshape((*a.shape, 2, 2))


def _v_coefficients(theta: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``A = sin θ/θ`` and ``B = (1 - cos θ)/θ``, shape ``(...)``."""
    small = np.abs(theta) < _SMALL_ANGLE
    safe = np.where(small, 1.0, theta)
    t2 = theta * theta
    A = np.where(small, 1.0 - t2 / 6.0 + t2 * t2 / 120.0, np.sin(safe) / safe)
    B = np.where(
        small,
        theta * (0.5 - t2 / 24.0 + t2 * t2 / 720.0),
        2.0 * np.sin(0.5 * safe) ** 2 / safe,
    )
    return A, B


def se2_exp(xi: ArrayLike) -> FloatArray:
    """SE(2) exponential of twist(s) ``ξ = (ρx, ρy, θ)``.

    Args:
        xi: Twist(s), shape ``(..., 3)``: translation part (m), then angle (rad).

    Returns:
        Homogeneous transform(s), shape ``(..., 3, 3)``.

    Raises:
        GeometryError: Wrong shape or non-finite values.
    """
    x = as_vectors(xi, 3, "xi")
    theta = x[..., 2]
    A, B = _v_coefficients(theta)
    T = np.zeros((*x.shape[:-1], 3, 3))
    T[..., :2, :2] = rotation_2d(theta)
    T[..., 0, 2] = A * x[..., 0] - B * x[..., 1]
    T[..., 1, 2] = B * x[..., 0] + A * x[..., 1]
    T[..., 2, 2] = 1.0
    return T


def _as_homogeneous_2d(T: ArrayLike, name: str, atol: float | None) -> FloatArray:
    M = as_float_array(T, name)
    if M.ndim < 2 or M.shape[-2:] != (3, 3):
        raise GeometryError(f"{name}: expected shape (..., 3, 3), got {M.shape}")
    if atol is not None:
        R = M[..., :2, :2]
        ortho = np.max(np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(2)), axis=(-2, -1))
        det = np.linalg.det(R)
        bottom = np.abs(M[..., 2, :] - np.array([0.0, 0.0, 1.0])).max(axis=-1)
        bad = (ortho > atol) | (np.abs(det - 1.0) > atol) | (bottom > atol)
        if np.any(bad):
            i = int(np.argmax(bad.reshape(-1)))
            raise GeometryError(
                f"{name}: expected a 2D rigid transform [[R, t], [0, 0, 1]] with R a rotation "
                f"(tolerance {atol:g}), got max |RᵀR - I| = {float(ortho.reshape(-1)[i]):.3g}, "
                f"det R = {float(det.reshape(-1)[i]):.6g}, last row "
                f"{np.array2string(M.reshape(-1, 3, 3)[i, 2], precision=6)}"
            )
    return M


def se2_log(T: ArrayLike, atol: float | None = 1e-6) -> FloatArray:
    """SE(2) logarithm: the twist ``(ρx, ρy, θ)``, ``θ`` in [-π, π), with ``se2_exp(ξ) == T``.

    Args:
        T: Homogeneous transform(s), shape ``(..., 3, 3)``.
        atol: Tolerance for the rigid-transform check; ``None`` skips it.

    Returns:
        Twist(s), shape ``(..., 3)``.

    Raises:
        GeometryError: Wrong shape, non-finite values, or (with ``atol``) not a rigid transform.
    """
    M = _as_homogeneous_2d(T, "T", atol)
    theta = wrap_angle(np.arctan2(M[..., 1, 0], M[..., 0, 0]))
    A, B = _v_coefficients(theta)
    # V⁻¹ = [[A, B], [-B, A]] / (A² + B²); A² + B² = 2(1 - cos θ)/θ² ∈ [4/π², 1].
    den = A * A + B * B
    tx, ty = M[..., 0, 2], M[..., 1, 2]
    return np.stack([(A * tx + B * ty) / den, (-B * tx + A * ty) / den, theta], axis=-1)


def se2_adjoint(T: ArrayLike, atol: float | None = 1e-6) -> FloatArray:
    """Adjoint ``Ad_T = [[R, (t_y, -t_x)ᵀ], [0, 1]]`` for twists ordered ``(ρx, ρy, θ)``.

    Args:
        T: Homogeneous transform(s), shape ``(..., 3, 3)``.
        atol: Tolerance for the rigid-transform check; ``None`` skips it.

    Returns:
        Adjoint(s), shape ``(..., 3, 3)``: ``T exp(ξ) T⁻¹ = exp(Ad_T ξ)``.
    """
    M = _as_homogeneous_2d(T, "T", atol)
    Ad = np.zeros_like(M)
    Ad[..., :2, :2] = M[..., :2, :2]
    Ad[..., 0, 2] = M[..., 1, 2]
    Ad[..., 1, 2] = -M[..., 0, 2]
    Ad[..., 2, 2] = 1.0
    return Ad


@dataclass(frozen=True, eq=False, slots=True)
class Transform2D:
    """A planar rigid transform ``T_a_b`` of SE(2): ``p_a = R(yaw) p_b + t_a_b``.

    Immutable; ``yaw_rad`` is wrapped to [-π, π) and ``translation`` is a read-only copy.

    Attributes:
        yaw_rad: Rotation from b to a (rad), counter-clockwise about +z.
        translation: ``t_a_b`` (m), shape ``(2,)``: the origin of b expressed in a.

    Example:
        >>> T_odom_base = Transform2D(math.pi / 2, [1.0, 0.0])
        >>> T_base_laser = Transform2D(0.0, [0.2, 0.0])
        >>> (T_odom_base @ T_base_laser).translation
        array([1. , 0.2])
    """

    yaw_rad: float
    translation: FloatArray

    def __post_init__(self) -> None:
        yaw = as_float_array(self.yaw_rad, "yaw_rad")
        if yaw.shape != ():
            raise GeometryError(f"yaw_rad: expected a scalar, got shape {yaw.shape}")
        t = as_vectors(self.translation, 2, "translation")
        if t.shape != (2,):
            raise GeometryError(f"translation: expected shape (2,), got {t.shape}")
        t = t.copy()
        t.flags.writeable = False
        object.__setattr__(self, "yaw_rad", wrap_angle(float(yaw)))
        object.__setattr__(self, "translation", t)

    @classmethod
    def identity(cls) -> Transform2D:
        """The identity transform ``T_a_a``."""
        return cls(0.0, np.zeros(2))

    @classmethod
    def from_rotation(cls, rotation: ArrayLike, translation: ArrayLike) -> Transform2D:
        """Builds from a 2×2 rotation matrix and a translation (m, (2,)).

        Raises:
            GeometryError: ``rotation`` is not a 2×2 rotation within 1e-6.
        """
        R = as_float_array(rotation, "rotation")
        if R.shape != (2, 2):
            raise GeometryError(f"rotation: expected shape (2, 2), got {R.shape}")
        M = np.eye(3)
        M[:2, :2] = R
        _as_homogeneous_2d(M, "rotation (as part of T)", 1e-6)
        return cls(math.atan2(R[1, 0], R[0, 0]), as_float_array(translation, "translation"))

    @classmethod
    def from_matrix(cls, T: ArrayLike, atol: float = 1e-6) -> Transform2D:
        """Builds from a 3×3 homogeneous matrix ``[[R, t], [0, 0, 1]]``.

        Raises:
            GeometryError: Not a 3×3 rigid transform within ``atol``.
        """
        M = _as_homogeneous_2d(T, "T", atol)
        if M.shape != (3, 3):
            raise GeometryError(f"T: expected shape (3, 3), got {M.shape}")
        return cls(math.atan2(M[1, 0], M[0, 0]), M[:2, 2])

    @classmethod
    def exp(cls, xi: ArrayLike) -> Transform2D:
        """SE(2) exponential of one twist ``(ρx, ρy, θ)``; see :func:`se2_exp`."""
        x = as_vectors(xi, 3, "xi")
        if x.shape != (3,):
            raise GeometryError(f"xi: expected shape (3,), got {x.shape}")
        return cls.from_matrix(se2_exp(x), atol=1e-6)

    def log(self) -> FloatArray:
        """SE(2) logarithm, the twist ``(ρx, ρy, θ)``; see :func:`se2_log`."""
        return se2_log(self.as_matrix(), atol=None)

    @property
    def rotation(self) -> FloatArray:
        """``R_a_b``, shape ``(2, 2)``."""
        return rotation_2d(self.yaw_rad)

    def as_matrix(self) -> FloatArray:
        """The 3×3 homogeneous matrix ``[[R, t], [0, 0, 1]]``."""
        M = np.eye(3)
        M[:2, :2] = self.rotation
        M[:2, 2] = self.translation
        return M

    def adjoint(self) -> FloatArray:
        """The 3×3 adjoint for twists ordered ``(ρx, ρy, θ)``; see :func:`se2_adjoint`."""
        return se2_adjoint(self.as_matrix(), atol=None)

    def inverse(self) -> Transform2D:
        """``T_b_a`` for ``T_a_b``: ``(-yaw, -Rᵀ t)``."""
        return Transform2D(-self.yaw_rad, -(self.rotation.T @ self.translation))

    def __matmul__(self, other: Transform2D) -> Transform2D:
        """Composition ``T_a_b @ T_b_c = T_a_c``."""
        if not isinstance(other, Transform2D):
            return NotImplemented
        return Transform2D(
            self.yaw_rad + other.yaw_rad, self.rotation @ other.translation + self.translation
        )

    def apply(self, points: ArrayLike) -> FloatArray:
        """Maps point(s) from frame b to frame a.

        Args:
            points: Point(s) in frame b (m), shape ``(..., 2)``, e.g. ``(N, 2)``.

        Returns:
            The point(s) in frame a, same shape.

        Raises:
            GeometryError: Wrong shape or non-finite values.
        """
        p = as_vectors(points, 2, "points")
        return p @ self.rotation.T + self.translation

    def allclose(self, other: Transform2D, atol: float = 1e-9) -> bool:
        """Tells whether yaw (modulo 2π) and translation agree within ``atol``."""
        return bool(
            abs(wrap_angle(self.yaw_rad - other.yaw_rad)) <= atol
            and np.allclose(self.translation, other.translation, rtol=0.0, atol=atol)
        )

    def as_transform3d(self) -> Transform3D:
        """The same motion in 3D: rotation about z, ``z = 0``."""
        R = np.eye(3)
        R[:2, :2] = self.rotation
        return Transform3D(R, np.array([self.translation[0], self.translation[1], 0.0]))

    def __repr__(self) -> str:
        t = np.array2string(self.translation, precision=6, separator=", ")
        return f"Transform2D(yaw_rad={self.yaw_rad:.6f}, translation={t})"
