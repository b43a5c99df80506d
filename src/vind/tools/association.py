"""Pairing an estimate's samples with the reference at the same time: the nearest reference
sample, or the reference interpolated (linearly for positions, by slerp for orientations) at the
estimate's stamp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

from vind.geometry import (
    FloatArray,
    quat_slerp,
)
from vind.tools.errors import EvaluationError, check_choice
from vind.tools.trajectory import PoseTrajectory, display_name

__all__ = [
    "Association",
    "AssociationMethod",
    "associate",
]

IntArray = NDArray[np.int64]

AssociationMethod = Literal["interpolate", "nearest"]


# --- association ----------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Association:
    """An estimate and the reference paired sample by sample.

    Attributes:
        estimate: the estimate samples that found a reference (their own stamps).
        reference: the reference at those samples (same stamps as ``estimate``), interpolated
            or taken from the nearest reference sample; ``q_wxyz`` is ``None`` if the reference
            has no orientation.
        estimate_index: (M,) indices of the paired samples in the full estimate.
        dt_s: (M,) time from each estimate sample to the nearest reference sample used (s).
        method: ``"interpolate"`` or ``"nearest"``.
        max_dt_s: the tolerance used (s).
        time_offset_s: added to the estimate's stamps before pairing (s).
    """

    estimate: PoseTrajectory
    reference: PoseTrajectory
    estimate_index: IntArray
    dt_s: FloatArray
    method: AssociationMethod
    max_dt_s: float
    time_offset_s: float

    def __len__(self) -> int:
        return len(self.estimate)


def associate(
    estimate: PoseTrajectory,
    reference: PoseTrajectory,
    *,
    method: AssociationMethod = "interpolate",
    max_dt_s: float = 0.05,
    time_offset_s: float = 0.0,
) -> Association:
    """Pairs each estimate sample with the reference at the same time.

    The estimate's stamps are first put on the reference clock: ``t = t_est + time_offset_s``.
    No reference sample further than ``max_dt_s`` from ``t`` is ever used:

    - ``"nearest"``: the reference sample nearest to ``t``, if within ``max_dt_s``;
    - ``"interpolate"``: the reference linearly interpolated (positions) and slerped
      (orientations) between the two samples that bracket ``t``, if both are within
      ``max_dt_s`` of ``t`` (an exact stamp match needs no neighbour). The reference is never
      extrapolated, and gaps longer than ``2 max_dt_s`` are not bridged.

    Args:
        estimate: the estimated trajectory.
        reference: the reference (ground truth).
        method: ``"interpolate"`` or ``"nearest"``.
        max_dt_s: tolerance (s), ≥ 0.
        time_offset_s: estimate-to-reference clock offset (s).

    Returns:
        The pairs, in the estimate's order.

    Raises:
        EvaluationError: an unknown method, a negative tolerance, or no pair at all (the message
            gives both time spans: the usual cause is a different clock base).
    """
    check_choice(method, get_args(AssociationMethod), "association method")
    if not (max_dt_s >= 0.0 and math.isfinite(max_dt_s)):
        raise EvaluationError(f"max_dt_s: expected a finite number ≥ 0 s, got {max_dt_s}")
    est_name = display_name(estimate, "estimate")
    if len(reference) == 0 or len(estimate) == 0:
        raise EvaluationError(
            f"cannot associate {est_name} ({len(estimate)} samples) with "
            f"{display_name(reference, 'the reference')} ({len(reference)} samples)"
        )
    offset_ns = round(time_offset_s * 1e9)
    max_ns = round(max_dt_s * 1e9)
    t = estimate.stamps_ns + np.int64(offset_ns)
    tr = reference.stamps_ns
    n = tr.shape[0]
    j = np.searchsorted(tr, t, side="left")  # tr[j-1] < t <= tr[j]
    hi = np.minimum(j, n - 1)
    lo = np.maximum(j - 1, 0)
    exact = tr[hi] == t
    lo = np.where(exact, hi, lo)
    before = t - tr[lo]  # ≥ 0 where j > 0
    after = tr[hi] - t  # ≥ 0 where j < n
    if method == "nearest":
        use_hi = (j < n) & ((j == 0) | (after <= before))
        pick = np.where(use_hi, hi, lo)
        dt = np.abs(tr[pick] - t)
        ok = dt <= max_ns
        idx = np.flatnonzero(ok)
        pos = reference.position_m[pick[idx]]
        q = None if reference.q_wxyz is None else reference.q_wxyz[pick[idx]]
        dt_s = dt[idx].astype(np.float64) * 1e-9
    else:
        inside = exact | ((j > 0) & (j < n))
        ok = inside & (np.abs(before) <= max_ns) & (np.abs(after) <= max_ns)
        idx = np.flatnonzero(ok)
        lo_i, hi_i = lo[idx], hi[idx]
        span = (tr[hi_i] - tr[lo_i]).astype(np.float64)
        frac = np.divide(
            (t[idx] - tr[lo_i]).astype(np.float64), span, out=np.zeros_like(span), where=span > 0
        )
        p0, p1 = reference.position_m[lo_i], reference.position_m[hi_i]
        pos = p0 + frac[:, None] * (p1 - p0)
        q = None
        if reference.q_wxyz is not None:
            q = quat_slerp(reference.q_wxyz[lo_i], reference.q_wxyz[hi_i], frac).reshape(-1, 4)
        dt_s = np.minimum(before[idx], after[idx]).astype(np.float64) * 1e-9
    if idx.size == 0:
        est_span = f"{estimate.stamps_ns[0] * 1e-9:.3f}..{estimate.stamps_ns[-1] * 1e-9:.3f} s"
        ref_span = f"{tr[0] * 1e-9:.3f}..{tr[-1] * 1e-9:.3f} s"
        t_est = estimate.stamps_ns + round(time_offset_s * 1e9)
        overlap = t_est[0] <= tr[-1] and tr[0] <= t_est[-1]
        spacing_s = float(np.median(np.diff(tr))) * 1e-9 if len(tr) > 1 else math.inf
        if overlap and spacing_s > max_dt_s:
            # the spans meet: not the clocks, but a reference sparser than the tolerance
            need = math.ceil(spacing_s * 100) / 100
            why = (
                f"the reference has a sample every {spacing_s:.3g} s (median): raise the "
                f"tolerance (--max-dt-s) to at least {need:g} s"
            )
        else:
            why = "are the clocks on the same base?"
        raise EvaluationError(
            f"no sample of {est_name} (stamps {est_span}, time offset {time_offset_s:g} s) has "
            f"reference data within {max_dt_s:g} s ({display_name(reference, 'reference')} spans "
            f"{ref_span}, method {method}); {why}"
        )
    est = estimate.subset(idx)
    ref = PoseTrajectory(est.stamps_ns, pos, q, reference.name)
    return Association(est, ref, idx.astype(np.int64), dt_s, method, max_dt_s, time_offset_s)
