"""Rigid transforms in 3D: :class:`Transform3D` and the SE(3) exponential/logarithm.

Convention: ``T_a_b`` maps points expressed in frame b into frame a,
``p_a = T_a_b.apply(p_b) = R_a_b p_b + t_a_b``, so that ``T_a_b @ T_b_c == T_a_c`` and
``T_a_b.inverse() == T_b_a``. ``t_a_b`` is the origin of b expressed in a.

Tangent vectors (twists) are ordered translation first, ``ξ = (ρ, φ)`` with ``ρ`` in metres and
``φ`` a rotation vector in radians, the order of the ROS 6×6 covariance (x, y, z, rx, ry, rz).
``exp(ξ) = [[exp(φ), J_l(φ) ρ], [0, 1]]``; perturbations are applied on the right,
``T ⊕ δ = T exp(δ)``, unless a function says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from vind.errors import GeometryError
from vind.geometry.checks import (
    ROTATION_ATOL,
    FloatArray,
    as_float_array,
    as_rotation_matrix,
    as_vectors,
)
from vind.geometry.quaternions import (
    euler_zyx_from_matrix,
    matrix_from_euler_zyx,
    matrix_from_quat,
    quat_from_matrix,
)
from vind.geometry.so3 import (
    skew,
    so3_exp,
    so3_left_jacobian,
    so3_left_jacobian_inverse,
    so3_log,
)

__all__ = ["Transform3D", "se3_adjoint", "se3_exp", "se3_log"]


def _frozen(a: FloatArray) -> FloatArray:
    out = np.array(a, dtype=np.float64, copy=True)
    out.flags.writeable = False
    return out


def _as_homogeneous(T: ArrayLike, name: str, atol: float | None) -> FloatArray:
    M = as_float_array(T, name)
    if M.ndim < 2 or M.shape[-2:] != (4, 4):
        raise GeometryError(f"{name}: expected shape (..., 4, 4), got {M.shape}")
    bottom = M[..., 3, :]
    if atol is not None and np.any(np.abs(bottom - np.array([0.0, 0.0, 0.0, 1.0])) > atol):
        raise GeometryError(
            f"{name}: expected a homogeneous transform with last row (0, 0, 0, 1), got "
            f"{np.array2string(bottom.reshape(-1, 4)[0], precision=6)}"
        )
    as_rotation_matrix(M[..., :3, :3], f"{name}[..., :3, :3]", atol)
    return M


def se3_exp(xi: ArrayLike) -> FloatArray:
    """SE(3) exponential of twist(s) ``ξ = (ρ, φ)``.

    Args:
        xi: Twist(s), shape ``(..., 6)``: translation part ``ρ`` (m), rotation vector ``φ``
            (rad).

    Returns:
        Homogeneous transform(s) ``[[exp(φ), J_l(φ) ρ], [0, 1]]``, shape ``(..., 4, 4)``.

    Raises:
        GeometryError: Wrong shape or non-finite values.
    """
    x = as_vectors(xi, 6, "xi")
    rho, phi = x[..., :3], x[..., 3:]
    T = np.zeros((*x.shape[:-1], 4, 4))
    T[..., :3, :3] = so3_exp(phi)
    T[..., :3, 3] = (so3_left_jacobian(phi) @ rho[..., None])[..., 0]
    T[..., 3, 3] = 1.0
    return T


def se3_log(T: ArrayLike, atol: float | None = ROTATION_ATOL) -> FloatArray:
    """SE(3) logarithm: the twist ``ξ = (ρ, φ)`` with ``se3_exp(ξ) == T``, ``|φ| <= π``.

    Args:
        T: Homogeneous transform(s), shape ``(..., 4, 4)``.
        atol: Tolerance for the rotation and last-row checks; ``None`` skips them.

    Returns:
        Twist(s), shape ``(..., 6)``: ``ρ = J_l⁻¹(φ) t`` (m), then ``φ`` (rad).

    Raises:
        GeometryError: Wrong shape, non-finite values, or (with ``atol``) not a rigid transform.
    """
    M = _as_homogeneous(T, "T", atol)
    phi = so3_log(M[..., :3, :3], atol=None)
    rho = (so3_left_jacobian_inverse(phi) @ M[..., :3, 3:4])[..., 0]
    return np.concatenate([rho, phi], axis=-1)


def se3_adjoint(T: ArrayLike, atol: float | None = ROTATION_ATOL) -> FloatArray:
    """Adjoint matrix ``Ad_T = [[R, [t]× R], [0, R]]`` for twists ordered ``(ρ, φ)``.

    ``T exp(ξ) T⁻¹ = exp(Ad_T ξ)``; a covariance ``Σ`` of a right perturbation becomes the
    covariance ``Ad_T Σ Ad_Tᵀ`` of the equivalent left perturbation.

    Args:
        T: Homogeneous transform(s), shape ``(..., 4, 4)``.
        atol: Tolerance for the rotation and last-row checks; ``None`` skips them.

    Returns:
        Adjoint(s), shape ``(..., 6, 6)``.

    Raises:
        GeometryError: Wrong shape, non-finite values, or (with ``atol``) not a rigid transform.
    """
    M = _as_homogeneous(T, "T", atol)
    R = M[..., :3, :3]
    Ad = np.zeros((*M.shape[:-2], 6, 6))
    Ad[..., :3, :3] = R
    Ad[..., 3:, 3:] = R
    Ad[..., :3, 3:] = skew(M[..., :3, 3]) @ R
    return Ad


@dataclass(frozen=True, eq=False, slots=True)
class Transform3D:
    """A rigid transform ``T_a_b`` of SE(3): ``p_a = R_a_b p_b + t_a_b``.

    Immutable; the arrays are read-only copies. Compose with ``@``
    (``T_a_b @ T_b_c == T_a_c``) and map points with :meth:`apply`.

    Attributes:
        rotation: ``R_a_b``, shape ``(3, 3)``, a rotation matrix.
        translation: ``t_a_b`` (m), shape ``(3,)``: the origin of frame b expressed in frame a.

    Example:
        >>> T_world_body = Transform3D.from_euler_zyx(0.5, 0.0, 0.0, [1.0, 2.0, 0.0])
        >>> T_body_camera = Transform3D.from_quat([1.0, 0.0, 0.0, 0.0], [0.1, 0.0, 0.2])
        >>> T_world_camera = T_world_body @ T_body_camera
        >>> p_world = T_world_camera.apply([[0.0, 0.0, 1.0]])
    """

    rotation: FloatArray
    translation: FloatArray

    def __post_init__(self) -> None:
        R = as_rotation_matrix(self.rotation, "rotation", ROTATION_ATOL)
        if R.shape != (3, 3):
            raise GeometryError(f"rotation: expected shape (3, 3), got {R.shape}")
        t = as_vectors(self.translation, 3, "translation")
        if t.shape != (3,):
            raise GeometryError(f"translation: expected shape (3,), got {t.shape}")
        object.__setattr__(self, "rotation", _frozen(R))
        object.__setattr__(self, "translation", _frozen(t))

    @classmethod
    def _unchecked(cls, R: FloatArray, t: FloatArray) -> Transform3D:
        """Builds from arrays already known to be valid (composition, inverse)."""
        obj = object.__new__(cls)
        object.__setattr__(obj, "rotation", _frozen(R))
        object.__setattr__(obj, "translation", _frozen(t))
        return obj

    @classmethod
    def identity(cls) -> Transform3D:
        """The identity transform ``T_a_a``."""
        return cls._unchecked(np.eye(3), np.zeros(3))

    @classmethod
    def from_quat(cls, q_wxyz: ArrayLike, translation: ArrayLike = (0.0, 0.0, 0.0)) -> Transform3D:
        """Builds ``T_a_b`` from ``q_a_b`` (w, x, y, z; normalised) and ``t_a_b`` (m, (3,))."""
        R = matrix_from_quat(q_wxyz)
        if R.shape != (3, 3):
            raise GeometryError(f"q_wxyz: expected shape (4,), got {(*R.shape[:-2], 4)}")
        return cls(R, as_float_array(translation, "translation"))

    @classmethod
    def from_euler_zyx(
        cls,
        yaw_rad: float,
        pitch_rad: float,
        roll_rad: float,
        translation: ArrayLike = (0.0, 0.0, 0.0),
    ) -> Transform3D:
        """Builds ``T_a_b`` from ZYX Euler angles (rad) of ``R_a_b`` and ``t_a_b`` (m)."""
        R = matrix_from_euler_zyx(yaw_rad, pitch_rad, roll_rad)
        if R.shape != (3, 3):
            raise GeometryError(f"Euler angles: expected scalars, got shape {R.shape[:-2]}")
        return cls(R, as_float_array(translation, "translation"))

    @classmethod
    def from_rotvec(
        cls, rotvec_rad: ArrayLike, translation: ArrayLike = (0.0, 0.0, 0.0)
    ) -> Transform3D:
        """Builds ``T_a_b`` from the rotation vector (rad, (3,)) of ``R_a_b`` and ``t_a_b``."""
        return cls(so3_exp(rotvec_rad), as_float_array(translation, "translation"))

    @classmethod
    def from_matrix(cls, T: ArrayLike, atol: float = ROTATION_ATOL) -> Transform3D:
        """Builds from a 4×4 homogeneous matrix ``[[R, t], [0, 1]]``.

        Raises:
            GeometryError: Not a 4×4 rigid transform within ``atol``.
        """
        M = _as_homogeneous(T, "T", atol)
        if M.shape != (4, 4):
            raise GeometryError(f"T: expected shape (4, 4), got {M.shape}")
        return cls(M[:3, :3], M[:3, 3])

    @classmethod
    def exp(cls, xi: ArrayLike) -> Transform3D:
        """SE(3) exponential of one twist ``ξ = (ρ, φ)``, shape ``(6,)``; see :func:`se3_exp`."""
        x = as_vectors(xi, 6, "xi")
        if x.shape != (6,):
            raise GeometryError(f"xi: expected shape (6,), got {x.shape}")
        M = se3_exp(x)
        return cls._unchecked(M[:3, :3], M[:3, 3])

    def log(self) -> FloatArray:
        """SE(3) logarithm, the twist ``(ρ, φ)`` of shape ``(6,)``; see :func:`se3_log`."""
        return se3_log(self.as_matrix(), atol=None)

    @property
    def quat_wxyz(self) -> FloatArray:
        """``q_a_b`` (w, x, y, z), unit, ``w >= 0``, shape ``(4,)``."""
        return quat_from_matrix(self.rotation, atol=None)

    def euler_zyx(self) -> tuple[float, float, float]:
        """ZYX Euler angles ``(yaw, pitch, roll)`` (rad) of ``R_a_b``."""
        yaw, pitch, roll = euler_zyx_from_matrix(self.rotation, atol=None)
        return float(yaw), float(pitch), float(roll)

    def as_matrix(self) -> FloatArray:
        """The 4×4 homogeneous matrix ``[[R, t], [0, 1]]``."""
        M = np.eye(4)
        M[:3, :3] = self.rotation
        M[:3, 3] = self.translation
        return M

    def adjoint(self) -> FloatArray:
        """The 6×6 adjoint for twists ordered ``(ρ, φ)``; see :func:`se3_adjoint`."""
        return se3_adjoint(self.as_matrix(), atol=None)

    def inverse(self) -> Transform3D:
        """``T_b_a`` for ``T_a_b``: ``(Rᵀ, -Rᵀ t)``."""
        Rt = self.rotation.T
        return Transform3D._unchecked(Rt, -(Rt @ self.translation))

    def __matmul__(self, other: Transform3D) -> Transform3D:
        """Composition ``T_a_b @ T_b_c = T_a_c``."""
        if not isinstance(other, Transform3D):
            return NotImplemented
        return Transform3D._unchecked(
            self.rotation @ other.rotation, self.rotation @ other.translation + self.translation
        )

    def apply(self, points: ArrayLike) -> FloatArray:
        """Maps point(s) from frame b to frame a: ``p_a = R p_b + t``.

        Args:
            points: Point(s) in frame b (m), shape ``(..., 3)``, e.g. ``(N, 3)``.

        Returns:
            The point(s) in frame a, same shape.

        Raises:
            GeometryError: Wrong shape or non-finite values.
        """
        p = as_vectors(points, 3, "points")
        return p @ self.rotation.T + self.translation

    def rotate(self, vectors: ArrayLike) -> FloatArray:
        """Rotates free vector(s) (velocities, directions) from b to a: ``v_a = R v_b``.

        Args:
            vectors: Vector(s) in frame b, shape ``(..., 3)``.

        Returns:
            The vector(s) in frame a, same shape.
        """
        v = as_vectors(vectors, 3, "vectors")
        return v @ self.rotation.T

    def allclose(self, other: Transform3D, atol: float = 1e-9) -> bool:
        """Tells whether both rotation and translation agree element-wise within ``atol``."""
        return bool(
            np.allclose(self.rotation, other.rotation, rtol=0.0, atol=atol)
            and np.allclose(self.translation, other.translation, rtol=0.0, atol=atol)
        )

    def __repr__(self) -> str:
        q = np.array2string(self.quat_wxyz, precision=6, separator=", ")
        t = np.array2string(self.translation, precision=6, separator=", ")
        return f"Transform3D(q_wxyz={q}, translation={t})"
