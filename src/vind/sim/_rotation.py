"""Rotation helpers of the simulator, on top of :class:`scipy.spatial.transform.Rotation`.

Private: ``vind.geometry`` is the home of rotation functions, but it had no committed API when
``vind.sim`` was written. These thin wrappers are the only place in ``vind.sim`` that touches
scipy's (x, y, z, w) order; swapping them for ``vind.geometry`` is a change to this file only.
Every function takes and returns (w, x, y, z) quaternions and is vectorised over a leading axis.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

FloatArray = NDArray[np.float64]

__all__ = [
    "matrix_from_quat",
    "quat_from_euler_zyx",
    "quat_from_matrix",
    "quat_from_rotvec",
    "quat_multiply",
    "rotvec_from_quat",
    "yaw_from_quat",
]


def _rotation(q_wxyz: ArrayLike) -> Rotation:
    q = np.asarray(q_wxyz, dtype=np.float64)
    return Rotation.from_quat(q[..., [1, 2, 3, 0]])


def _wxyz(r: Rotation) -> FloatArray:
    q = np.asarray(r.as_quat(), dtype=np.float64)[..., [3, 0, 1, 2]]
    # w ≥ 0, the canonical sign of the conventions
    return np.where(q[..., :1] < 0.0, -q, q)


def quat_from_euler_zyx(
    yaw_rad: ArrayLike, pitch_rad: ArrayLike, roll_rad: ArrayLike
) -> FloatArray:
    """q for ``R = Rz(yaw) Ry(pitch) Rx(roll)``, shape (..., 4)."""
    angles = np.stack(np.broadcast_arrays(yaw_rad, pitch_rad, roll_rad), axis=-1)
    return _wxyz(Rotation.from_euler("ZYX", angles.astype(np.float64)))


def matrix_from_quat(q_wxyz: ArrayLike) -> FloatArray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    return np.asarray(_rotation(q_wxyz).as_matrix(), dtype=np.float64)


def quat_from_matrix(R: ArrayLike) -> FloatArray:
    """Unit quaternions (..., 4), w ≥ 0, of rotation matrices (..., 3, 3)."""
    return _wxyz(Rotation.from_matrix(np.asarray(R, dtype=np.float64)))


def quat_multiply(p_wxyz: ArrayLike, q_wxyz: ArrayLike) -> FloatArray:
    """Hamilton product ``p ⊗ q`` (``R(p) R(q)``), broadcasting, w ≥ 0."""
    p = np.asarray(p_wxyz, dtype=np.float64)
    q = np.asarray(q_wxyz, dtype=np.float64)
    p, q = np.broadcast_arrays(p, q)
    return _wxyz(_rotation(p) * _rotation(q))


def quat_from_rotvec(rotvec_rad: ArrayLike) -> FloatArray:
    """Unit quaternions of rotation vectors (..., 3) [rad]."""
    return _wxyz(Rotation.from_rotvec(np.asarray(rotvec_rad, dtype=np.float64)))


def rotvec_from_quat(q_wxyz: ArrayLike) -> FloatArray:
    """Rotation vectors (..., 3) [rad], angle in [0, π]."""
    return np.asarray(_rotation(q_wxyz).as_rotvec(), dtype=np.float64)


def yaw_from_quat(q_wxyz: ArrayLike) -> FloatArray:
    """Yaw (rotation about z of the ZYX decomposition) [rad] in (-π, π]."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.asarray(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
