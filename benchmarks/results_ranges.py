"""Range beacons (CMU Plaza 1 and 2, TU Chemnitz Labyrinth): wheel odometry + ranges through
the range model, against the ground truth and against dead reckoning, with the range scale and
bias calibrated offline (against the ground truth: in-sample, except Plaza 2, which uses
Plaza 1's fit) and estimated online from scale 1, bias 0 (the headline: no ground truth used).

Each row is the example configuration of ``examples/range_beacons/`` with only the range
sensor changed: dead reckoning (the ranges given no consumer), the offline fit
(``range_model: {scale, bias_m}`` as in the example), online (``estimate_scale`` and
``estimate_bias`` from 1 and 0 m, σ 0.1 and 0.5 m, Huber beyond the gate, as
``plaza1_ekf_selfcal.yaml``). ATE: ``vind.tools.evaluate`` without alignment (the filter runs
in the beacons' frame, the ground truth's), the estimate against the ground truth
interpolated to it. Needs ``../shared/data/range_beacons``.

Run: ``python benchmarks/results_ranges.py``.
"""

from __future__ import annotations

import re
import sys
import time
from pathlib import Path

import numpy as np

from vind.apps.replay import replay
from vind.config import load_config_text
from vind.interop import open_recording
from vind.tools import PoseTrajectory, evaluate

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "range_beacons"
DATA = ROOT.parent / "shared" / "data" / "range_beacons"

CASES = (
    ("Plaza 1", "plaza1_ekf.yaml", "plaza_cmu/Plaza1_.mat", "Plaza1", "radio"),
    ("Plaza 2", "plaza2_ekf.yaml", "plaza_cmu/Plaza2_.mat", "Plaza2", "radio"),
    ("Labyrinth", "labyrinth_ekf.yaml", "labyrinth_tuc", "Indoor_UWB", "uwb"),
)

ONLINE = (
    "range_model: {estimate_scale: true, estimate_bias: true, scale: 1.0, bias_m: 0.0, "
    "scale_sigma: 0.1, bias_sigma_m: 0.5, robust: huber}"
)


def variant(text: str, sensor: str, kind: str) -> str:
    """The example's text with the range sensor changed."""
    if kind == "offline":
        return text
    if kind == "online":
        out, n = re.subn(r"range_model: \{[^}]*\}", ONLINE, text)
        if n != 1:
            raise RuntimeError("expected one range_model line")
        return out
    # dead reckoning: the range sensor feeds no filter
    pattern = rf"(\n    {sensor}:\n      message: Range\n      consumers: )\{{ekf: measurement\}}"
    out, n = re.subn(pattern, r"\1{}", text)
    if n != 1:
        raise RuntimeError(f"expected the {sensor} topology entry")
    return out


def run_case(
    label: str, config: str, data: str, topic: str, sensor: str
) -> list[tuple[str, float, float, float, dict[str, float]]]:
    rec = open_recording(DATA / data)
    truth = rec.stream(f"{topic}#truth")
    ref = PoseTrajectory(
        truth.stamps_ns, np.column_stack([truth.values[:, :2], np.zeros(len(truth))]), name="truth"
    )
    text = (EXAMPLES / config).read_text(encoding="utf-8")
    rows = []
    for kind in ("dead reckoning", "offline", "online"):
        cfg = load_config_text(variant(text, sensor, kind.split()[0]), config, base_dir=EXAMPLES)
        t0 = time.perf_counter()
        track = replay(cfg, rec).tracks["ekf"]
        elapsed = time.perf_counter() - t0
        est = PoseTrajectory(track.stamps_ns, track.position_m, name=kind)
        ev = evaluate(est, ref, align="none", max_dt_s=0.2)
        extra: dict[str, float] = {}
        if kind == "online":
            names = list(track.state_names)
            extra = {
                "scale": float(track.states[-1, names.index(f"{sensor}.range_scale")]),
                "bias_m": float(track.states[-1, names.index(f"{sensor}.range_bias_m")]),
            }
        rows.append((kind, ev.ate.translation.rmse, ev.ate.translation.max, elapsed, extra))
    return rows


def main() -> int:
    if not DATA.is_dir():
        print(f"results_ranges: {DATA} is absent; nothing to measure", file=sys.stderr)
        return 1
    print(
        "| data set | range scale/bias | ATE RMS (m) | ATE max (m) | final scale, bias | "
        "replay (s) |"
    )
    print("| --- | --- | --- | --- | --- | --- |")
    for label, config, data, topic, sensor in CASES:
        for kind, rmse, mx, elapsed, extra in run_case(label, config, data, topic, sensor):
            cal = f"{extra['scale']:.4f}, {extra['bias_m']:+.3f} m" if extra else ""
            name = {"offline": "offline fit", "online": "**online**"}.get(kind, kind)
            value = f"**{rmse:.3f}**" if kind == "online" else f"{rmse:.3f}"
            print(f"| {label} | {name} | {value} | {mx:.2f} | {cal} | {elapsed:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
