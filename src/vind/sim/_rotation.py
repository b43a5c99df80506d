"""The rotation functions the simulator uses, from :mod:`vind.geometry`.

A thin private adapter: it fixes the sign of every returned quaternion to ``w ≥ 0`` (the
conventions' canonical form, which the recordings rely on for bit-reproducible values) and
adds the planar ``yaw_from_quat``. Quaternions are (w, x, y, z); all functions are vectorised
over leading axes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from vind import geometry as geo
from vind.geometry import FloatArray

__all__ = [
    "matrix_from_quat",
    "quat_from_euler_zyx",
    "quat_from_matrix",
    "quat_from_rotvec",
    "quat_multiply",
    "yaw_from_quat",
]


def quat_from_euler_zyx(
    yaw_rad: ArrayLike, pitch_rad: ArrayLike, roll_rad: ArrayLike
) -> FloatArray:
    """q for ``R = Rz(yaw) Ry(pitch) Rx(roll)``, shape (..., 4), w ≥ 0."""
    return geo.quat_canonical(geo.quat_from_euler_zyx(yaw_rad, pitch_rad, roll_rad))


def matrix_from_quat(q_wxyz: ArrayLike) -> FloatArray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    return geo.matrix_from_quat(q_wxyz)


def quat_from_matrix(R: ArrayLike) -> FloatArray:
    """Unit quaternions (..., 4), w ≥ 0, of rotation matrices (..., 3, 3)."""
    return geo.quat_canonical(geo.quat_from_matrix(R))


def quat_multiply(p_wxyz: ArrayLike, q_wxyz: ArrayLike) -> FloatArray:
    """Hamilton product ``p ⊗ q`` (``R(p) R(q)``), broadcasting, w ≥ 0."""
    return geo.quat_canonical(geo.quat_multiply(p_wxyz, q_wxyz))


def quat_from_rotvec(rotvec_rad: ArrayLike) -> FloatArray:
    """Unit quaternions (w ≥ 0) of rotation vectors (..., 3) [rad]."""
    return geo.quat_canonical(geo.quat_from_rotvec(rotvec_rad))


def yaw_from_quat(q_wxyz: ArrayLike) -> FloatArray:
    """Yaw (rotation about z of the ZYX decomposition) [rad] in (-π, π]."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.asarray(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
