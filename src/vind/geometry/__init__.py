"""Rotations, rigid transforms and Lie-group helpers (pure numpy).

Conventions, written once in ``docs/conventions.md``:

- quaternions are (w, x, y, z) and named ``q_wxyz``; ROS/scipy (x, y, z, w) only at the
  boundary (:func:`quat_wxyz_from_xyzw`, :func:`quat_xyzw_from_wxyz`);
- ``T_a_b`` maps points in frame b into frame a, ``T_a_b @ T_b_c == T_a_c``;
- conversions are named ``<target>_from_<source>``;
- Euler angles are intrinsic ZYX (yaw, pitch, roll), ``R = Rz(yaw) Ry(pitch) Rx(roll)``;
- twists are ordered translation first: ``(ρ, φ)`` in 3D, ``(ρx, ρy, θ)`` in 2D.

Functions take array-likes, are vectorised over leading dimensions, and raise
:class:`~vind.errors.GeometryError` for malformed input.
"""

from vind.geometry.angles import angle_diff, wrap_angle
from vind.geometry.checks import (
    FloatArray,
    as_quat_wxyz,
    as_rotation_matrix,
    as_vectors,
    check_rotation_matrix,
    check_unit_quat,
    is_rotation_matrix,
    is_unit_quat,
)
from vind.geometry.quaternions import (
    euler_zyx_from_matrix,
    euler_zyx_from_quat,
    matrix_from_euler_zyx,
    matrix_from_quat,
    matrix_from_rotvec,
    quat_canonical,
    quat_conjugate,
    quat_from_euler_zyx,
    quat_from_matrix,
    quat_from_rotvec,
    quat_identity,
    quat_inverse,
    quat_multiply,
    quat_normalize,
    quat_rotate,
    quat_slerp,
    quat_wxyz_from_xyzw,
    quat_xyzw_from_wxyz,
    rotation_angle_between,
    rotvec_from_matrix,
    rotvec_from_quat,
)
from vind.geometry.se2 import Transform2D, rotation_2d, se2_adjoint, se2_exp, se2_log
from vind.geometry.se3 import Transform3D, se3_adjoint, se3_exp, se3_log
from vind.geometry.so3 import (
    skew,
    so3_exp,
    so3_left_jacobian,
    so3_left_jacobian_inverse,
    so3_log,
    so3_right_jacobian,
    so3_right_jacobian_inverse,
    vee,
)

__all__ = [
    "FloatArray",
    "Transform2D",
    "Transform3D",
    "angle_diff",
    "as_quat_wxyz",
    "as_rotation_matrix",
    "as_vectors",
    "check_rotation_matrix",
    "check_unit_quat",
    "euler_zyx_from_matrix",
    "euler_zyx_from_quat",
    "is_rotation_matrix",
    "is_unit_quat",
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
    "rotation_2d",
    "rotation_angle_between",
    "rotvec_from_matrix",
    "rotvec_from_quat",
    "se2_adjoint",
    "se2_exp",
    "se2_log",
    "se3_adjoint",
    "se3_exp",
    "se3_log",
    "skew",
    "so3_exp",
    "so3_left_jacobian",
    "so3_left_jacobian_inverse",
    "so3_log",
    "so3_right_jacobian",
    "so3_right_jacobian_inverse",
    "vee",
    "wrap_angle",
]
