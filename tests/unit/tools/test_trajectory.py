"""vind.tools.trajectory: PoseTrajectory validation, read-only arrays, sorting, properties."""

from __future__ import annotations

import numpy as np
import pytest

from vind.tools import (
    EvaluationError,
    PoseTrajectory,
)

from ._helpers import line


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
    tr = line(11, 10.0, 2.0)
    assert len(tr) == 11 and tr.duration_s == pytest.approx(1.0)
    np.testing.assert_allclose(tr.path_length_m()[-1], 2.0)
    np.testing.assert_allclose(tr.yaw_rad, 0.0)
    pos_only = PoseTrajectory(tr.stamps_ns, tr.position_m, name="tracker")
    assert not pos_only.has_orientation
    with pytest.raises(EvaluationError, match="tracker: has no orientation"):
        _ = pos_only.yaw_rad
