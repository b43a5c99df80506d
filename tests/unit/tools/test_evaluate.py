"""vind.tools.evaluate: association, alignment and metrics against known answers."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vind.geometry import (
    matrix_from_rotvec,
    quat_from_euler_zyx,
    rotation_2d,
    wrap_angle,
)
from vind.tools import (
    Alignment,
    ErrorStats,
    EvaluationError,
    PoseTrajectory,
    absolute_trajectory_error,
    align_trajectory,
    associate,
    covariance_from_sigmas,
    evaluate,
    fit_alignment,
    heading_error,
    mean_squared_error,
    nees,
    nees_test,
    relative_pose_error,
    squared_position_errors,
    umeyama,
)

from ._helpers import R_TRUE, T_TRUE, estimate_of, helix, transformed

S = 1_000_000_000  # ns per s


def _line(
    n: int, rate_hz: float, speed_m_s: float, t0_ns: int = 0, name: str = ""
) -> PoseTrajectory:
    """Straight line along x at constant speed, identity orientation."""
    stamps = t0_ns + np.round(np.arange(n) * S / rate_hz).astype(np.int64)
    t = (stamps - stamps[0]) * 1e-9
    pos = np.column_stack([speed_m_s * t, np.zeros(n), np.zeros(n)])
    return PoseTrajectory(stamps, pos, np.tile([1.0, 0, 0, 0], (n, 1)), name)


# --- PoseTrajectory ----------------------------------------------------------------------------


def test_trajectory_validates_shapes_order_and_values() -> None:
    with pytest.raises(EvaluationError, match=r"position_m: expected shape \(2, 3\)"):
        PoseTrajectory(np.array([0, 1]), np.zeros((3, 3)))
    with pytest.raises(EvaluationError, match="must increase strictly; sample 2"):
        PoseTrajectory(np.array([0, 5, 5]), np.zeros((3, 3)))
    with pytest.raises(EvaluationError, match=r"est: position_m\[1\] is not finite"):
        PoseTrajectory(np.array([0, 1]), np.array([[0, 0, 0], [np.nan, 0, 0]]), name="est")
    with pytest.raises(EvaluationError, match="q_wxyz"):
        PoseTrajectory(np.array([0, 1]), np.zeros((2, 3)), np.zeros((2, 4)))
    with pytest.raises(EvaluationError, match="integer nanoseconds"):
        PoseTrajectory(np.array([0.5, 1.5]), np.zeros((2, 3)))


def test_trajectory_is_read_only_and_normalises_quaternions() -> None:
    q = np.array([[2.0, 0, 0, 0], [0, 0, 0, 3.0]])
    tr = PoseTrajectory(np.array([0, 1]), np.zeros((2, 3)), q)
    assert tr.q_wxyz is not None
    np.testing.assert_allclose(tr.q_wxyz, [[1, 0, 0, 0], [0, 0, 0, 1]])
    with pytest.raises(ValueError, match="read-only"):
        tr.position_m[0, 0] = 1.0


def test_from_unsorted_sorts_and_keeps_the_last_duplicate() -> None:
    tr = PoseTrajectory.from_unsorted(
        [30, 10, 20, 10], [[3, 0, 0], [1, 0, 0], [2, 0, 0], [9, 0, 0]]
    )
    np.testing.assert_array_equal(tr.stamps_ns, [10, 20, 30])
    np.testing.assert_array_equal(tr.position_m[:, 0], [9, 2, 3])


def test_trajectory_properties() -> None:
    tr = _line(11, 10.0, 2.0)
    assert len(tr) == 11 and tr.duration_s == pytest.approx(1.0)
    np.testing.assert_allclose(tr.path_length_m()[-1], 2.0)
    np.testing.assert_allclose(tr.yaw_rad, 0.0)
    pos_only = PoseTrajectory(tr.stamps_ns, tr.position_m, name="tracker")
    assert not pos_only.has_orientation
    with pytest.raises(EvaluationError, match="tracker: has no orientation"):
        _ = pos_only.yaw_rad


# --- statistics -----------------------------------------------------------------------------------


def test_error_stats_known_values_and_empty() -> None:
    s = ErrorStats.of([3.0, 4.0])
    assert s.count == 2
    assert s.rmse == pytest.approx(math.sqrt(12.5))
    assert (s.mean, s.median, s.min, s.max, s.std) == (3.5, 3.5, 3.0, 4.0, 0.5)
    empty = ErrorStats.of([])
    assert empty.count == 0 and math.isnan(empty.rmse)


# --- association ----------------------------------------------------------------------------------


def test_interpolation_handles_a_time_offset_exactly_on_linear_motion() -> None:
    ref = _line(201, 100.0, 1.5, t0_ns=10 * S, name="ref")
    # estimate at 30 Hz, stamps 3 ms off the reference grid, same motion
    stamps = 10 * S + 3_000_000 + np.arange(50) * (S // 30)
    t = (stamps - 10 * S) * 1e-9
    est = PoseTrajectory(
        stamps, np.column_stack([1.5 * t, 0 * t, 0 * t]), np.tile([1.0, 0, 0, 0], (50, 1))
    )
    pairs = associate(est, ref, method="interpolate", max_dt_s=0.01)
    assert len(pairs) == 50
    np.testing.assert_allclose(pairs.reference.position_m, est.position_m, atol=1e-12)
    np.testing.assert_array_equal(pairs.reference.stamps_ns, est.stamps_ns)
    ev = evaluate(est, ref, align="none", max_dt_s=0.01)
    assert ev.ate.translation.max < 1e-12
    # nearest association sees the 3 ms offset: 1.5 m/s × 3 ms = 4.5 mm (or 7 ms on the
    # other side for some samples, whichever is nearer)
    near = associate(est, ref, method="nearest", max_dt_s=0.01)
    err = np.linalg.norm(near.estimate.position_m - near.reference.position_m, axis=1)
    np.testing.assert_allclose(err, 1.5 * near.dt_s, atol=1e-12)
    assert err.max() > 1e-3


def test_time_offset_parameter_undoes_a_clock_offset() -> None:
    ref = _line(300, 100.0, 1.0, t0_ns=5 * S, name="ref")
    late = PoseTrajectory(ref.stamps_ns + 200_000_000, ref.position_m, ref.q_wxyz, "est")
    raw = evaluate(late, ref, align="none")
    assert raw.ate.translation.rmse == pytest.approx(0.2, abs=1e-9)  # 1 m/s × 0.2 s
    fixed = evaluate(late, ref, align="none", time_offset_s=-0.2)
    assert fixed.ate.translation.max < 1e-9
    assert len(fixed.association) == 300


def test_slerp_interpolates_orientation() -> None:
    n = 101
    stamps = np.arange(n) * (S // 10)
    yaw = 0.5 * np.arange(n) / 10  # 0.5 rad/s about z
    ref = PoseTrajectory(stamps, np.zeros((n, 3)), quat_from_euler_zyx(yaw, 0.0, 0.0), "ref")
    mid = stamps[:-1] + S // 20
    est = PoseTrajectory(mid, np.zeros((n - 1, 3)), quat_from_euler_zyx(yaw[:-1] + 0.025, 0.0, 0.0))
    pairs = associate(est, ref, max_dt_s=0.06)
    assert len(pairs) == n - 1
    np.testing.assert_allclose(pairs.reference.yaw_rad, wrap_angle(yaw[:-1] + 0.025), atol=1e-12)


def test_tolerance_drops_samples_across_gaps_and_outside_the_reference() -> None:
    ref = _line(100, 10.0, 1.0, name="ref")
    keep = np.r_[0:40, 60:100]  # a 2.1 s gap
    gappy = ref.subset(keep)
    est = PoseTrajectory(ref.stamps_ns + 20_000_000, ref.position_m, ref.q_wxyz)  # +20 ms
    pairs = associate(est, gappy, max_dt_s=0.09)
    # inside the gap nothing is interpolated; the last sample lies after the reference ends
    assert not np.any((pairs.estimate_index >= 39) & (pairs.estimate_index < 60))
    assert 99 not in pairs.estimate_index
    assert len(pairs) == 39 + 39
    near = associate(est, gappy, method="nearest", max_dt_s=0.03)
    assert len(near) == 80  # every sample has its reference 20 ms away, also at the end


def test_no_overlap_says_why() -> None:
    ref = _line(10, 10.0, 1.0, t0_ns=1_000 * S, name="vicon")
    est = _line(10, 10.0, 1.0, t0_ns=3 * S, name="ekf")
    with pytest.raises(
        EvaluationError, match=r"no sample of ekf .*vicon spans 1000.000..1000.900 s.* same base"
    ):
        associate(est, ref)
    with pytest.raises(EvaluationError, match="association method: expected one of"):
        associate(est, ref, method="cubic")  # type: ignore[arg-type]
    with pytest.raises(EvaluationError, match="max_dt_s"):
        associate(est, ref, max_dt_s=-1.0)


# --- alignment ------------------------------------------------------------------------------------


def test_se3_alignment_recovers_a_known_transform() -> None:
    ref = helix()
    est = estimate_of(ref)
    ev = evaluate(est, ref, align="se3")
    np.testing.assert_allclose(ev.alignment.rotation, R_TRUE, atol=1e-12)
    np.testing.assert_allclose(ev.alignment.translation_m, T_TRUE, atol=1e-12)
    assert ev.alignment.scale == 1.0 and ev.alignment.samples == len(ref)
    assert ev.ate.translation.max < 1e-12
    assert ev.ate.rotation is not None and ev.ate.rotation.max < 1e-7
    assert ev.rpe.translation.max < 1e-12
    assert ev.heading is not None and ev.heading.stats.max < 1e-12
    # without alignment the error is large
    assert evaluate(est, ref, align="none").ate.translation.rmse > 1.0


def test_sim3_alignment_recovers_the_scale() -> None:
    ref = helix()
    est = estimate_of(ref, scale=2.5)
    ev = evaluate(est, ref, align="se3", with_scale=True)
    assert ev.alignment.scale == pytest.approx(2.5, rel=1e-12)
    np.testing.assert_allclose(ev.alignment.rotation, R_TRUE, atol=1e-12)
    assert ev.ate.translation.max < 1e-12
    assert evaluate(est, ref, align="se3").ate.translation.rmse > 0.5


def test_se2_alignment_is_yaw_only() -> None:
    ref = helix()
    R = np.eye(3)
    R[:2, :2] = rotation_2d(2.0)
    t = np.array([4.0, -1.0, 0.3])
    est = transformed(ref, R.T, -R.T @ t)  # ref = R est + t, a yaw-only transform
    ev = evaluate(est, ref, align="se2")
    np.testing.assert_allclose(ev.alignment.rotation, R, atol=1e-12)
    np.testing.assert_allclose(ev.alignment.translation_m, t, atol=1e-12)
    assert ev.alignment.yaw_rad == pytest.approx(2.0)
    assert ev.ate.translation.max < 1e-12
    # a transform with roll and pitch cannot be undone by yaw alone, but it can by se3
    tilted = estimate_of(ref)
    assert evaluate(tilted, ref, align="se2").ate.translation.rmse > 0.05
    assert evaluate(tilted, ref, align="se3").ate.translation.rmse < 1e-12
    # with scale
    big = transformed(ref, R.T, -R.T @ t / 3.0, 1.0 / 3.0)
    ev3 = evaluate(big, ref, align="se2", with_scale=True)
    assert ev3.alignment.scale == pytest.approx(3.0)
    assert ev3.ate.translation.max < 1e-12


def test_origin_alignment_matches_the_first_pose() -> None:
    ref = helix()
    est = estimate_of(ref)
    ev = evaluate(est, ref, align="origin")
    assert ev.ate.errors_m[0] < 1e-12
    assert ev.ate.translation.max < 1e-12  # a rigid transform: the first pose fixes it all
    # position only: translation of the first sample only
    pos_only = PoseTrajectory(est.stamps_ns, est.position_m + np.array([1.0, 2.0, 3.0]), name="p")
    al = fit_alignment(pos_only, est, "origin")
    np.testing.assert_allclose(al.rotation, np.eye(3))
    np.testing.assert_allclose(al.translation_m, [-1.0, -2.0, -3.0])


def test_alignment_on_the_first_samples_only() -> None:
    ref = helix()
    est = estimate_of(ref)
    drifted = PoseTrajectory(
        est.stamps_ns, est.position_m + np.linspace(0, 1, len(est))[:, None] ** 4, est.q_wxyz
    )
    ev = evaluate(drifted, ref, n_align=50)
    assert ev.alignment.samples == 50
    assert ev.ate.errors_m[:50].max() < 1e-3
    assert ev.ate.errors_m[-1] > 0.5


def test_alignment_errors() -> None:
    ref = helix(3)
    est = estimate_of(ref)
    with pytest.raises(EvaluationError, match="expected paired samples"):
        fit_alignment(est, ref.subset([0, 1]))
    with pytest.raises(EvaluationError, match="scale can be fitted with se3 or se2, not origin"):
        fit_alignment(est, ref, "origin", with_scale=True)
    with pytest.raises(EvaluationError, match="alignment method: expected one of"):
        fit_alignment(est, ref, "sim3")  # type: ignore[arg-type]
    with pytest.raises(EvaluationError, match="at least 3 pairs"):
        fit_alignment(est.subset([0, 1]), ref.subset([0, 1]), "se3")
    with pytest.raises(EvaluationError, match="at least 2 point pairs"):
        umeyama(np.zeros((1, 3)), np.zeros((1, 3)))
    with pytest.raises(EvaluationError, match="points are all equal"):
        umeyama(np.ones((5, 3)), np.zeros((5, 3)), with_scale=True)


@given(
    rotvec=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
    t=st.lists(st.floats(-100.0, 100.0), min_size=3, max_size=3),
    scale=st.floats(0.1, 10.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_umeyama_recovers_any_similarity(
    rotvec: list[float], t: list[float], scale: float, seed: int
) -> None:
    X = np.random.default_rng(seed).normal(size=(20, 3))
    R = matrix_from_rotvec(rotvec)
    Y = scale * X @ R.T + t
    R_hat, t_hat, s_hat = umeyama(X, Y, with_scale=True)
    np.testing.assert_allclose(R_hat, R, atol=1e-9)
    np.testing.assert_allclose(t_hat, t, atol=1e-7 * (1 + scale))
    assert s_hat == pytest.approx(scale, rel=1e-9)
    assert np.linalg.det(R_hat) == pytest.approx(1.0)


def test_umeyama_never_returns_a_reflection() -> None:
    X = np.random.default_rng(1).normal(size=(30, 3))
    Y = X * [1.0, 1.0, -1.0]  # a mirror image: the best rotation is not the mirror
    R, _, _ = umeyama(X, Y)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_align_trajectory_maps_the_whole_estimate() -> None:
    ref = helix()
    est = estimate_of(ref)
    # the reference covers only the first half; the whole estimate is mapped
    aligned, al = align_trajectory(est, ref.subset(np.arange(250)))
    assert len(aligned) == len(est)
    np.testing.assert_allclose(aligned.position_m, ref.position_m, atol=1e-10)
    assert al.method == "se3" and al.samples == 250
    same, ident = align_trajectory(est, ref, "none")
    assert same is est and ident.method == "none"
    M = al.matrix
    np.testing.assert_allclose(M[:3, :3], R_TRUE, atol=1e-12)
    P = np.diag([1.0, 2.0, 3.0])
    np.testing.assert_allclose(al.apply_covariance(P), R_TRUE @ P @ R_TRUE.T, atol=1e-12)


# --- metrics --------------------------------------------------------------------------------------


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
    ref = _line(101, 10.0, 1.0, name="ref")
    fast = _line(101, 10.0, 1.1, name="est")  # 10 % too fast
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


# --- NEES -----------------------------------------------------------------------------------------


def test_nees_known_value_and_errors() -> None:
    assert nees([1.0, 0.0], np.diag([4.0, 1.0])) == pytest.approx(0.25)
    np.testing.assert_allclose(
        nees([[1.0, 1.0], [2.0, 0.0]], covariance_from_sigmas([[1.0, 2.0], [2.0, 2.0]])),
        [1.25, 1.0],
    )
    with pytest.raises(EvaluationError, match="not positive definite"):
        nees([1.0, 0.0], [[1.0, 0.0], [0.0, -1.0]])
    with pytest.raises(EvaluationError, match=r"errors \(..., d\) and covariances"):
        nees([1.0, 0.0], np.eye(3))
    with pytest.raises(EvaluationError, match="confidence"):
        nees_test([[0.0, 0.0]], [np.eye(2)], [[0.0, 0.0]], confidence=1.5)


def test_nees_test_accepts_a_consistent_and_rejects_an_overconfident_estimator() -> None:
    rng = np.random.default_rng(11)
    n, d = 20_000, 3
    A = rng.normal(size=(n, d, d))
    P = A @ np.transpose(A, (0, 2, 1)) + 0.1 * np.eye(d)
    L = np.linalg.cholesky(P)
    truth = rng.normal(size=(n, d))
    est = truth + np.einsum("nij,nj->ni", L, rng.normal(size=(n, d)))
    ok = nees_test(est, P, truth)
    assert ok.dof == 3 and ok.mean == pytest.approx(3.0, rel=0.03)
    assert ok.lower < 3.0 < ok.upper
    assert ok.fraction_inside == pytest.approx(0.95, abs=0.01)
    over = nees_test(est, P / 4.0, truth)
    assert over.mean == pytest.approx(12.0, rel=0.03) and not over.consistent
    assert over.fraction_inside < 0.7
    json.dumps(ok.as_dict())


# --- pipeline -------------------------------------------------------------------------------------


def test_evaluation_summary_is_json() -> None:
    ref = helix()
    ev = evaluate(estimate_of(ref).renamed("ekf"), ref, rpe_delta=2.0, rpe_unit="s")
    d = ev.as_dict()
    text = json.dumps(d)
    assert '"name": "ekf"' in text
    assert d["mse_m2"] == pytest.approx(0.0, abs=1e-20)
    assert isinstance(ev.alignment, Alignment)
    assert ev.reference is ev.association.reference
