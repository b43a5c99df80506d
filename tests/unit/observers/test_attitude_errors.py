"""vind.observers.attitude_errors: BROAD's total, heading and inclination errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vind.errors import GeometryError
from vind.geometry import quat_from_euler_zyx, quat_multiply
from vind.observers import attitude_error_angles, attitude_errors


def test_heading_and_inclination_split() -> None:
    ref = quat_from_euler_zyx(np.array([0.3, -1.0]), np.array([0.2, 0.4]), np.array([0.1, 0.0]))
    yaw10 = quat_from_euler_zyx(math.radians(10.0), 0.0, 0.0)
    roll5 = quat_from_euler_zyx(0.0, 0.0, math.radians(5.0))
    # an error in the reference (world) frame: q_est = q_err ⊗ q_ref
    total, heading, incl = attitude_error_angles(quat_multiply(yaw10, ref), ref)
    np.testing.assert_allclose(np.degrees(total), 10.0, atol=1e-9)
    np.testing.assert_allclose(np.degrees(heading), 10.0, atol=1e-9)
    np.testing.assert_allclose(np.degrees(incl), 0.0, atol=1e-6)
    total, heading, incl = attitude_error_angles(quat_multiply(roll5, ref), ref)
    np.testing.assert_allclose(np.degrees(incl), 5.0, atol=1e-9)
    np.testing.assert_allclose(np.degrees(heading), 0.0, atol=1e-9)
    # the sign of a quaternion does not matter
    total, _, _ = attitude_error_angles(-quat_multiply(roll5, ref), ref)
    np.testing.assert_allclose(np.degrees(total), 5.0, atol=1e-9)


def test_rmse_over_mask_without_missing_reference() -> None:
    ref = np.tile([1.0, 0.0, 0.0, 0.0], (4, 1))
    est = quat_from_euler_zyx(np.radians([1.0, 2.0, 3.0, 50.0]), np.zeros(4), np.zeros(4))
    ref[1] = np.nan  # an optical dropout: not scored
    e = attitude_errors(est, ref, [True, True, True, False])
    assert e.samples == 2
    assert e.heading_deg == pytest.approx(math.sqrt((1.0 + 9.0) / 2.0))
    assert e.inclination_deg == pytest.approx(0.0, abs=1e-6)


def test_errors() -> None:
    with pytest.raises(GeometryError, match=r"expected shape \(N, 4\)"):
        attitude_errors(np.zeros((3, 3)), np.zeros((3, 4)))
    with pytest.raises(GeometryError, match="expected at least one sample"):
        attitude_errors(np.tile([1.0, 0, 0, 0], (2, 1)), np.full((2, 4), np.nan))
    with pytest.raises(GeometryError, match="mask: expected 2 entries"):
        attitude_errors(np.tile([1.0, 0, 0, 0], (2, 1)), np.tile([1.0, 0, 0, 0], (2, 1)), [True])
