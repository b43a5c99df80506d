"""Tests of vind.geometry.checks: shapes, finiteness and SO(3) validation."""

from __future__ import annotations

import numpy as np
import pytest

from vind.errors import GeometryError, VindError
from vind.geometry import (
    as_quat_wxyz,
    as_rotation_matrix,
    as_vectors,
    check_rotation_matrix,
    check_unit_quat,
    is_rotation_matrix,
    is_unit_quat,
    matrix_from_euler_zyx,
)


def test_geometry_error_is_a_value_error_and_a_vind_error() -> None:
    with pytest.raises(ValueError, match=r"expected shape \(\.\.\., 3\)"):
        as_vectors([1.0, 2.0], 3, "v")
    with pytest.raises(VindError):
        as_vectors([1.0, 2.0], 3, "v")


@pytest.mark.parametrize(
    ("value", "pattern"),
    [
        ([1.0, 2.0], r"v: expected shape \(\.\.\., 3\), got \(2,\)"),
        (5.0, r"v: expected shape \(\.\.\., 3\), got \(\)"),
        ([[1.0, 2.0, 3.0, 4.0]], r"got \(1, 4\)"),
        ([1.0, np.nan, 0.0], r"v: expected finite values, got 1 non-finite of 3"),
        ([np.inf, 0.0, -np.inf], r"got 2 non-finite"),
        (["a", "b", "c"], r"v: expected an array of real numbers"),
    ],
)
def test_as_vectors_rejects_bad_input(value: object, pattern: str) -> None:
    with pytest.raises(GeometryError, match=pattern):
        as_vectors(value, 3, "v")  # type: ignore[arg-type]


def test_as_vectors_accepts_stacks() -> None:
    out = as_vectors(np.zeros((2, 5, 3), dtype=np.float32), 3, "v")
    assert out.dtype == np.float64
    assert out.shape == (2, 5, 3)


def test_as_quat_rejects_zero_quaternion() -> None:
    with pytest.raises(GeometryError, match=r"q_wxyz: expected non-zero quaternions.*1 of zero"):
        as_quat_wxyz([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])


def test_rotation_checks() -> None:
    R = matrix_from_euler_zyx(0.3, -0.2, 1.0)
    assert is_rotation_matrix(R)
    assert is_rotation_matrix(np.stack([R, np.eye(3)]))
    check_rotation_matrix(R)
    reflection = np.diag([1.0, 1.0, -1.0])
    assert not is_rotation_matrix(reflection)
    assert not is_rotation_matrix(2.0 * np.eye(3))
    assert not is_rotation_matrix(np.eye(4))
    assert not is_rotation_matrix(np.full((3, 3), np.nan))
    with pytest.raises(GeometryError, match=r"R: expected a rotation matrix .* det R = -1"):
        check_rotation_matrix(reflection)
    with pytest.raises(GeometryError, match=r"max \|RᵀR - I\| = 3"):
        check_rotation_matrix(2.0 * np.eye(3))
    with pytest.raises(GeometryError, match=r"first bad at flat index 1"):
        as_rotation_matrix(np.stack([np.eye(3), reflection]))
    with pytest.raises(GeometryError, match=r"R: expected shape \(\.\.\., 3, 3\), got \(3, 2\)"):
        as_rotation_matrix(np.zeros((3, 2)))
    # atol=None checks only shape and finiteness
    assert as_rotation_matrix(2.0 * np.eye(3), atol=None).shape == (3, 3)


def test_unit_quat_checks() -> None:
    assert is_unit_quat([1.0, 0.0, 0.0, 0.0])
    assert is_unit_quat(np.array([[0.5, 0.5, 0.5, 0.5]]))
    assert not is_unit_quat([1.0, 1.0, 0.0, 0.0])
    assert not is_unit_quat([1.0, 0.0, 0.0])
    check_unit_quat([0.0, 0.0, 0.0, -1.0])
    with pytest.raises(GeometryError, match=r"expected unit quaternions .* got norm 2"):
        check_unit_quat([2.0, 0.0, 0.0, 0.0])
