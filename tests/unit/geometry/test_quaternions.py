"""Tests of vind.geometry.quaternions, checked against scipy.spatial.transform.Rotation.

scipy stores quaternions (x, y, z, w); every comparison converts at this boundary.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from vind.errors import GeometryError
from vind.geometry import (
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
from vind.geometry.checks import FloatArray

from ._strategies import rotvecs, unit_quats, vec3

RNG_SEED = 20240611


def random_quats(n: int, seed: int = RNG_SEED) -> FloatArray:
    return quat_normalize(np.random.default_rng(seed).normal(size=(n, 4)))


def scipy_rot(q_wxyz: FloatArray) -> Rotation:
    return Rotation.from_quat(quat_xyzw_from_wxyz(q_wxyz))


def same_rotation(p: FloatArray, q: FloatArray, atol: float = 1e-12) -> None:
    """Asserts ``p == ±q`` element-wise within ``atol`` (per quaternion, either sign)."""
    err = np.minimum(
        np.max(np.abs(p - q), axis=-1, initial=0.0), np.max(np.abs(p + q), axis=-1, initial=0.0)
    )
    assert np.all(err <= atol), f"max error {float(np.max(err)):.3g} > {atol:g}"


# --- against scipy ----------------------------------------------------------------------------


def test_matrix_from_quat_matches_scipy() -> None:
    q = random_quats(500)
    np.testing.assert_allclose(matrix_from_quat(q), scipy_rot(q).as_matrix(), atol=1e-14)


def test_quat_from_matrix_matches_scipy() -> None:
    R = Rotation.random(500, rng=np.random.default_rng(1)).as_matrix()
    q_ref = quat_wxyz_from_xyzw(Rotation.from_matrix(R).as_quat())
    same_rotation(quat_from_matrix(R), q_ref, atol=1e-14)


def test_one_matrix_gives_the_quaternion_of_a_stack_bit_for_bit() -> None:
    # one matrix takes a scalar path; every branch of Shepperd's choice, ties (the identity, a
    # half turn about each axis, where two candidates are equal) and a negative lead included
    R = Rotation.random(2000, rng=np.random.default_rng(3)).as_matrix()
    half_turns = [np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0])]
    R = np.concatenate([R, np.array([*half_turns, np.diag([-1.0, -1.0, 1.0])])])
    one = np.array([quat_from_matrix(m) for m in R])
    assert np.array_equal(one, quat_from_matrix(R))
    assert quat_from_matrix(R[0]).shape == (4,)


def test_rotvec_conversions_match_scipy() -> None:
    q = random_quats(500)
    np.testing.assert_allclose(rotvec_from_quat(q), scipy_rot(q).as_rotvec(), atol=1e-13)
    rv = np.random.default_rng(2).normal(size=(500, 3))
    q_ref = quat_wxyz_from_xyzw(Rotation.from_rotvec(rv).as_quat())
    same_rotation(quat_from_rotvec(rv), q_ref, atol=1e-14)
    np.testing.assert_allclose(
        matrix_from_rotvec(rv), Rotation.from_rotvec(rv).as_matrix(), atol=1e-13
    )
    np.testing.assert_allclose(
        rotvec_from_matrix(matrix_from_rotvec(rv)),
        Rotation.from_rotvec(rv).as_rotvec(),
        atol=1e-12,
    )


def test_euler_zyx_matches_scipy_intrinsic_zyx() -> None:
    q = random_quats(500)
    yaw, pitch, roll = euler_zyx_from_quat(q)
    np.testing.assert_allclose(
        np.stack([yaw, pitch, roll], axis=-1), scipy_rot(q).as_euler("ZYX"), atol=1e-12
    )
    angles = np.random.default_rng(3).uniform(-math.pi, math.pi, size=(500, 3))
    angles[:, 1] /= 2.0
    ref = Rotation.from_euler("ZYX", angles)
    same_rotation(
        quat_from_euler_zyx(angles[:, 0], angles[:, 1], angles[:, 2]),
        quat_wxyz_from_xyzw(ref.as_quat()),
        atol=1e-14,
    )
    np.testing.assert_allclose(
        matrix_from_euler_zyx(angles[:, 0], angles[:, 1], angles[:, 2]),
        ref.as_matrix(),
        atol=1e-14,
    )


def test_multiply_rotate_and_slerp_match_scipy() -> None:
    p, q = random_quats(300, 4), random_quats(300, 5)
    same_rotation(quat_multiply(p, q), quat_wxyz_from_xyzw((scipy_rot(p) * scipy_rot(q)).as_quat()))
    v = np.random.default_rng(6).normal(size=(300, 3))
    np.testing.assert_allclose(quat_rotate(p, v), scipy_rot(p).apply(v), atol=1e-13)
    key = np.stack([p[0], q[0]])
    slerp = Slerp([0.0, 1.0], scipy_rot(key))
    t = np.linspace(0.0, 1.0, 11)
    same_rotation(quat_slerp(p[0], q[0], t), quat_wxyz_from_xyzw(slerp(t).as_quat()), atol=1e-12)


# --- properties -------------------------------------------------------------------------------


@settings(max_examples=100)
@given(unit_quats())
def test_quat_matrix_round_trip(q: FloatArray) -> None:
    R = matrix_from_quat(q)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
    same_rotation(quat_from_matrix(R), q, atol=1e-14)


@settings(max_examples=100)
@given(unit_quats())
def test_quat_rotvec_round_trip(q: FloatArray) -> None:
    rv = rotvec_from_quat(q)
    assert np.linalg.norm(rv) <= math.pi + 1e-15
    same_rotation(quat_from_rotvec(rv), q, atol=1e-14)


@settings(max_examples=100)
@given(rotvecs())
def test_rotvec_quat_round_trip(rv: FloatArray) -> None:
    np.testing.assert_allclose(rotvec_from_quat(quat_from_rotvec(rv)), rv, atol=1e-14)
    np.testing.assert_allclose(rotvec_from_matrix(matrix_from_rotvec(rv)), rv, atol=1e-12)


@settings(max_examples=100)
@given(unit_quats())
def test_quat_euler_round_trip(q: FloatArray) -> None:
    yaw, pitch, roll = euler_zyx_from_quat(q)
    assert -math.pi / 2 <= pitch <= math.pi / 2
    same_rotation(quat_from_euler_zyx(yaw, pitch, roll), q, atol=1e-12)
    np.testing.assert_allclose(
        matrix_from_euler_zyx(yaw, pitch, roll), matrix_from_quat(q), atol=1e-12
    )


@settings(max_examples=60)
@given(unit_quats(), unit_quats(), unit_quats())
def test_multiply_associative_and_matches_matrices(
    a: FloatArray, b: FloatArray, c: FloatArray
) -> None:
    np.testing.assert_allclose(
        quat_multiply(quat_multiply(a, b), c), quat_multiply(a, quat_multiply(b, c)), atol=1e-14
    )
    # q_a_b ⊗ q_b_c ↔ R_a_b @ R_b_c
    np.testing.assert_allclose(
        matrix_from_quat(quat_multiply(a, b)), matrix_from_quat(a) @ matrix_from_quat(b), atol=1e-14
    )


@settings(max_examples=60)
@given(unit_quats(), vec3())
def test_inverse_and_rotate(q: FloatArray, v: FloatArray) -> None:
    same_rotation(quat_multiply(q, quat_inverse(q)), quat_identity(), atol=1e-14)
    np.testing.assert_allclose(quat_inverse(q), quat_conjugate(q), atol=1e-15)
    np.testing.assert_allclose(quat_rotate(q, v), matrix_from_quat(q) @ v, atol=1e-13)
    np.testing.assert_allclose(quat_rotate(quat_inverse(q), quat_rotate(q, v)), v, atol=1e-13)


@settings(max_examples=60)
@given(unit_quats(), unit_quats(), st.floats(0.0, 1.0))
def test_slerp_properties(p: FloatArray, q: FloatArray, t: float) -> None:
    same_rotation(quat_slerp(p, q, 0.0), p, atol=1e-13)
    same_rotation(quat_slerp(p, q, 1.0), q, atol=1e-12)
    mid = quat_slerp(p, q, t)
    total = rotation_angle_between(p, q)
    # constant angular rate along the shorter arc
    assert rotation_angle_between(p, mid) == pytest.approx(t * total, abs=1e-7)
    assert rotation_angle_between(mid, q) == pytest.approx((1 - t) * total, abs=1e-7)


# --- edge cases -------------------------------------------------------------------------------


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_pi_rotations(axis: int) -> None:
    R = -np.eye(3)
    R[axis, axis] = 1.0
    q = quat_from_matrix(R)
    expected = np.zeros(4)
    expected[axis + 1] = 1.0
    np.testing.assert_allclose(q, expected, atol=1e-15)
    np.testing.assert_allclose(np.abs(rotvec_from_matrix(R)), math.pi * expected[1:], atol=1e-15)
    # slightly below π about a skew axis, where (R - Rᵀ)/(2 sin θ) would lose all precision
    n = np.array([1.0, -2.0, 0.5]) / math.sqrt(5.25)
    rv = n * (math.pi - 1e-10)
    np.testing.assert_allclose(rotvec_from_matrix(matrix_from_rotvec(rv)), rv, atol=1e-9)


def test_zero_and_tiny_angles() -> None:
    np.testing.assert_array_equal(quat_from_rotvec(np.zeros(3)), [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(rotvec_from_quat([1.0, 0.0, 0.0, 0.0]), np.zeros(3))
    np.testing.assert_array_equal(rotvec_from_matrix(np.eye(3)), np.zeros(3))
    tiny = np.array([1e-12, -3e-13, 2e-12])
    np.testing.assert_allclose(rotvec_from_quat(quat_from_rotvec(tiny)), tiny, rtol=1e-12)
    # a non-unit quaternion gives the rotation vector of its direction
    np.testing.assert_allclose(
        rotvec_from_quat(5.0 * quat_from_rotvec([0.3, 0.0, 0.0])), [0.3, 0.0, 0.0], atol=1e-15
    )


@pytest.mark.parametrize("pitch", [math.pi / 2, -math.pi / 2])
def test_gimbal_lock(pitch: float) -> None:
    R = matrix_from_euler_zyx(0.7, pitch, 0.2)
    yaw_out, pitch_out, roll_out = euler_zyx_from_matrix(R)
    assert pitch_out == pytest.approx(pitch, abs=1e-7)
    assert roll_out == 0.0
    np.testing.assert_allclose(matrix_from_euler_zyx(yaw_out, pitch_out, roll_out), R, atol=1e-8)
    # near (not at) the lock the decomposition is still a faithful round trip
    for eps in (1e-3, 1e-6, 1e-9, 1e-12):
        p = pitch - math.copysign(eps, pitch)
        R = matrix_from_euler_zyx(0.7, p, 0.2)
        np.testing.assert_allclose(
            matrix_from_euler_zyx(*euler_zyx_from_matrix(R)), R, atol=1e-8, err_msg=f"{eps}"
        )


def test_next_to_gimbal_lock_reproduces_the_rotation() -> None:
    # pitch = π/2 - 2e-8: a matrix-based decomposition loses ~1e-8 here
    q = quat_normalize([1.0, 0.0, 1.0, 1e-8])
    yaw, pitch, roll = euler_zyx_from_quat(q)
    same_rotation(quat_from_euler_zyx(yaw, pitch, roll), q, atol=1e-15)
    for sign in (1.0, -1.0):
        q = quat_from_euler_zyx(0.3, sign * (math.pi / 2 - 1e-10), -1.1)
        same_rotation(quat_from_euler_zyx(*euler_zyx_from_quat(q)), q, atol=1e-15)


def test_canonical_sign() -> None:
    np.testing.assert_array_equal(quat_canonical([-1.0, 0.0, 0.0, 0.0]), [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(quat_canonical([0.0, -1.0, 0.0, 0.0]), [0.0, 1.0, 0.0, 0.0])
    np.testing.assert_array_equal(quat_canonical([0.0, 0.0, -0.6, 0.8]), [0.0, 0.0, 0.6, -0.8])
    q = random_quats(50)
    c = quat_canonical(q)
    assert np.all(c[:, 0] >= 0.0)
    np.testing.assert_allclose(np.abs(c), np.abs(q))


def test_xyzw_boundary_helpers() -> None:
    q = np.array([0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(quat_xyzw_from_wxyz(q), [0.2, 0.3, 0.4, 0.1])
    np.testing.assert_array_equal(quat_wxyz_from_xyzw(quat_xyzw_from_wxyz(q)), q)
    stack = random_quats(7).reshape(7, 1, 4)
    np.testing.assert_array_equal(quat_wxyz_from_xyzw(quat_xyzw_from_wxyz(stack)), stack)


def test_vectorised_shapes_broadcast() -> None:
    q = random_quats(6).reshape(2, 3, 4)
    assert matrix_from_quat(q).shape == (2, 3, 3, 3)
    assert quat_from_matrix(matrix_from_quat(q)).shape == (2, 3, 4)
    assert quat_rotate(q, np.ones(3)).shape == (2, 3, 3)
    assert quat_multiply(q, quat_identity()).shape == (2, 3, 4)
    yaw, pitch, roll = euler_zyx_from_quat(q)
    assert yaw.shape == pitch.shape == roll.shape == (2, 3)
    assert quat_from_euler_zyx(np.zeros(5), 0.1, 0.2).shape == (5, 4)
    assert matrix_from_euler_zyx(0.0, np.zeros((2, 2)), 0.0).shape == (2, 2, 3, 3)
    assert quat_slerp(q[0, 0], q[1, 1], np.linspace(0, 1, 4)).shape == (4, 4)
    assert quat_identity((3,)).shape == (3, 4)


def test_matrix_from_quat_normalises() -> None:
    q = np.array([2.0, 0.0, 0.0, 2.0])
    np.testing.assert_allclose(
        matrix_from_quat(q), matrix_from_euler_zyx(math.pi / 2, 0, 0), atol=1e-15
    )


def test_errors() -> None:
    with pytest.raises(GeometryError, match=r"q_wxyz: expected shape \(\.\.\., 4\), got \(3,\)"):
        matrix_from_quat([1.0, 0.0, 0.0])
    with pytest.raises(GeometryError, match="q_wxyz: expected non-zero quaternions"):
        quat_normalize([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(GeometryError, match="R: expected a rotation matrix"):
        quat_from_matrix(np.diag([1.0, -1.0, 1.0]))
    with pytest.raises(GeometryError, match="R: expected a rotation matrix"):
        euler_zyx_from_matrix(np.ones((3, 3)))
    with pytest.raises(GeometryError, match="rotvec_rad: expected finite values"):
        quat_from_rotvec([np.nan, 0.0, 0.0])
    with pytest.raises(GeometryError, match="pitch_rad: expected finite values"):
        quat_from_euler_zyx(0.0, np.inf, 0.0)
    with pytest.raises(GeometryError, match=r"v: expected shape \(\.\.\., 3\)"):
        quat_rotate([1.0, 0.0, 0.0, 0.0], [1.0, 2.0])
