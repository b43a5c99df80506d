"""vind.tools.consistency: NEES and its χ² test."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vind.tools import (
    EvaluationError,
    covariance_from_sigmas,
    nees,
    nees_test,
)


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
