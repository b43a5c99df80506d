"""Tests of vind.geometry.angles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vind.errors import GeometryError
from vind.geometry import angle_diff, wrap_angle

angles = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False)


@settings(max_examples=200)
@given(angles)
def test_wrap_range_and_equivalence(a: float) -> None:
    w = wrap_angle(a)
    assert isinstance(w, float)
    assert -math.pi <= w < math.pi
    # same direction on the circle
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


@settings(max_examples=100)
@given(angles, angles)
def test_angle_diff_is_shortest_signed(a: float, b: float) -> None:
    d = angle_diff(a, b)
    assert -math.pi <= d < math.pi
    # b + d points where a points, and no shorter rotation exists (|d| <= π)
    assert math.isclose(math.cos(b + d), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(b + d), math.sin(a), abs_tol=1e-9)


def test_wrap_edges() -> None:
    assert wrap_angle(math.pi) == -math.pi
    assert wrap_angle(-math.pi) == -math.pi
    assert wrap_angle(0.0) == 0.0
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-3 * math.pi / 2) == pytest.approx(math.pi / 2)
    assert wrap_angle(1) == pytest.approx(1.0)
    # a tiny negative angle must not be rounded up to +π
    out = wrap_angle(np.array([-1e-300, -5e-17, np.nextafter(math.pi, 0.0)]))
    assert np.all(out < math.pi)
    assert np.all(out >= -math.pi)


def test_angle_diff_examples() -> None:
    assert angle_diff(0.1, -0.1) == pytest.approx(0.2)
    assert angle_diff(math.pi - 0.1, -math.pi + 0.1) == pytest.approx(-0.2)
    assert angle_diff(-math.pi + 0.1, math.pi - 0.1) == pytest.approx(0.2)


def test_arrays_keep_shape() -> None:
    a = np.linspace(-20.0, 20.0, 12).reshape(3, 4)
    out = wrap_angle(a)
    assert out.shape == (3, 4)
    np.testing.assert_allclose(np.exp(1j * out), np.exp(1j * a), atol=1e-12)
    d = angle_diff(a, np.zeros(4))
    assert d.shape == (3, 4)


def test_rejects_non_finite() -> None:
    with pytest.raises(GeometryError, match="angle_rad: expected finite values"):
        wrap_angle(float("nan"))
    with pytest.raises(GeometryError, match="b_rad: expected finite values"):
        angle_diff(0.0, float("inf"))
