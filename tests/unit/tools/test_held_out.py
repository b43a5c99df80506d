"""Held-out scoring: the split, and the prediction of a pose sensor's samples through an
extrinsic and a clock offset (exact on a synthetic track, wrong extrinsics are seen)."""

from __future__ import annotations

import numpy as np
import pytest

from vind.geometry import matrix_from_quat, quat_from_matrix, so3_exp
from vind.msg import MessageBatch, MessageKind
from vind.tools.errors import EvaluationError
from vind.tools.held_out import score_held_out_poses, split_every


def _track(t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = np.stack([np.sin(t_s), np.cos(0.5 * t_s), 0.1 * t_s], axis=1)
    q = quat_from_matrix(so3_exp(np.stack([0.2 * t_s, 0.1 * np.sin(t_s), 0 * t_s], axis=1)))
    return p, q


def _poses(stamps_ns: np.ndarray, values: np.ndarray) -> MessageBatch:
    n = stamps_ns.shape[0]
    return MessageBatch(
        MessageKind.POSE3D,
        stamps_ns,
        values,
        np.tile(np.eye(6) * 1e-6, (n, 1, 1)),
        np.full(n, 63, dtype=np.int64),
        "vicon",
    )


def test_prediction_through_extrinsic_and_offset_is_exact_and_wrong_ones_are_seen() -> None:
    t_track = np.arange(0, 10.0, 0.005)
    p, q = _track(t_track)
    stamps = np.round(t_track * 1e9).astype(np.int64)
    t_e, R_e = np.array([0.1, -0.02, 0.05]), so3_exp(np.array([0.3, -0.2, 1.0]))
    offset = 0.0123
    # the sensor reports the marker pose at its own stamps, late by `offset`
    t_meas = np.arange(1.0, 9.0, 0.01)
    pm, qm = _track(t_meas + offset)
    Rm = matrix_from_quat(qm)
    values = np.concatenate([pm + Rm @ t_e, quat_from_matrix(Rm @ R_e)], axis=1)
    held = _poses(np.round(t_meas * 1e9).astype(np.int64), values)
    good = score_held_out_poses(stamps, p, q, held, t_e, quat_from_matrix(R_e), offset)
    assert good.count == t_meas.shape[0]
    assert good.position_rmse_m < 1e-4 and good.rotation_rmse_deg < 0.01
    bad = score_held_out_poses(stamps, p, q, held, 0 * t_e, quat_from_matrix(R_e), 0.0)
    assert bad.position_rmse_m > 0.05
    later = score_held_out_poses(
        stamps, p, q, held, t_e, quat_from_matrix(R_e), offset, start_ns=5 * 10**9
    )
    assert later.count == pytest.approx(good.count / 2, abs=2)


def test_split_every_and_its_errors() -> None:
    stamps = np.arange(10, dtype=np.int64)
    batch = _poses(stamps, np.tile([0, 0, 0, 1.0, 0, 0, 0], (10, 1)))
    kept, held = split_every(batch, 5, 1)
    assert list(kept.stamps_ns) == [1, 6] and len(held) == 8
    with pytest.raises(EvaluationError, match="expected every ≥ 2"):
        split_every(batch, 1)
    with pytest.raises(EvaluationError, match="no held-out sample inside the track"):
        score_held_out_poses(
            stamps + 100,
            np.zeros((10, 3)),
            np.tile([1.0, 0, 0, 0], (10, 1)),
            batch,
            np.zeros(3),
            np.array([1.0, 0, 0, 0]),
            0.0,
        )
