"""vind.tools.alignment: SE(3), Sim(3), yaw-only SE(2) and origin alignment, Umeyama."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vind.geometry import (
    matrix_from_rotvec,
    rotation_2d,
)
from vind.tools import (
    EvaluationError,
    PoseTrajectory,
    align_trajectory,
    evaluate,
    fit_alignment,
    umeyama,
)

from ._helpers import R_TRUE, T_TRUE, estimate_of, helix, transformed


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
