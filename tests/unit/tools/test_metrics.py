"""vind.tools.metrics: error statistics, ATE, MSE, RPE and heading error against known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vind.geometry import (
    quat_from_euler_zyx,
)
from vind.tools import (
    ErrorStats,
    EvaluationError,
    PoseTrajectory,
    absolute_trajectory_error,
    evaluate,
    heading_error,
    mean_squared_error,
    relative_pose_error,
    squared_position_errors,
)

from ._helpers import R_TRUE, T_TRUE, S, helix, line, transformed


def test_error_stats_known_values_and_empty() -> None:
    s = ErrorStats.of([3.0, 4.0])
    assert s.count == 2
    assert s.rmse == pytest.approx(math.sqrt(12.5))
    assert (s.mean, s.median, s.min, s.max, s.std) == (3.5, 3.5, 3.0, 4.0, 0.5)
    empty = ErrorStats.of([])
    assert empty.count == 0 and math.isnan(empty.rmse)


def test_ate_and_mse_of_known_noise() -> None:
    rng = np.random.default_rng(7)
    ref = helix(20_000, rate_hz=200.0)
    sigma = 0.05
    noisy = PoseTrajectory(
        ref.stamps_ns, ref.position_m + rng.normal(0.0, sigma, (len(ref), 3)), ref.q_wxyz
    )
    ev = evaluate(noisy, ref, align="none")
    # E|e|² = 3σ², so RMSE → √3 σ and MSE → 3σ²; relative s.e. of the MSE ≈ √(2/3N) ≈ 0.6 %
    assert ev.ate.translation.rmse == pytest.approx(math.sqrt(3) * sigma, rel=0.01)
    assert ev.mse_m2 == pytest.approx(3 * sigma**2, rel=0.02)
    # the mean of a Maxwell-distributed norm: 2σ√(2/π)
    assert ev.ate.translation.mean == pytest.approx(2 * sigma * math.sqrt(2 / math.pi), rel=0.01)
    # se3 alignment fits a little of the noise away but not more than a few parameters' worth
    assert evaluate(noisy, ref).ate.translation.rmse == pytest.approx(
        math.sqrt(3) * sigma, rel=0.01
    )


def test_constant_offset_gives_exact_statistics() -> None:
    ref = helix(100)
    off = PoseTrajectory(ref.stamps_ns, ref.position_m + np.array([0.0, 0.3, 0.4]), ref.q_wxyz)
    ate = absolute_trajectory_error(off, ref)
    s = ate.translation
    assert (s.rmse, s.mean, s.median, s.max) == pytest.approx((0.5, 0.5, 0.5, 0.5))
    assert mean_squared_error(off, ref) == pytest.approx(0.25)
    assert ate.rotation is not None and ate.rotation.max < 1e-15
    # relative errors ignore a constant offset
    assert relative_pose_error(off, ref, 0.5, "s").translation.max < 1e-12


def test_squared_errors_average_over_monte_carlo_runs() -> None:
    rng = np.random.default_rng(3)
    truth = np.zeros((400, 50, 2))
    sig = np.linspace(0.1, 1.0, 50)  # growing error over time
    est = truth + rng.normal(size=truth.shape) * sig[None, :, None]
    mse_t = np.mean(squared_position_errors(est, truth), axis=0)
    assert mse_t.shape == (50,)
    np.testing.assert_allclose(mse_t, 2 * sig**2, rtol=0.25)
    with pytest.raises(EvaluationError, match="one shape"):
        squared_position_errors(np.zeros((3, 2)), np.zeros((3, 3)))


def test_rpe_over_time_known_scale_error() -> None:
    ref = line(101, 10.0, 1.0, name="ref")
    fast = line(101, 10.0, 1.1, name="est")  # 10 % too fast
    rpe = relative_pose_error(fast, ref, 1.0, "s")
    assert rpe.pairs.shape == (91, 2)
    np.testing.assert_array_equal(rpe.pairs[:, 1] - rpe.pairs[:, 0], 10)
    np.testing.assert_allclose(rpe.translation_errors_m, 0.1, atol=1e-12)
    assert rpe.rotation is not None and rpe.rotation.max == 0.0


def test_rpe_rotation_known_rate_error() -> None:
    n = 51
    stamps = np.arange(n) * (S // 10)
    t = np.arange(n) / 10
    ref = PoseTrajectory(stamps, np.zeros((n, 3)), quat_from_euler_zyx(0.2 * t, 0.0, 0.0))
    est = PoseTrajectory(stamps, np.zeros((n, 3)), quat_from_euler_zyx(0.25 * t, 0.0, 0.0))
    rpe = relative_pose_error(est, ref, 2.0, "s")
    assert rpe.rotation_errors_rad is not None
    np.testing.assert_allclose(rpe.rotation_errors_rad, 0.1, atol=1e-12)  # 0.05 rad/s × 2 s
    h = heading_error(est, ref)
    np.testing.assert_allclose(h.errors_rad, 0.05 * t, atol=1e-12)


def test_rpe_over_distance_picks_the_first_sample_far_enough() -> None:
    x = np.array([0.0, 0.3, 0.5, 1.2, 1.4, 2.6, 2.7])
    ref = PoseTrajectory(np.arange(7) * S, np.column_stack([x, 0 * x, 0 * x]), name="ref")
    rpe = relative_pose_error(ref, ref, 1.0, "m")
    np.testing.assert_array_equal(rpe.pairs, [[0, 3], [1, 4], [2, 5], [3, 5], [4, 5]])
    assert rpe.rotation is None
    assert rpe.translation.max == 0.0
    with pytest.raises(EvaluationError, match="RPE delta"):
        relative_pose_error(ref, ref, 0.0)
    with pytest.raises(EvaluationError, match="RPE unit"):
        relative_pose_error(ref, ref, 1.0, "deg")  # type: ignore[arg-type]
    # shorter than the delta: no pairs, NaN statistics
    short = relative_pose_error(ref, ref, 10.0, "m")
    assert short.translation.count == 0 and math.isnan(short.translation.rmse)


def test_rpe_is_invariant_to_a_rigid_transform_of_the_estimate() -> None:
    rng = np.random.default_rng(5)
    ref = helix(300)
    est0 = PoseTrajectory(
        ref.stamps_ns, ref.position_m + rng.normal(0, 0.02, (300, 3)), ref.q_wxyz, "est"
    )
    moved = transformed(est0, R_TRUE, T_TRUE)
    a = relative_pose_error(est0, ref, 1.0, "m")
    b = relative_pose_error(moved, ref, 1.0, "m")
    np.testing.assert_allclose(a.translation_errors_m, b.translation_errors_m, atol=1e-12)
    assert a.rotation_errors_rad is not None and b.rotation_errors_rad is not None
    np.testing.assert_allclose(a.rotation_errors_rad, b.rotation_errors_rad, atol=1e-7)


def test_heading_error_wraps_and_needs_orientation() -> None:
    n = 5
    stamps = np.arange(n) * S
    yaw = np.full(n, 3.1)
    ref = PoseTrajectory(stamps, np.zeros((n, 3)), quat_from_euler_zyx(yaw, 0.0, 0.0))
    est = PoseTrajectory(stamps, np.zeros((n, 3)), quat_from_euler_zyx(yaw + 0.1, 0.0, 0.0))
    h = heading_error(est, ref)
    np.testing.assert_allclose(h.errors_rad, 0.1, atol=1e-12)  # across ±π
    assert h.stats.max == pytest.approx(0.1)
    with pytest.raises(EvaluationError, match="has no orientation"):
        heading_error(PoseTrajectory(stamps, np.zeros((n, 3)), name="p"), ref)
    # evaluate leaves heading out for a position-only side
    pos_only = PoseTrajectory(stamps, np.zeros((n, 3)), name="gps")
    assert evaluate(est, pos_only, align="none").heading is None
