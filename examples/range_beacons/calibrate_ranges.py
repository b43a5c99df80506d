"""Offline calibration of the range model r = scale · d + bias against the ground truth.

For each data set: the ground-truth position at each range's stamp (linear interpolation), its
distance d to the beacon, and a robust least-squares fit of r = scale · d + bias_m (refitted on
the ranges within 3 robust standard deviations of the previous fit, until the inlier set stops
changing). Prints the fit, the residual standard deviation and the inlier fraction, and the
start pose the example configurations use (see :func:`start_pose`).

    python examples/range_beacons/calibrate_ranges.py [../shared/data/range_beacons]
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from vind.interop import RangeBatch, open_recording
from vind.msg import MessageBatch

DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "range_beacons"
SETS = {
    "Plaza1": "plaza_cmu/Plaza1_.mat",
    "Plaza2": "plaza_cmu/Plaza2_.mat",
    "Indoor_UWB": "labyrinth_tuc",
}


def fit_range_model(
    ranges: RangeBatch, truth: MessageBatch, height_m: float = 0.0
) -> tuple[float, float, float, float]:
    """(scale, bias_m, residual std [m], inlier fraction) of r = scale · d + bias_m."""
    t = truth.stamps_ns
    inside = (ranges.stamps_ns >= t[0]) & (ranges.stamps_ns <= t[-1])
    r = ranges.range_m[inside]
    x = np.interp(ranges.stamps_ns[inside], t, truth.values[:, 0])
    y = np.interp(ranges.stamps_ns[inside], t, truth.values[:, 1])
    where = np.array([ranges.beacons[int(b)][:2] for b in ranges.beacon_id[inside]])
    d = np.sqrt((x - where[:, 0]) ** 2 + (y - where[:, 1]) ** 2 + height_m**2)
    A = np.column_stack([d, np.ones_like(d)])
    keep = np.ones(len(r), dtype=bool)
    for _ in range(20):
        coef = np.linalg.lstsq(A[keep], r[keep], rcond=None)[0]
        res = r - A @ coef
        sigma = 1.4826 * float(np.median(np.abs(res[keep])))
        new = np.abs(res) < 3.0 * sigma
        if np.array_equal(new, keep):
            break
        keep = new
    return float(coef[0]), float(coef[1]), float(np.std(res[keep])), float(keep.mean())


def start_pose(truth: MessageBatch) -> tuple[float, float, float]:
    """(x, y, yaw) of the first ground-truth sample. The yaw is the direction of the first
    0.2 m of travel when the ground truth has no heading, and the heading + π when the heading
    points more than 90° away from the travel (Plaza 2's ground-truth heading is the robot's
    backward axis)."""
    x0, y0, heading = (float(v) for v in truth.values[0])
    far = np.hypot(truth.values[:, 0] - x0, truth.values[:, 1] - y0) > 0.2
    k = int(np.flatnonzero(far)[0])
    travel = math.atan2(truth.values[k, 1] - y0, truth.values[k, 0] - x0)
    if math.isnan(heading):
        return x0, y0, travel
    if math.cos(travel - heading) < 0.0:
        heading = math.remainder(heading + math.pi, 2 * math.pi)
    return x0, y0, heading


def main(argv: list[str]) -> int:
    root = Path(argv[1]) if len(argv) > 1 else DATA
    head = f"{'data set':12s} {'scale':>8s} {'bias_m':>8s} {'σ [m]':>7s} {'inliers':>8s}"
    print(head + "   start pose")
    for name, rel in SETS.items():
        rec = open_recording(root / rel)
        truth = rec.streams[f"{name}#truth"]
        scale, bias, sigma, frac = fit_range_model(rec.ranges[name], truth)
        x, y, yaw = start_pose(truth)
        print(
            f"{name:12s} {scale:8.4f} {bias:8.3f} {sigma:7.3f} {frac:8.3f}   "
            f"x {x:.4f}  y {y:.4f}  yaw {yaw:.4f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
