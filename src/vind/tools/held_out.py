"""Scoring a filter against the measurements it did not fuse: a pose sensor's stream split
into the samples the filter fuses and the ones it is scored on, and the error of the
filter's prediction of the held-out ones through a given extrinsic and clock offset.

This needs no ground truth other than the sensor itself, and it scores every configuration
(calibrated, published or no extrinsic) on the same measured quantity: what the sensor
reported at the samples the filter never saw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vind.geometry import matrix_from_quat, quat_multiply, quat_slerp, rotation_angle_between
from vind.msg import MessageBatch
from vind.tools.errors import EvaluationError

__all__ = ["HeldOutScore", "score_held_out_poses", "split_every"]

FloatArray = NDArray[np.float64]


def split_every(
    batch: MessageBatch, every: int, phase: int = 0
) -> tuple[MessageBatch, MessageBatch]:
    """``(kept, held_out)``: every ``every``-th message from ``phase`` on, and the rest.

    Raises:
        EvaluationError: ``every`` < 2 or ``phase`` outside ``[0, every)``.
    """
    if every < 2 or not 0 <= phase < every:
        raise EvaluationError(
            f"split_every: expected every ≥ 2 and 0 ≤ phase < every, got every={every}, "
            f"phase={phase}"
        )
    idx = np.arange(len(batch))
    keep = (idx % every) == phase

    def take(sel: NDArray[np.bool_]) -> MessageBatch:
        return MessageBatch(
            batch.kind,
            batch.stamps_ns[sel],
            batch.values[sel],
            batch.covariance[sel],
            batch.mask[sel],
            batch.frame_id,
            batch.source_id,
            None if batch.seq is None else batch.seq[sel],
            batch.clock,
        )

    return take(keep), take(~keep)


@dataclass(frozen=True)
class HeldOutScore:
    """Errors of the predicted sensor poses at the held-out samples.

    Attributes:
        count: samples scored (inside the track's time span).
        position_rmse_m, position_median_m: of ‖p_predicted - p_measured‖.
        rotation_rmse_deg, rotation_median_deg: of the angle of R_measuredᵀ R_predicted.
    """

    count: int
    position_rmse_m: float
    position_median_m: float
    rotation_rmse_deg: float
    rotation_median_deg: float


def score_held_out_poses(
    track_stamps_ns: NDArray[np.int64],
    track_position_m: FloatArray,
    track_q_wxyz: FloatArray,
    held_out: MessageBatch,
    translation_m: FloatArray,
    rotation_wxyz: FloatArray,
    time_offset_s: float,
    start_ns: int | None = None,
) -> HeldOutScore:
    """Predict each held-out pose from the track and compare.

    The sensor's pose at its stamp ``t`` (its own clock) is the body's at ``t + time_offset_s``
    (the track's clock, linear in position, slerp in orientation) composed with
    ``T_body_sensor = (rotation_wxyz, translation_m)``.

    Args:
        track_stamps_ns, track_position_m, track_q_wxyz: the filter's body poses in the
            sensor's world frame (N,), (N, 3), (N, 4).
        held_out: a pose3d batch (values x, y, z, qw, qx, qy, qz).
        translation_m, rotation_wxyz: the extrinsic the configuration used.
        time_offset_s: the clock offset the configuration used.
        start_ns: score only held-out samples at or after this stamp (track clock).

    Raises:
        EvaluationError: no held-out sample lies inside the track.
    """
    t = held_out.stamps_ns + np.int64(round(time_offset_s * 1e9))
    ok = (t >= track_stamps_ns[0]) & (t <= track_stamps_ns[-1])
    if start_ns is not None:
        ok &= t >= start_ns
    ok &= np.all(np.isfinite(held_out.values[:, :7]), axis=1)
    if not ok.any():
        raise EvaluationError("score_held_out_poses: no held-out sample inside the track")
    t = t[ok]
    z = held_out.values[ok, :7]
    j = np.clip(np.searchsorted(track_stamps_ns, t, side="right") - 1, 0, len(track_stamps_ns) - 2)
    t0, t1 = track_stamps_ns[j], track_stamps_ns[j + 1]
    u = ((t - t0) / np.maximum(t1 - t0, 1)).astype(np.float64)
    p = track_position_m[j] + u[:, None] * (track_position_m[j + 1] - track_position_m[j])
    q = quat_slerp(track_q_wxyz[j], track_q_wxyz[j + 1], u)
    p_pred = p + matrix_from_quat(q) @ np.asarray(translation_m, dtype=np.float64)
    q_pred = quat_multiply(q, np.asarray(rotation_wxyz, dtype=np.float64))
    e_p = np.linalg.norm(p_pred - z[:, :3], axis=1)
    e_r = np.degrees(rotation_angle_between(z[:, 3:7], q_pred))
    return HeldOutScore(
        int(t.shape[0]),
        float(math.sqrt(float(np.mean(e_p * e_p)))),
        float(np.median(e_p)),
        float(math.sqrt(float(np.mean(e_r * e_r)))),
        float(np.median(e_r)),
    )
