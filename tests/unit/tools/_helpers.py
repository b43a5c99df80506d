"""Synthetic trajectories with known answers for the tools tests."""

from __future__ import annotations

import numpy as np

from vind.geometry import (
    FloatArray,
    matrix_from_rotvec,
    quat_from_euler_zyx,
    quat_from_matrix,
    quat_multiply,
)
from vind.tools import PoseTrajectory

S = 1_000_000_000  # ns per s

# a fixed rigid transform T_ref_est
R_TRUE = matrix_from_rotvec([0.3, -0.2, 1.0])
T_TRUE = np.array([1.0, -2.0, 0.5])


def helix(
    n: int = 500, rate_hz: float = 50.0, t0_ns: int = 1_000_000_000_000, name: str = "ref"
) -> PoseTrajectory:
    """A 3-D loop with varying yaw, pitch and roll (not degenerate for any alignment)."""
    k = np.arange(n)
    stamps = t0_ns + np.round(k * 1e9 / rate_hz).astype(np.int64)
    t = k / rate_hz * 0.5
    pos = np.column_stack([3 * np.cos(t), 2 * np.sin(t), 0.5 * np.sin(2 * t) + 0.2 * t])
    q = quat_from_euler_zyx(t + 0.3, 0.1 * np.sin(t), 0.2 * np.cos(t))
    return PoseTrajectory(stamps, pos, q, name)


def transformed(
    traj: PoseTrajectory, R: FloatArray, t: FloatArray, scale: float = 1.0, name: str = "est"
) -> PoseTrajectory:
    """``s R p + t`` and ``q(R) ⊗ q``."""
    pos = scale * traj.position_m @ R.T + t
    q = None if traj.q_wxyz is None else quat_multiply(quat_from_matrix(R), traj.q_wxyz)
    return PoseTrajectory(traj.stamps_ns, pos, q, name)


def estimate_of(ref: PoseTrajectory, scale: float = 1.0) -> PoseTrajectory:
    """The estimate such that ``ref = s R_TRUE est + T_TRUE``."""
    return transformed(ref, R_TRUE.T, -R_TRUE.T @ T_TRUE / scale, 1.0 / scale)


def line(
    n: int, rate_hz: float, speed_m_s: float, t0_ns: int = 0, name: str = ""
) -> PoseTrajectory:
    """Straight line along x at constant speed, identity orientation."""
    stamps = t0_ns + np.round(np.arange(n) * S / rate_hz).astype(np.int64)
    t = (stamps - stamps[0]) * 1e-9
    pos = np.column_stack([speed_m_s * t, np.zeros(n), np.zeros(n)])
    return PoseTrajectory(stamps, pos, np.tile([1.0, 0, 0, 0], (n, 1)), name)
