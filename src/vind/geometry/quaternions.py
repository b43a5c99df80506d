"""Unit quaternions (w, x, y, z) and conversions between rotation representations.

Conventions (see ``docs/conventions.md``):

- Quaternions are Hamilton quaternions stored (w, x, y, z); names say so (``q_wxyz``). ROS and
  scipy store (x, y, z, w): convert with :func:`quat_wxyz_from_xyzw` /
  :func:`quat_xyzw_from_wxyz` at the boundary only.
- ``q_a_b`` rotates vectors from frame b into frame a: ``v_a = quat_rotate(q_a_b, v_b)``, and
  ``q_a_b ⊗ q_b_c = q_a_c``, matching ``R_a_b @ R_b_c = R_a_c`` for
  ``R = matrix_from_quat(q)`` (active rotation, not the passive/JPL convention).
- Euler angles are intrinsic Z-Y'-X'' (yaw ψ, pitch θ, roll φ): ``R = Rz(ψ) Ry(θ) Rx(φ)``.
- Rotation vectors (axis × angle, rad) are the SO(3) logarithm; angle in [0, π].

Every function is vectorised over leading dimensions: shapes ``(..., 4)``, ``(..., 3, 3)``,
``(..., 3)``, broadcasting where two arguments meet.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from vind.geometry.angles import _wrap
from vind.geometry.checks import (
    ROTATION_ATOL,
    FloatArray,
    as_float_array,
    as_quat_wxyz,
    as_rotation_matrix,
    as_vectors,
)

__all__ = [
    "euler_zyx_from_matrix",
    "euler_zyx_from_quat",
    "matrix_from_euler_zyx",
    "matrix_from_quat",
    "matrix_from_rotvec",
    "quat_canonical",
    "quat_conjugate",
    "quat_from_euler_zyx",
    "quat_from_matrix",
    "quat_from_rotvec",
    "quat_identity",
    "quat_inverse",
    "quat_multiply",
    "quat_normalize",
    "quat_rotate",
    "quat_slerp",
    "quat_wxyz_from_xyzw",
    "quat_xyzw_from_wxyz",
    "rotation_angle_between",
    "rotvec_from_matrix",
    "rotvec_from_quat",
]

_SMALL_ANGLE = 1e-4
"""Below this angle (rad) the half-angle ratios use their Taylor series (error < 1e-20)."""

_GIMBAL_LOCK = 1e-12
"""Below this |cos(pitch/2) ∓ sin(pitch/2)| the ZYX decomposition sets roll = 0 (gimbal lock)."""


def quat_identity(shape: tuple[int, ...] = ()) -> FloatArray:
    """Identity quaternion(s) (1, 0, 0, 0).

    Args:
        shape: Leading shape; the result has shape ``(*shape, 4)``.

    Returns:
        The identity quaternion(s), (w, x, y, z).
    """
    q = np.zeros((*shape, 4))
    q[..., 0] = 1.0
    return q


def quat_multiply(p_wxyz: ArrayLike, q_wxyz: ArrayLike) -> FloatArray:
    """Hamilton product ``p ⊗ q``.

    With ``p = q_a_b`` and ``q = q_b_c`` the product is ``q_a_c``.

    Args:
        p_wxyz: Left quaternion(s), shape ``(..., 4)``.
        q_wxyz: Right quaternion(s), shape ``(..., 4)``; broadcasts with ``p_wxyz``.

    Returns:
        The product, shape ``(..., 4)`` (unit when both inputs are unit).

    Raises:
        GeometryError: Wrong shapes or non-finite values.
    """
    p = as_vectors(p_wxyz, 4, "p_wxyz")
    q = as_vectors(q_wxyz, 4, "q_wxyz")
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quat_conjugate(q_wxyz: ArrayLike) -> FloatArray:
    """Conjugate ``(w, -x, -y, -z)``; the inverse of a unit quaternion.

    Args:
        q_wxyz: Quaternion(s), shape ``(..., 4)``.

    Returns:
        The conjugate(s), shape ``(..., 4)``.

    Raises:
        GeometryError: Wrong shape or non-finite values.
    """
    q = as_vectors(q_wxyz, 4, "q_wxyz").copy()
    q[..., 1:] *= -1.0
    return q


def quat_inverse(q_wxyz: ArrayLike) -> FloatArray:
    """Multiplicative inverse ``q* / |q|²`` (equal to the conjugate for a unit quaternion).

    Args:
        q_wxyz: Non-zero quaternion(s), shape ``(..., 4)``.

    Returns:
        The inverse(s), shape ``(..., 4)``: ``q_b_a`` for ``q_a_b``.

    Raises:
        GeometryError: Wrong shape, non-finite values or a zero quaternion.
    """
    q = as_quat_wxyz(q_wxyz)
    out: FloatArray = quat_conjugate(q) / np.sum(q * q, axis=-1, keepdims=True)
    return out


def quat_normalize(q_wxyz: ArrayLike) -> FloatArray:
    """Scales quaternion(s) to unit norm.

    Args:
        q_wxyz: Non-zero quaternion(s), shape ``(..., 4)``.

    Returns:
        Unit quaternion(s), shape ``(..., 4)``; the sign is kept (see :func:`quat_canonical`).

    Raises:
        GeometryError: Wrong shape, non-finite values or a zero quaternion.
    """
    q = as_quat_wxyz(q_wxyz)
    out: FloatArray = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return out


def quat_canonical(q_wxyz: ArrayLike) -> FloatArray:
    """Chooses the representative of ``±q`` with ``w > 0`` (ties: first non-zero of x, y, z > 0).

    ``q`` and ``-q`` are the same rotation; the canonical sign makes comparisons and hashing
    deterministic. The quaternion is not normalised.

    Args:
        q_wxyz: Quaternion(s), shape ``(..., 4)``.

    Returns:
        Quaternion(s) of the same rotation with a canonical sign, shape ``(..., 4)``.

    Raises:
        GeometryError: Wrong shape or non-finite values.
    """
    q = as_vectors(q_wxyz, 4, "q_wxyz")
    first_nonzero = np.argmax(q != 0.0, axis=-1)
    lead = np.take_along_axis(q, first_nonzero[..., None], axis=-1)
    return np.where(lead < 0.0, -q, q)


def quat_rotate(q_wxyz: ArrayLike, v: ArrayLike) -> FloatArray:
    """Rotates vector(s): ``v_a = q_a_b ⊗ (0, v_b) ⊗ q_a_b*``.

    Args:
        q_wxyz: Rotation(s) ``q_a_b``, shape ``(..., 4)``; normalised internally.
        v: Vector(s) in frame b, shape ``(..., 3)``; broadcasts with ``q_wxyz``.

    Returns:
        The vector(s) in frame a, shape ``(..., 3)``.

    Raises:
        GeometryError: Wrong shapes, non-finite values or a zero quaternion.
    """
    q = quat_normalize(q_wxyz)
    vec = as_vectors(v, 3, "v")
    w = q[..., :1]
    u = q[..., 1:]
    # v' = v + 2 w (u × v) + 2 u × (u × v)
    uv = np.cross(u, vec)
    return vec + 2.0 * (w * uv + np.cross(u, uv))


def matrix_from_quat(q_wxyz: ArrayLike) -> FloatArray:
    """Rotation matrix ``R_a_b`` of quaternion ``q_a_b``.

    A non-unit quaternion is normalised (the formula divides by ``|q|²``).

    Args:
        q_wxyz: Quaternion(s), shape ``(..., 4)``.

    Returns:
        Rotation matrix(ces), shape ``(..., 3, 3)``.

    Raises:
        GeometryError: Wrong shape, non-finite values or a zero quaternion.
    """
    q = as_quat_wxyz(q_wxyz)
    w, x, y, z = np.moveaxis(q, -1, 0)
    s = 2.0 / np.sum(q * q, axis=-1)
    xx, yy, zz = s * x * x, s * y * y, s * z * z
    xy, xz, yz = s * x * y, s * x * z, s * y * z
    wx, wy, wz = s * w * x, s * w * y, s * w * z
    R = np.stack(
        [
            1.0 - (yy + zz),
            xy - wz,
            xz + wy,
            xy + wz,
            1.0 - (xx + zz),
            yz - wx,
            xz - wy,
            yz + wx,
            1.0 - (xx + yy),
        ],
        axis=-1,
    )
    return R.reshape((*q.shape[:-1], 3, 3))


def quat_from_matrix(R: ArrayLike, atol: float | None = ROTATION_ATOL) -> FloatArray:
    """Unit quaternion of a rotation matrix, by Shepperd's method in Markley's form.

    For each matrix, the largest of ``(trace, R00, R11, R22)`` selects which of four
    algebraically equal formulas to use, so that no division by a small number occurs (stable
    at every angle including π). A slightly non-orthonormal input gives the quaternion of a
    nearby rotation (Markley 2008).

    Args:
        R: Rotation matrix(ces) ``R_a_b``, shape ``(..., 3, 3)``.
        atol: Tolerance for the SO(3) check; ``None`` skips it.

    Returns:
        ``q_a_b`` (w, x, y, z), unit norm, canonical sign (``w >= 0``), shape ``(..., 4)``.

    Raises:
        GeometryError: Wrong shape, non-finite values, or (with ``atol``) not a rotation.
    """
    M = as_rotation_matrix(R, "R", atol)
    if M.ndim == 2:
        return _quat_from_one_matrix(M.tolist())
    m00, m01, m02 = M[..., 0, 0], M[..., 0, 1], M[..., 0, 2]
    m10, m11, m12 = M[..., 1, 0], M[..., 1, 1], M[..., 1, 2]
    m20, m21, m22 = M[..., 2, 0], M[..., 2, 1], M[..., 2, 2]
    tr = m00 + m11 + m22
    candidates = np.stack(
        [
            np.stack([1.0 + tr, m21 - m12, m02 - m20, m10 - m01], axis=-1),
            np.stack([m21 - m12, 1.0 + 2.0 * m00 - tr, m01 + m10, m02 + m20], axis=-1),
            np.stack([m02 - m20, m01 + m10, 1.0 + 2.0 * m11 - tr, m12 + m21], axis=-1),
            np.stack([m10 - m01, m02 + m20, m12 + m21, 1.0 + 2.0 * m22 - tr], axis=-1),
        ],
        axis=-2,
    )
    choice = np.argmax(np.stack([tr, m00, m11, m22], axis=-1), axis=-1)
    q = np.take_along_axis(candidates, choice[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return quat_canonical(q)


def _quat_from_one_matrix(M: list[list[float]]) -> FloatArray:
    """:func:`quat_from_matrix`'s formulas and choice for one matrix, in scalars: a filter
    publishing an estimate converts one matrix at a time, where building the four candidate
    stacks costs ten times the arithmetic."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = M
    tr = m00 + m11 + m22
    # np.argmax's choice: the first of the largest
    lead = max(tr, m00, m11, m22)
    if tr == lead:
        q = (1.0 + tr, m21 - m12, m02 - m20, m10 - m01)
    elif m00 == lead:
        q = (m21 - m12, 1.0 + 2.0 * m00 - tr, m01 + m10, m02 + m20)
    elif m11 == lead:
        q = (m02 - m20, m01 + m10, 1.0 + 2.0 * m11 - tr, m12 + m21)
    else:
        q = (m10 - m01, m02 + m20, m12 + m21, 1.0 + 2.0 * m22 - tr)
    out = np.array(q, dtype=np.float64)
    out /= np.linalg.norm(out)
    first = next((v for v in out.tolist() if v != 0.0), 0.0)
    return -out if first < 0.0 else out


def quat_from_euler_zyx(
    yaw_rad: ArrayLike, pitch_rad: ArrayLike, roll_rad: ArrayLike
) -> FloatArray:
    """Quaternion of intrinsic ZYX Euler angles: ``q = qz(yaw) ⊗ qy(pitch) ⊗ qx(roll)``.

    Args:
        yaw_rad: Rotation about z (rad), any shape; the three arguments broadcast.
        pitch_rad: Rotation about the new y (rad).
        roll_rad: Rotation about the newest x (rad).

    Returns:
        Unit quaternion(s) (w, x, y, z), shape ``(*broadcast_shape, 4)``.

    Raises:
        GeometryError: Non-finite angles.
    """
    yaw = as_float_array(yaw_rad, "yaw_rad") * 0.5
    pitch = as_float_array(pitch_rad, "pitch_rad") * 0.5
    roll = as_float_array(roll_rad, "roll_rad") * 0.5
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    return np.stack(
        np.broadcast_arrays(
            cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr,
        ),
        axis=-1,
    )


def matrix_from_euler_zyx(
    yaw_rad: ArrayLike, pitch_rad: ArrayLike, roll_rad: ArrayLike
) -> FloatArray:
    """Rotation matrix ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``.

    Args:
        yaw_rad: Rotation about z (rad), any shape; the three arguments broadcast.
        pitch_rad: Rotation about the new y (rad).
        roll_rad: Rotation about the newest x (rad).

    Returns:
        Rotation matrix(ces), shape ``(*broadcast_shape, 3, 3)``.

    Raises:
        GeometryError: Non-finite angles.
    """
    yaw, pitch, roll = np.broadcast_arrays(
        as_float_array(yaw_rad, "yaw_rad"),
        as_float_array(pitch_rad, "pitch_rad"),
        as_float_array(roll_rad, "roll_rad"),
    )
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    R = np.stack(
        [
            cy * cp,
            cy * sp * sr - sy * cr,
            cy * sp * cr + sy * sr,
            sy * cp,
            sy * sp * sr + cy * cr,
            sy * sp * cr - cy * sr,
            -sp,
            cp * sr,
            cp * cr,
        ],
        axis=-1,
    )
    return R.reshape((*yaw.shape, 3, 3))


def euler_zyx_from_quat(q_wxyz: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Intrinsic ZYX Euler angles (yaw, pitch, roll) of a quaternion.

    Ranges: yaw and roll in [-π, π), pitch in [-π/2, π/2]. Computed from half-angle sums and
    differences (Bernardes & Viollet, PLoS ONE 17(11), 2022), so that the angles reproduce the
    rotation to rounding even next to gimbal lock. At gimbal lock (``|pitch| = π/2``) only
    ``yaw ∓ roll`` is defined: roll is set to 0 and yaw carries the rotation about the
    vertical (as scipy does).

    With half angles ``(a, b, c) = (yaw, pitch, roll)/2``:
    ``w + y = (cos b + sin b) cos(a - c)``, ``z - x = (cos b + sin b) sin(a - c)``,
    ``w - y = (cos b - sin b) cos(a + c)``, ``z + x = (cos b - sin b) sin(a + c)``.

    Args:
        q_wxyz: Quaternion(s), shape ``(..., 4)``; normalised internally.

    Returns:
        ``(yaw_rad, pitch_rad, roll_rad)``, each of shape ``(...)``.

    Raises:
        GeometryError: Wrong shape, non-finite values or a zero quaternion.
    """
    q = quat_normalize(q_wxyz)
    w, x, y, z = np.moveaxis(q, -1, 0)
    plus = np.hypot(w + y, z - x)  # |cos b + sin b| = √2 cos(b - π/4)
    minus = np.hypot(w - y, z + x)  # |cos b - sin b| = √2 cos(b + π/4)
    pitch = np.arctan2(0.5 * (plus * plus - minus * minus), plus * minus)
    half_diff = np.arctan2(z - x, w + y)  # a - c
    half_sum = np.arctan2(z + x, w - y)  # a + c
    lock_up = minus < _GIMBAL_LOCK  # pitch = +π/2: only a - c defined
    lock_down = plus < _GIMBAL_LOCK  # pitch = -π/2: only a + c defined
    yaw = np.where(
        lock_up, 2.0 * half_diff, np.where(lock_down, 2.0 * half_sum, half_sum + half_diff)
    )
    roll = np.where(lock_up | lock_down, 0.0, half_sum - half_diff)
    return _wrap(yaw), pitch, _wrap(roll)


def euler_zyx_from_matrix(
    R: ArrayLike, atol: float | None = ROTATION_ATOL
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Intrinsic ZYX Euler angles (yaw, pitch, roll) of a rotation matrix, ``R = Rz Ry Rx``.

    Goes through :func:`quat_from_matrix`; see :func:`euler_zyx_from_quat` for the ranges and
    the gimbal-lock rule.

    Args:
        R: Rotation matrix(ces), shape ``(..., 3, 3)``.
        atol: Tolerance for the SO(3) check; ``None`` skips it.

    Returns:
        ``(yaw_rad, pitch_rad, roll_rad)``, each of shape ``(...)``.

    Raises:
        GeometryError: Wrong shape, non-finite values, or (with ``atol``) not a rotation.
    """
    return euler_zyx_from_quat(quat_from_matrix(R, atol))


def quat_from_rotvec(rotvec_rad: ArrayLike) -> FloatArray:
    """Unit quaternion of a rotation vector (axis × angle): ``(cos(θ/2), sin(θ/2) axis)``.

    Args:
        rotvec_rad: Rotation vector(s) (rad), shape ``(..., 3)``. Any length is accepted.

    Returns:
        Unit quaternion(s) (w, x, y, z), shape ``(..., 4)`` (``w < 0`` when ``θ > π``).

    Raises:
        GeometryError: Wrong shape or non-finite values.
    """
    r = as_vectors(rotvec_rad, 3, "rotvec_rad")
    theta = np.linalg.norm(r, axis=-1)
    small = theta < _SMALL_ANGLE
    safe = np.where(small, 1.0, theta)
    t2 = theta * theta
    # sin(θ/2)/θ = 1/2 - θ²/48 + θ⁴/3840 - ...
    k = np.where(small, 0.5 - t2 / 48.0 + t2 * t2 / 3840.0, np.sin(0.5 * safe) / safe)
    return np.concatenate([np.cos(0.5 * theta)[..., None], k[..., None] * r], axis=-1)


def rotvec_from_quat(q_wxyz: ArrayLike) -> FloatArray:
    """Rotation vector (axis × angle, angle in [0, π]) of a quaternion.

    Uses ``θ = 2 atan2(|v|, |w|)`` on the canonical sign, accurate at every angle.

    Args:
        q_wxyz: Quaternion(s), shape ``(..., 4)``; need not be unit.

    Returns:
        Rotation vector(s) (rad), shape ``(..., 3)``.

    Raises:
        GeometryError: Wrong shape, non-finite values or a zero quaternion.
    """
    q = as_quat_wxyz(q_wxyz)
    q = np.where(q[..., :1] < 0.0, -q, q)
    w = q[..., 0]
    v = q[..., 1:]
    n = np.linalg.norm(v, axis=-1)
    norm_q = np.hypot(w, n)
    small = n < _SMALL_ANGLE * norm_q
    safe_n = np.where(small, 1.0, n)
    safe_w = np.where(small, w, 1.0)
    ratio2 = (n / safe_w) ** 2
    # 2 atan2(n, w)/n = (2/w)(1 - (n/w)²/3 + (n/w)⁴/5 - ...) for n ≪ w
    k = np.where(
        small,
        2.0 / safe_w * (1.0 - ratio2 / 3.0 + ratio2 * ratio2 / 5.0),
        2.0 * np.arctan2(n, w) / safe_n,
    )
    out: FloatArray = k[..., None] * v
    return out


def matrix_from_rotvec(rotvec_rad: ArrayLike) -> FloatArray:
    """Rotation matrix of a rotation vector (the SO(3) exponential, Rodrigues' formula).

    Args:
        rotvec_rad: Rotation vector(s) (rad), shape ``(..., 3)``.

    Returns:
        Rotation matrix(ces), shape ``(..., 3, 3)``.

    Raises:
        GeometryError: Wrong shape or non-finite values.
    """
    return matrix_from_quat(quat_from_rotvec(rotvec_rad))


def rotvec_from_matrix(R: ArrayLike, atol: float | None = ROTATION_ATOL) -> FloatArray:
    """Rotation vector (angle in [0, π]) of a rotation matrix (the SO(3) logarithm).

    Goes through :func:`quat_from_matrix`, so it stays accurate near θ = π, where formulas based
    on ``(R - Rᵀ)/(2 sin θ)`` break down.

    Args:
        R: Rotation matrix(ces), shape ``(..., 3, 3)``.
        atol: Tolerance for the SO(3) check; ``None`` skips it.

    Returns:
        Rotation vector(s) (rad), shape ``(..., 3)``.

    Raises:
        GeometryError: Wrong shape, non-finite values, or (with ``atol``) not a rotation.
    """
    return rotvec_from_quat(quat_from_matrix(R, atol))


def quat_xyzw_from_wxyz(q_wxyz: ArrayLike) -> FloatArray:
    """Reorders (w, x, y, z) to (x, y, z, w), the ROS/scipy layout. Boundary use only.

    Args:
        q_wxyz: Quaternion(s) (w, x, y, z), shape ``(..., 4)``.

    Returns:
        The same quaternion(s) as (x, y, z, w), shape ``(..., 4)``.

    Raises:
        GeometryError: Wrong shape or non-finite values.
    """
    return np.roll(as_vectors(q_wxyz, 4, "q_wxyz"), -1, axis=-1)


def quat_wxyz_from_xyzw(q_xyzw: ArrayLike) -> FloatArray:
    """Reorders (x, y, z, w), the ROS/scipy layout, to Vind's (w, x, y, z). Boundary use only.

    Args:
        q_xyzw: Quaternion(s) (x, y, z, w), shape ``(..., 4)``.

    Returns:
        The same quaternion(s) as (w, x, y, z), shape ``(..., 4)``.

    Raises:
        GeometryError: Wrong shape or non-finite values.
    """
    return np.roll(as_vectors(q_xyzw, 4, "q_xyzw"), 1, axis=-1)


def quat_slerp(q0_wxyz: ArrayLike, q1_wxyz: ArrayLike, t: ArrayLike) -> FloatArray:
    """Spherical linear interpolation along the shorter arc: ``q0 ⊗ exp(t · log(q0⁻¹ ⊗ q1))``.

    Args:
        q0_wxyz: Start quaternion(s) (at ``t = 0``), shape ``(..., 4)``; normalised internally.
        q1_wxyz: End quaternion(s) (at ``t = 1``), shape ``(..., 4)``; broadcasts with ``q0``.
        t: Interpolation parameter(s), shape ``(...)`` broadcasting with the quaternions'
            leading shape; values outside [0, 1] extrapolate.

    Returns:
        Unit quaternion(s), shape ``(..., 4)``.

    Raises:
        GeometryError: Wrong shapes, non-finite values or zero quaternions.
    """
    q0 = quat_normalize(q0_wxyz)
    q1 = quat_normalize(q1_wxyz)
    tt = as_float_array(t, "t")
    delta = rotvec_from_quat(quat_multiply(quat_conjugate(q0), q1))
    return quat_normalize(quat_multiply(q0, quat_from_rotvec(tt[..., None] * delta)))


def rotation_angle_between(p_wxyz: ArrayLike, q_wxyz: ArrayLike) -> FloatArray:
    """Angle (rad, in [0, π]) of the rotation that takes ``p`` to ``q``: ``|log(p⁻¹ ⊗ q)|``.

    Args:
        p_wxyz: Quaternion(s), shape ``(..., 4)``; normalised internally.
        q_wxyz: Quaternion(s), shape ``(..., 4)``; broadcasts with ``p_wxyz``.

    Returns:
        The angle(s), shape ``(...)``.

    Raises:
        GeometryError: Wrong shapes, non-finite values or zero quaternions.
    """
    d = quat_multiply(quat_conjugate(quat_normalize(p_wxyz)), quat_normalize(q_wxyz))
    out: FloatArray = 2.0 * np.arctan2(np.linalg.norm(d[..., 1:], axis=-1), np.abs(d[..., 0]))
    return out
