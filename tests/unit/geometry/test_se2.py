"""Tests of vind.geometry.se2: Transform2D and the SE(2) exponential/logarithm."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vind.errors import GeometryError
from vind.geometry import Transform2D, se2_adjoint, se2_exp, se2_log, wrap_angle
from vind.geometry.checks import FloatArray

coord = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
yaws = st.floats(-math.pi, math.pi - 1e-9)


@st.composite
def transforms(draw: st.DrawFn) -> Transform2D:
    return Transform2D(draw(yaws), np.array([draw(coord), draw(coord)]))


@st.composite
def twists(draw: st.DrawFn) -> FloatArray:
    theta = draw(st.one_of(st.just(0.0), st.floats(-1e-5, 1e-5), yaws))
    return np.array([draw(coord), draw(coord), theta])


@settings(max_examples=50)
@given(transforms(), transforms(), transforms())
def test_composition_associative_and_matrix(a: Transform2D, b: Transform2D, c: Transform2D) -> None:
    assert ((a @ b) @ c).allclose(a @ (b @ c), atol=1e-12)
    np.testing.assert_allclose((a @ b).as_matrix(), a.as_matrix() @ b.as_matrix(), atol=1e-12)


@settings(max_examples=50)
@given(transforms(), coord, coord)
def test_inverse_and_apply(T: Transform2D, x: float, y: float) -> None:
    assert (T @ T.inverse()).allclose(Transform2D.identity(), atol=1e-12)
    p = np.array([[x, y]])
    np.testing.assert_allclose(T.inverse().apply(T.apply(p)), p, atol=1e-12)
    np.testing.assert_allclose(T.apply(p)[0], (T.as_matrix() @ [x, y, 1.0])[:2], atol=1e-12)


@settings(max_examples=100)
@given(twists())
def test_exp_log_inverse(xi: FloatArray) -> None:
    np.testing.assert_allclose(se2_log(se2_exp(xi)), xi, atol=1e-11)
    assert Transform2D.exp(Transform2D.exp(xi).log()).allclose(Transform2D.exp(xi), atol=1e-11)


@settings(max_examples=50)
@given(transforms(), twists())
def test_adjoint(T: Transform2D, xi: FloatArray) -> None:
    lhs = T.as_matrix() @ se2_exp(xi) @ T.inverse().as_matrix()
    np.testing.assert_allclose(lhs, se2_exp(T.adjoint() @ xi), atol=1e-9)


@settings(max_examples=50)
@given(transforms(), transforms())
def test_agrees_with_3d(a: Transform2D, b: Transform2D) -> None:
    assert (a @ b).as_transform3d().allclose(a.as_transform3d() @ b.as_transform3d(), atol=1e-12)
    yaw, pitch, roll = a.as_transform3d().euler_zyx()
    assert wrap_angle(yaw - a.yaw_rad) == pytest.approx(0.0, abs=1e-12)
    assert pitch == roll == 0.0


def test_examples_and_wrapping() -> None:
    T_odom_base = Transform2D(math.pi / 2, np.array([1.0, 0.0]))
    T_base_laser = Transform2D(0.0, np.array([0.2, 0.0]))
    np.testing.assert_allclose((T_odom_base @ T_base_laser).translation, [1.0, 0.2], atol=1e-15)
    assert Transform2D(3 * math.pi, np.zeros(2)).yaw_rad == pytest.approx(-math.pi)
    T = Transform2D.from_rotation([[0.0, -1.0], [1.0, 0.0]], [1.0, 2.0])
    assert T.yaw_rad == pytest.approx(math.pi / 2)
    assert Transform2D.from_matrix(T.as_matrix()).allclose(T, atol=0.0)
    # half-turn: log at θ = -π (the wrapped end) is finite and exact
    xi = np.array([1.0, -2.0, -math.pi])
    np.testing.assert_allclose(se2_log(se2_exp(xi)), xi, atol=1e-12)
    assert se2_exp(np.zeros((5, 3))).shape == (5, 3, 3)
    assert se2_adjoint(se2_exp(np.zeros((5, 3)))).shape == (5, 3, 3)
    assert "Transform2D(yaw_rad=" in repr(T)


def test_errors() -> None:
    with pytest.raises(GeometryError, match=r"yaw_rad: expected a scalar, got shape \(2,\)"):
        Transform2D(np.zeros(2), np.zeros(2))  # type: ignore[arg-type]
    with pytest.raises(GeometryError, match=r"translation: expected shape \(\.\.\., 2\)"):
        Transform2D(0.0, np.zeros(3))
    with pytest.raises(GeometryError, match="expected a 2D rigid transform"):
        Transform2D.from_matrix(np.diag([1.0, -1.0, 1.0]))
    with pytest.raises(GeometryError, match=r"rotation: expected shape \(2, 2\), got \(3, 3\)"):
        Transform2D.from_rotation(np.eye(3), [0.0, 0.0])
    with pytest.raises(GeometryError, match=r"T: expected shape \(\.\.\., 3, 3\), got \(4, 4\)"):
        se2_log(np.eye(4))
