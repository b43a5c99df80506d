"""Tests of vind.geometry.se3: Transform3D and the SE(3) exponential/logarithm."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from vind.errors import GeometryError
from vind.geometry import (
    Transform3D,
    matrix_from_quat,
    quat_from_euler_zyx,
    se3_adjoint,
    se3_exp,
    se3_log,
)
from vind.geometry.checks import FloatArray

from ._strategies import rotvecs, unit_quats, vec3


@st.composite
def transforms(draw: st.DrawFn) -> Transform3D:
    return Transform3D.from_quat(draw(unit_quats()), draw(vec3()))


@st.composite
def twists(draw: st.DrawFn) -> FloatArray:
    return np.concatenate([draw(vec3(5.0)), draw(rotvecs())])


@settings(max_examples=50)
@given(transforms(), transforms(), transforms())
def test_composition_associative(a: Transform3D, b: Transform3D, c: Transform3D) -> None:
    assert ((a @ b) @ c).allclose(a @ (b @ c), atol=1e-12)
    np.testing.assert_allclose((a @ b).as_matrix(), a.as_matrix() @ b.as_matrix(), atol=1e-12)


@settings(max_examples=50)
@given(transforms(), vec3())
def test_inverse_and_apply(T_a_b: Transform3D, p_b: FloatArray) -> None:
    assert (T_a_b @ T_a_b.inverse()).allclose(Transform3D.identity(), atol=1e-12)
    assert (T_a_b.inverse() @ T_a_b).allclose(Transform3D.identity(), atol=1e-12)
    p_a = T_a_b.apply(p_b)
    np.testing.assert_allclose(p_a, (T_a_b.as_matrix() @ np.append(p_b, 1.0))[:3], atol=1e-12)
    np.testing.assert_allclose(T_a_b.inverse().apply(p_a), p_b, atol=1e-12)


@settings(max_examples=50)
@given(transforms())
def test_matrix_round_trip(T: Transform3D) -> None:
    assert Transform3D.from_matrix(T.as_matrix()).allclose(T, atol=0.0)
    assert Transform3D.from_quat(T.quat_wxyz, T.translation).allclose(T, atol=1e-14)
    yaw, pitch, roll = T.euler_zyx()
    assert Transform3D.from_euler_zyx(yaw, pitch, roll, T.translation).allclose(T, atol=1e-12)


@settings(max_examples=100)
@given(twists())
def test_exp_log_inverse(xi: FloatArray) -> None:
    np.testing.assert_allclose(se3_log(se3_exp(xi)), xi, atol=1e-11)
    np.testing.assert_allclose(Transform3D.exp(xi).log(), xi, atol=1e-11)


@settings(max_examples=50)
@given(transforms())
def test_log_exp_inverse(T: Transform3D) -> None:
    assert Transform3D.exp(T.log()).allclose(T, atol=1e-9)


@settings(max_examples=50)
@given(transforms(), twists())
def test_adjoint(T: Transform3D, xi: FloatArray) -> None:
    # T exp(ξ) T⁻¹ = exp(Ad_T ξ)
    lhs = T.as_matrix() @ se3_exp(xi) @ T.inverse().as_matrix()
    np.testing.assert_allclose(lhs, se3_exp(T.adjoint() @ xi), atol=1e-9)


def test_exp_of_pure_translation_and_rotation() -> None:
    T = Transform3D.exp([1.0, 2.0, 3.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(T.rotation, np.eye(3))
    np.testing.assert_array_equal(T.translation, [1.0, 2.0, 3.0])
    T = Transform3D.exp([0.0, 0.0, 0.0, 0.0, 0.0, math.pi / 2])
    np.testing.assert_allclose(T.apply([[1.0, 0.0, 0.0]]), [[0.0, 1.0, 0.0]], atol=1e-15)
    # screw motion: quarter turn about z while advancing along a circle of radius 1
    T = Transform3D.exp([math.pi / 2, 0.0, 0.0, 0.0, 0.0, math.pi / 2])
    np.testing.assert_allclose(T.translation, [1.0, 1.0, 0.0], atol=1e-15)


def test_apply_vectorised_and_matches_scipy() -> None:
    rng = np.random.default_rng(11)
    q = quat_from_euler_zyx(0.4, -0.3, 1.2)
    T = Transform3D.from_quat(q, [0.5, -1.0, 2.0])
    pts = rng.normal(size=(100, 3))
    t = np.array([0.5, -1.0, 2.0])
    ref = Rotation.from_euler("ZYX", [0.4, -0.3, 1.2]).apply(pts) + t
    np.testing.assert_allclose(T.apply(pts), ref, atol=1e-13)
    assert T.apply(pts.reshape(10, 10, 3)).shape == (10, 10, 3)
    np.testing.assert_allclose(T.rotate(pts), ref - t, atol=1e-13)
    xi = rng.normal(size=(4, 6)) * 0.5
    assert se3_exp(xi).shape == (4, 4, 4)
    assert se3_log(se3_exp(xi)).shape == (4, 6)
    assert se3_adjoint(se3_exp(xi)).shape == (4, 6, 6)


def test_frames_chain_by_name() -> None:
    T_world_body = Transform3D.from_euler_zyx(math.pi / 2, 0.0, 0.0, [1.0, 0.0, 0.0])
    T_body_camera = Transform3D.from_quat([1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    T_world_camera = T_world_body @ T_body_camera
    # the camera sits 1 m ahead of the body, which faces +y from (1, 0, 0)
    np.testing.assert_allclose(T_world_camera.translation, [1.0, 1.0, 0.0], atol=1e-15)


def test_immutable_and_copied() -> None:
    R = np.eye(3)
    T = Transform3D(R, np.zeros(3))
    R[0, 0] = 5.0
    assert T.rotation[0, 0] == 1.0
    with pytest.raises(ValueError, match="read-only"):
        T.translation[0] = 1.0
    with pytest.raises(AttributeError):
        T.rotation = np.eye(3)  # type: ignore[misc]
    assert "Transform3D(q_wxyz=" in repr(T)


def test_errors() -> None:
    with pytest.raises(GeometryError, match="rotation: expected a rotation matrix"):
        Transform3D(np.diag([1.0, 1.0, -1.0]), np.zeros(3))
    with pytest.raises(GeometryError, match=r"rotation: expected shape \(3, 3\), got \(2, 3, 3\)"):
        Transform3D(np.stack([np.eye(3)] * 2), np.zeros(3))
    with pytest.raises(GeometryError, match=r"translation: expected shape .*, got \(2,\)"):
        Transform3D(np.eye(3), np.zeros(2))
    with pytest.raises(GeometryError, match="translation: expected finite values"):
        Transform3D(np.eye(3), np.array([0.0, np.nan, 0.0]))
    bad = np.eye(4)
    bad[3, 0] = 1.0
    with pytest.raises(GeometryError, match=r"last row \(0, 0, 0, 1\)"):
        Transform3D.from_matrix(bad)
    with pytest.raises(GeometryError, match=r"T: expected shape \(\.\.\., 4, 4\), got \(3, 3\)"):
        se3_log(np.eye(3))
    with pytest.raises(GeometryError, match=r"xi: expected shape \(6,\), got \(2, 6\)"):
        Transform3D.exp(np.zeros((2, 6)))
    with pytest.raises(GeometryError, match=r"q_wxyz: expected shape \(4,\), got \(2, 4\)"):
        Transform3D.from_quat(np.tile([1.0, 0.0, 0.0, 0.0], (2, 1)))
    assert matrix_from_quat([1.0, 0, 0, 0]).shape == (3, 3)
