"""Trajectory evaluation against a reference: association, alignment and error metrics.

Pure numpy (and scipy's χ² quantiles); no I/O. The metrics and their formulas are in
``docs/tools.md``. The usual pipeline is :func:`evaluate`; its steps are public too:

1. :func:`~vind.tools.association.associate` pairs each estimate sample with the reference at
   the same time;
2. :func:`~vind.tools.alignment.fit_alignment` finds the transform ``T_ref_est`` that best maps
   the estimate onto the reference;
3. :mod:`vind.tools.metrics` (ATE, RPE, mean squared error, heading error) compares the aligned
   estimate with the reference; :mod:`vind.tools.consistency` checks a filter's covariance
   against its actual errors (NEES).
"""

from __future__ import annotations

from dataclasses import dataclass

from vind.tools.alignment import Alignment, AlignMethod, fit_alignment
from vind.tools.association import Association, AssociationMethod, associate
from vind.tools.metrics import (
    AteResult,
    HeadingResult,
    RpeResult,
    RpeUnit,
    absolute_trajectory_error,
    heading_error,
    mean_squared_error,
    relative_pose_error,
)
from vind.tools.references import ReferenceFrame, projected, sensor_trajectory
from vind.tools.trajectory import PoseTrajectory

__all__ = ["Evaluation", "evaluate"]

# --- the pipeline ---------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Evaluation:
    """An estimate evaluated against a reference (see :func:`evaluate`).

    Attributes:
        name: the estimate's name.
        association: the paired samples (raw estimate, reference).
        alignment: ``T_ref_est`` fitted on the pairs.
        aligned: the paired estimate samples in the reference frame.
        ate: absolute trajectory error.
        rpe: relative pose error.
        mse_m2: mean squared position error (m²).
        heading: heading error, or ``None`` if a side has no orientation.
        reference_frame: the reference sensor's extrinsic and clock offset the estimate was
            mapped through (``None``: the reference is the body itself).
    """

    name: str
    association: Association
    alignment: Alignment
    aligned: PoseTrajectory
    ate: AteResult
    rpe: RpeResult
    mse_m2: float
    heading: HeadingResult | None
    reference_frame: ReferenceFrame | None = None

    @property
    def reference(self) -> PoseTrajectory:
        """The reference at the paired samples."""
        return self.association.reference

    def as_dict(self) -> dict[str, object]:
        """JSON-friendly summary (statistics only, no per-sample arrays)."""
        a = self.association
        return {
            "name": self.name,
            "association": {
                "method": a.method,
                "max_dt_s": a.max_dt_s,
                "time_offset_s": a.time_offset_s,
                "paired": len(a),
            },
            "alignment": self.alignment.as_dict(),
            "ate_m": self.ate.translation.as_dict(),
            "ate_rotation_rad": None if self.ate.rotation is None else self.ate.rotation.as_dict(),
            "rpe": {
                "delta": self.rpe.delta,
                "unit": self.rpe.unit,
                "translation_m": self.rpe.translation.as_dict(),
                "rotation_rad": None if self.rpe.rotation is None else self.rpe.rotation.as_dict(),
            },
            "mse_m2": self.mse_m2,
            "heading_rad": None if self.heading is None else self.heading.stats.as_dict(),
            "reference_frame": None
            if self.reference_frame is None
            else {
                "translation_m": list(self.reference_frame.translation_m),
                "q_wxyz": list(self.reference_frame.q_wxyz),
                "time_offset_s": self.reference_frame.time_offset_s,
                "source": self.reference_frame.source,
            },
        }


def evaluate(
    estimate: PoseTrajectory,
    reference: PoseTrajectory,
    *,
    align: AlignMethod = "se3",
    with_scale: bool = False,
    association: AssociationMethod = "interpolate",
    max_dt_s: float = 0.05,
    time_offset_s: float = 0.0,
    rpe_delta: float = 1.0,
    rpe_unit: RpeUnit = "m",
    n_align: int | None = None,
    reference_frame: ReferenceFrame | None = None,
    horizontal: bool = False,
) -> Evaluation:
    """Pairs, aligns and compares an estimate with a reference.

    Args:
        estimate: the estimated trajectory.
        reference: the reference (ground truth).
        align: alignment method (see :func:`fit_alignment`).
        with_scale: fit a scale in the alignment too.
        association: ``"interpolate"`` or ``"nearest"`` (see :func:`associate`).
        max_dt_s: association tolerance (s).
        time_offset_s: added to the estimate's stamps (s).
        rpe_delta: RPE pair separation, in ``rpe_unit``.
        rpe_unit: ``"m"`` or ``"s"``.
        n_align: fit the alignment on the first ``n_align`` pairs only.
        reference_frame: where the reference sensor sits on the body and its clock offset:
            the estimate is mapped onto the sensor (:func:`sensor_trajectory`) and the
            reference's offset is taken off the estimate's stamps (``time_offset_s`` − the
            frame's offset) before anything else.
        horizontal: score in the x-y plane: the estimate's z is set to 0 after it is mapped
            onto the sensor (the lever arm has a vertical part); flatten the reference with
            :func:`vind.tools.references.projected`.

    Raises:
        EvaluationError: see :func:`associate`, :func:`fit_alignment`.
    """
    name = estimate.name
    if reference_frame is not None:
        estimate = sensor_trajectory(estimate, reference_frame)
        # the frame's offset puts reference stamps on the estimate's clock; the association
        # shifts the estimate onto the reference's clock, hence the minus
        time_offset_s -= reference_frame.time_offset_s
    if horizontal:
        estimate = projected(estimate, horizontal=True)
    pairs = associate(
        estimate, reference, method=association, max_dt_s=max_dt_s, time_offset_s=time_offset_s
    )
    al = fit_alignment(
        pairs.estimate, pairs.reference, align, with_scale=with_scale, n_samples=n_align
    )
    aligned = al.apply(pairs.estimate)
    ref = pairs.reference
    heading = None
    if aligned.has_orientation and ref.has_orientation:
        heading = heading_error(aligned, ref)
    return Evaluation(
        name,
        pairs,
        al,
        aligned,
        absolute_trajectory_error(aligned, ref),
        relative_pose_error(aligned, ref, rpe_delta, rpe_unit),
        mean_squared_error(aligned, ref),
        heading,
        reference_frame,
    )
