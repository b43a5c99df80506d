"""vind.tools.association: pairing by time, interpolation, offsets, gaps."""

from __future__ import annotations

import numpy as np
import pytest

from vind.geometry import (
    quat_from_euler_zyx,
    wrap_angle,
)
from vind.tools import (
    EvaluationError,
    PoseTrajectory,
    associate,
    evaluate,
)

from ._helpers import S, line


def test_interpolation_handles_a_time_offset_exactly_on_linear_motion() -> None:
    ref = line(201, 100.0, 1.5, t0_ns=10 * S, name="ref")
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
    ref = line(300, 100.0, 1.0, t0_ns=5 * S, name="ref")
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
    ref = line(100, 10.0, 1.0, name="ref")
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
    ref = line(10, 10.0, 1.0, t0_ns=1_000 * S, name="vicon")
    est = line(10, 10.0, 1.0, t0_ns=3 * S, name="ekf")
    with pytest.raises(
        EvaluationError, match=r"no sample of ekf .*vicon spans 1000.000..1000.900 s.* same base"
    ):
        associate(est, ref)
    with pytest.raises(EvaluationError, match="association method: expected one of"):
        associate(est, ref, method="cubic")  # type: ignore[arg-type]
    with pytest.raises(EvaluationError, match="max_dt_s"):
        associate(est, ref, max_dt_s=-1.0)


def test_a_reference_sparser_than_the_tolerance_says_so_not_the_clocks() -> None:
    # a 5 Hz ground truth (as CMU Plaza's) and estimates half-way between its samples: the spans
    # meet, and only the tolerance keeps every pair out
    ref = line(10, 5.0, 1.0, t0_ns=1_000 * S, name="gt")
    est = line(9, 5.0, 1.0, t0_ns=1_000 * S + 100_000_000, name="ekf")
    with pytest.raises(
        EvaluationError,
        match=r"sample every 0\.2 s \(median\): raise the tolerance \(--max-dt-s\) to at least "
        r"0\.2 s",
    ):
        associate(est, ref, max_dt_s=0.05)
    assert len(associate(est, ref, max_dt_s=0.2)) == 9
