"""Cross-correlation of rate magnitudes (offsets of a fraction of a second to seconds) and
Kabsch rotations."""

from __future__ import annotations

import numpy as np
import pytest

from vind.calibration.initialization import (
    angular_rate_from_poses,
    cross_correlation_offset,
    kabsch,
)
from vind.errors import CalibrationError
from vind.geometry import so3_exp

# the compiled kernels compile once per machine: keep these tests on one xdist worker
pytestmark = pytest.mark.xdist_group("calibration")


def _signal(t: np.ndarray) -> np.ndarray:
    out: np.ndarray = np.abs(np.sin(1.3 * t) + 0.6 * np.sin(3.1 * t + 1.0) + 0.3 * np.sin(7.7 * t))
    return out


@pytest.mark.parametrize("tau", [0.3, -0.3, 0.0123, 2.7, -4.2])
def test_cross_correlation_finds_the_offset(tau: float) -> None:
    """A sensor whose sample stamped t_s is valid at t_s + τ on the reference clock."""
    rng = np.random.default_rng(0)
    t_ref = np.arange(0.0, 30.0, 1 / 200)
    t_sen = np.arange(0.0, 30.0, 1 / 100) + 0.0037
    s_ref = _signal(t_ref) + rng.normal(0, 0.05, t_ref.size)
    s_sen = 2.0 * _signal(t_sen + tau) + 1.0 + rng.normal(0, 0.05, t_sen.size)  # scale/shift
    est, rho = cross_correlation_offset(t_ref, s_ref, t_sen, s_sen, max_offset_s=5.0)
    assert est == pytest.approx(tau, abs=1e-3)
    assert rho > 0.9


def test_cross_correlation_respects_the_search_range() -> None:
    t = np.arange(0.0, 20.0, 0.01)
    with pytest.raises(CalibrationError, match="do not overlap"):
        cross_correlation_offset(t, _signal(t), t + 100.0, _signal(t), max_offset_s=1.0)


def test_kabsch_recovers_a_rotation() -> None:
    rng = np.random.default_rng(1)
    R = so3_exp(np.array([0.3, -2.0, 1.1]))
    a = rng.normal(size=(200, 3))
    b = a @ R.T + rng.normal(0, 1e-3, (200, 3))
    np.testing.assert_allclose(kabsch(a, b), R, atol=1e-3)
    assert np.linalg.det(kabsch(a, -b)) == pytest.approx(1.0)  # a rotation, never a reflection


def test_angular_rate_from_poses() -> None:
    t = np.arange(0.0, 2.0, 0.01)
    w = np.array([0.2, -0.5, 1.0])
    R = so3_exp(t[:, None] * w)
    ts, ws = angular_rate_from_poses(t, R)
    np.testing.assert_allclose(ws, np.broadcast_to(w, ws.shape), atol=1e-9)
    assert ts.shape[0] == ws.shape[0]
