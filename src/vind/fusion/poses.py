"""Pose algebra of the fusion core: what a relative or differential pose stream fuses, and the
pose and twist views of a belief.

Pure functions of messages; the live core and the batch pass both call them, on the same
messages in the same order.
"""

from __future__ import annotations

import math

import numpy as np

from vind.filters import Belief
from vind.geometry import matrix_from_quat, quat_from_matrix, rotvec_from_matrix, wrap_angle
from vind.models import MeasurementModel, MotionModel
from vind.msg import MessageKind, SensorMessage
from vind.msg import sensor_message as _sensor_message

__all__ = ["observes", "pose_view", "relative_pose", "velocity_between"]


def observes(model: MeasurementModel, differential: bool) -> frozenset[str]:
    names = {c for i, c in enumerate(model.components) if model.mask >> i & 1}
    out: set[str] = set()
    if differential:
        return frozenset({"velocity"} if names else set())
    if {"x", "y"} <= names or "range" in names:
        out.add("position")
    if "yaw" in names:
        out.add("heading")
    if names & {"vx", "vy", "vz", "yaw_rate"}:
        out.add("velocity")
    return frozenset(out)


def _yaw_of(m: SensorMessage) -> float:
    return float(m.values[2])


def relative_pose(first: SensorMessage, msg: SensorMessage) -> SensorMessage:
    """``msg`` expressed relative to ``first``: T_first⁻¹ T_msg (2D or 3D)."""
    if msg.kind is MessageKind.POSE2D:
        c, s = math.cos(_yaw_of(first)), math.sin(_yaw_of(first))
        dx = msg.values[0] - first.values[0]
        dy = msg.values[1] - first.values[1]
        vals = [
            c * dx + s * dy,
            -s * dx + c * dy,
            float(wrap_angle(msg.values[2] - first.values[2])),
        ]
        Rz = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        cov = Rz @ msg.covariance @ Rz.T
    elif msg.kind is MessageKind.POSE3D:
        R0 = matrix_from_quat(first.values[3:])
        R1 = matrix_from_quat(msg.values[3:]) if np.all(np.isfinite(msg.values[3:])) else None
        p = R0.T @ (msg.values[:3] - first.values[:3])
        q = quat_from_matrix(R0.T @ R1) if R1 is not None else np.full(4, np.nan)
        vals = [*p.tolist(), *np.asarray(q).tolist()]
        B = np.zeros((6, 6))
        B[:3, :3] = R0.T
        B[3:, 3:] = np.eye(3)  # orientation error is in the sensor frame: unchanged
        cov = B @ msg.covariance @ B.T
    else:
        return msg
    return _sensor_message(
        msg.kind,
        msg.stamp_ns,
        vals,
        0.5 * (cov + cov.T),
        mask=msg.mask,
        frame_id=msg.frame_id,
        source_id=msg.source_id,
        seq=msg.seq,
    )


def velocity_between(a: SensorMessage, b: SensorMessage) -> SensorMessage | None:
    """The sensor-frame twist that takes pose a to pose b (differential mode); covariance
    (C_a + C_b) / dt² mapped into the sensor frame. None if dt ≤ 0."""
    dt = (b.stamp_ns - a.stamp_ns) * 1e-9
    if dt <= 0:
        return None
    mask = a.mask & b.mask
    if b.kind is MessageKind.POSE2D:
        c, s = math.cos(_yaw_of(a)), math.sin(_yaw_of(a))
        dx, dy = b.values[0] - a.values[0], b.values[1] - a.values[1]
        vals = [
            (c * dx + s * dy) / dt,
            (-s * dx + c * dy) / dt,
            float(wrap_angle(b.values[2] - a.values[2])) / dt,
        ]
        Rz = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        cov = Rz @ (a.covariance + b.covariance) @ Rz.T / dt**2
        kind = MessageKind.TWIST2D
    else:
        Ra = matrix_from_quat(a.values[3:])
        Rb = matrix_from_quat(b.values[3:])
        v = Ra.T @ (b.values[:3] - a.values[:3]) / dt
        w = rotvec_from_matrix(Ra.T @ Rb) / dt
        vals = [*v.tolist(), *np.asarray(w).tolist()]
        B = np.zeros((6, 6))
        B[:3, :3] = Ra.T
        B[3:, 3:] = np.eye(3)
        cov = B @ (a.covariance + b.covariance) @ B.T / dt**2
        kind = MessageKind.TWIST3D
    return _sensor_message(
        kind,
        b.stamp_ns,
        vals,
        0.5 * (cov + cov.T),
        mask=mask,
        frame_id=b.frame_id,
        source_id=b.source_id,
        seq=b.seq,
    )


def pose_view(
    motion_model: MotionModel, belief: Belief, stamp_ns: int, frame_id: str, child_frame_id: str
) -> tuple[SensorMessage, SensorMessage]:
    """Pose3D (world) and Twist3D (body) views of a belief, with covariances propagated through
    the model's kinematics Jacobian; components the model does not hold are masked out."""
    # rows of J: position, orientation error, body velocity, body rate, body acceleration
    p, R, vb, wb, _ab, J = motion_model.body_kinematics(belief.x)
    kin = motion_model.kinematics
    Jp, Jth, Jv, Jw = J[0:3], J[3:6], J[6:9], J[9:12]
    Jpose = np.vstack([Jp, Jth])
    Jtw = np.vstack([Jv, Jw])
    cov_pose = Jpose @ belief.P @ Jpose.T
    cov_tw = Jtw @ belief.P @ Jtw.T
    pose_mask = (0b000111 if "position" in kin else 0) | (0b111000 if "orientation" in kin else 0)
    tw_mask = (0b000111 if "linear_velocity" in kin else 0) | (
        0b111000 if "angular_velocity" in kin else 0
    )
    q = np.asarray(quat_from_matrix(R, atol=None))  # the model builds R as a rotation
    pose = _sensor_message(
        MessageKind.POSE3D,
        stamp_ns,
        [*p.tolist(), *q.tolist()],
        0.5 * (cov_pose + cov_pose.T),
        mask=pose_mask,
        frame_id=frame_id,
        source_id=child_frame_id,
    )
    twist = _sensor_message(
        MessageKind.TWIST3D,
        stamp_ns,
        [*vb.tolist(), *wb.tolist()],
        0.5 * (cov_tw + cov_tw.T),
        mask=tw_mask,
        frame_id=child_frame_id,
        source_id=child_frame_id,
    )
    return pose, twist
