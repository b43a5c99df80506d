"""Tests of vind.geometry.so3: exp/log, hat/vee and the Jacobians (by finite differences)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from scipy.spatial.transform import Rotation

from vind.errors import GeometryError
from vind.geometry import (
    skew,
    so3_exp,
    so3_left_jacobian,
    so3_left_jacobian_inverse,
    so3_log,
    so3_right_jacobian,
    so3_right_jacobian_inverse,
    vee,
)
from vind.geometry.checks import FloatArray

from ._strategies import rotvecs, vec3


def numeric_right_jacobian(phi: FloatArray, h: float = 1e-6) -> FloatArray:
    """Columns ``log(exp(φ)ᵀ exp(φ + h eᵢ)) / h``, by central differences."""
    R = so3_exp(phi)
    J = np.zeros((3, 3))
    for i in range(3):
        d = np.zeros(3)
        d[i] = h
        J[:, i] = (so3_log(R.T @ so3_exp(phi + d)) - so3_log(R.T @ so3_exp(phi - d))) / (2 * h)
    return J


def numeric_left_jacobian(phi: FloatArray, h: float = 1e-6) -> FloatArray:
    """Columns ``log(exp(φ + h eᵢ) exp(φ)ᵀ) / h``, by central differences."""
    R = so3_exp(phi)
    J = np.zeros((3, 3))
    for i in range(3):
        d = np.zeros(3)
        d[i] = h
        J[:, i] = (so3_log(so3_exp(phi + d) @ R.T) - so3_log(so3_exp(phi - d) @ R.T)) / (2 * h)
    return J


@settings(max_examples=50)
@given(vec3(), vec3())
def test_skew_is_cross_product_and_vee_inverts(v: FloatArray, u: FloatArray) -> None:
    S = skew(v)
    np.testing.assert_allclose(S, -S.T)
    np.testing.assert_allclose(S @ u, np.cross(v, u), atol=1e-12)
    np.testing.assert_array_equal(vee(S), v)


@settings(max_examples=100)
@given(rotvecs())
def test_exp_log_inverse(phi: FloatArray) -> None:
    R = so3_exp(phi)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(R, Rotation.from_rotvec(phi).as_matrix(), atol=1e-14)
    np.testing.assert_allclose(so3_log(R), phi, atol=1e-12, rtol=1e-10)


@settings(max_examples=100)
@given(rotvecs())
def test_jacobian_identities(phi: FloatArray) -> None:
    Jr, Jl = so3_right_jacobian(phi), so3_left_jacobian(phi)
    np.testing.assert_allclose(Jl, so3_right_jacobian(-phi), atol=1e-15)
    np.testing.assert_allclose(Jl, so3_exp(phi) @ Jr, atol=1e-14)
    np.testing.assert_allclose(Jl @ phi, phi, atol=1e-14)
    np.testing.assert_allclose(so3_right_jacobian_inverse(phi) @ Jr, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(so3_left_jacobian_inverse(phi) @ Jl, np.eye(3), atol=1e-12)


@settings(max_examples=40)
@given(rotvecs(max_angle=3.0))
def test_jacobians_match_finite_differences_of_exp(phi: FloatArray) -> None:
    np.testing.assert_allclose(so3_right_jacobian(phi), numeric_right_jacobian(phi), atol=1e-8)
    np.testing.assert_allclose(so3_left_jacobian(phi), numeric_left_jacobian(phi), atol=1e-8)


@pytest.mark.parametrize(
    "theta", [0.0, 1e-12, 1e-8, 1e-4, 0.049999, 0.05, 0.050001, 0.5, 2.0, math.pi - 1e-6]
)
def test_series_and_closed_forms_agree_across_thresholds(theta: float) -> None:
    axis = np.array([0.3, -0.4, 0.866])
    axis /= np.linalg.norm(axis)
    phi = theta * axis
    # On both sides of the series/closed-form switch (θ = 0.05) the Jacobian and its inverse
    # stay consistent to rounding, and match finite differences where those are meaningful.
    Jr = so3_right_jacobian(phi)
    np.testing.assert_allclose(so3_right_jacobian_inverse(phi) @ Jr, np.eye(3), atol=1e-14)
    if theta > 1e-3:
        np.testing.assert_allclose(Jr, numeric_right_jacobian(phi), atol=1e-8)
    else:
        # J_r(φ) = I - ½[φ]× + O(θ²)
        np.testing.assert_allclose(Jr, np.eye(3) - 0.5 * skew(phi), atol=theta**2)


def test_log_near_pi_and_at_pi() -> None:
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    for eps in (1e-3, 1e-7, 1e-10, 0.0):
        phi = (math.pi - eps) * axis
        out = so3_log(so3_exp(phi))
        if eps == 0.0:  # ±axis·π are the same rotation
            out = out * np.sign(out @ axis)
        np.testing.assert_allclose(out, phi, atol=1e-8, err_msg=f"eps={eps}")
    # J_r⁻¹ stays finite at θ = π
    assert np.all(np.isfinite(so3_right_jacobian_inverse(math.pi * axis)))


def test_zero_angle_exact() -> None:
    np.testing.assert_array_equal(so3_exp(np.zeros(3)), np.eye(3))
    np.testing.assert_array_equal(so3_log(np.eye(3)), np.zeros(3))
    for J in (so3_right_jacobian, so3_left_jacobian, so3_right_jacobian_inverse):
        np.testing.assert_array_equal(J(np.zeros(3)), np.eye(3))


def test_vectorised() -> None:
    phi = np.random.default_rng(7).normal(size=(4, 5, 3))
    assert so3_exp(phi).shape == (4, 5, 3, 3)
    assert so3_right_jacobian(phi).shape == (4, 5, 3, 3)
    assert skew(phi).shape == (4, 5, 3, 3)
    assert vee(skew(phi)).shape == (4, 5, 3)
    np.testing.assert_allclose(
        so3_left_jacobian(phi)[2, 3], so3_left_jacobian(phi[2, 3]), atol=1e-15
    )


def test_errors() -> None:
    with pytest.raises(GeometryError, match=r"phi_rad: expected shape \(\.\.\., 3\), got \(4,\)"):
        so3_exp(np.zeros(4))
    with pytest.raises(GeometryError, match=r"S: expected shape \(\.\.\., 3, 3\), got \(2, 2\)"):
        vee(np.zeros((2, 2)))
    with pytest.raises(GeometryError, match="R: expected a rotation matrix"):
        so3_log(np.zeros((3, 3)))
