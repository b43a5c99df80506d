"""Attitude error measures of the BROAD benchmark (Laidig et al., Data 6(7), 2021).

The error of an estimate ``q_est`` (``q_world_body``) against a reference ``q_ref`` is the
rotation ``q_err = q_est ⊗ q_ref⁻¹``, expressed in the reference's world frame (z up):

- total error: its whole angle, ``2 acos |w|``;
- heading error: the angle of its rotation about the vertical, ``2 atan |z / w|``;
- inclination error: the rest, ``2 acos √(w² + z²)`` — the tilt between the two up directions.

A score is the root mean square over the samples a mask selects (BROAD's ``movement``), with
samples whose reference is missing (NaN) left out. The measures are exactly BROAD's own
(``example_code/broad_utils.py``), so the figures compare with its published tables.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from vind.errors import GeometryError
from vind.geometry import FloatArray

__all__ = ["AttitudeErrors", "attitude_error_angles", "attitude_errors"]


@dataclass(frozen=True, slots=True)
class AttitudeErrors:
    """RMS attitude errors over the scored samples (degrees).

    Attributes:
        total_deg: RMS of the total error angle.
        heading_deg: RMS of the heading error.
        inclination_deg: RMS of the inclination error.
        samples: How many samples were scored.
    """

    total_deg: float
    heading_deg: float
    inclination_deg: float
    samples: int


def _unit(q: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(q, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise GeometryError(f"{name}: expected shape (N, 4) (w, x, y, z), got {arr.shape}")
    with np.errstate(invalid="ignore", divide="ignore"):
        out: FloatArray = arr / np.linalg.norm(arr, axis=1, keepdims=True)
    return out


def attitude_error_angles(
    q_est_wxyz: ArrayLike, q_ref_wxyz: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per-sample total, heading and inclination error angles (rad) of ``q_est ⊗ q_ref⁻¹``.

    Args:
        q_est_wxyz: Estimated ``q_world_body`` (N, 4).
        q_ref_wxyz: Reference ``q_world_body`` (N, 4); rows may be NaN (missing).

    Returns:
        Three arrays of shape (N,), NaN where the reference is missing.
    """
    est = _unit(q_est_wxyz, "q_est_wxyz")
    ref = _unit(q_ref_wxyz, "q_ref_wxyz")
    if est.shape != ref.shape:
        raise GeometryError(f"q_ref_wxyz: expected shape {est.shape} like q_est, got {ref.shape}")
    # q_err = q_est ⊗ q_ref⁻¹, written out: vind.geometry refuses the NaN rows of a missing
    # reference, which here must only drop out of the score
    w1, x1, y1, z1 = est.T
    w2, x2, y2, z2 = ref[:, 0], -ref[:, 1], -ref[:, 2], -ref[:, 3]
    w = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    z = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2
    total = 2.0 * np.arccos(np.clip(np.abs(w), 0.0, 1.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        heading = 2.0 * np.arctan(np.abs(z / w))
    inclination = 2.0 * np.arccos(np.clip(np.sqrt(w * w + z * z), 0.0, 1.0))
    return total, heading, inclination


def attitude_errors(
    q_est_wxyz: ArrayLike, q_ref_wxyz: ArrayLike, mask: ArrayLike | None = None
) -> AttitudeErrors:
    """BROAD's RMS errors over the samples ``mask`` selects (all if ``None``).

    Raises:
        GeometryError: Wrong shapes, or no sample left to score.
    """
    total, heading, inclination = attitude_error_angles(q_est_wxyz, q_ref_wxyz)
    keep = np.isfinite(total)
    if mask is not None:
        m = np.asarray(mask).reshape(-1).astype(bool)
        if m.shape != keep.shape:
            raise GeometryError(f"mask: expected {keep.shape[0]} entries, got {m.shape[0]}")
        keep &= m
    n = int(np.count_nonzero(keep))
    if n == 0:
        raise GeometryError("mask: expected at least one sample with a reference to score, got 0")

    def rms(x: FloatArray) -> float:
        return float(np.degrees(np.sqrt(np.mean(x[keep] ** 2))))

    return AttitudeErrors(rms(total), rms(heading), rms(inclination), n)
