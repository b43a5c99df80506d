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

The trilateration rows: the ranges turned into 2D position fixes before the filter (what the
``trilateration`` producer of a sensor node does with simultaneous ranges), here by
:func:`vind.observers.trilateration.trilaterate` at every range on the latest range to each
beacon within a window of about four beacon periods (these data sets report one range at a
time), raw or corrected by the offline fit (a producer has no filter state to estimate the
scale in), then fused as ``Pose2D`` x, y with their covariance in the same EKF.

Run: ``python benchmarks/results_ranges.py``.
"""

from __future__ import annotations

import math
import re
import sys
import time
from pathlib import Path

import numpy as np

from vind.apps.replay import replay
from vind.config import load_config_text
from vind.interop import Recording, open_recording
from vind.msg import MessageBatch, MessageKind
from vind.observers.trilateration import RangeModel, trilaterate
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


#: (scale, bias_m) of the examples' offline fits (calibrate_ranges.py; Plaza 2 uses Plaza 1's)
OFFLINE_FIT = {"Plaza 1": (1.0693, 0.032), "Plaza 2": (1.0693, 0.032), "Labyrinth": (1.0322, 0.049)}
#: the window gathering one range per beacon for a fix: four beacon periods
WINDOW_S = {"Plaza 1": 2.5, "Plaza 2": 1.2, "Labyrinth": 0.6}


def trilaterated(
    rec: Recording, topic: str, sigma_m: float, window_s: float, fit: tuple[float, float]
) -> MessageBatch:
    """The trilateration producer's fixes: at every range, the latest range to each beacon
    within ``window_s`` (at least 3 beacons), corrected by the fit and solved in 2D; the robot's
    motion during the window is ignored, as a producer that sees only ranges must."""
    rb = rec.ranges[topic]
    ids = sorted(rb.beacons)
    pos = np.array([rb.beacons[i][:2] for i in ids])
    latest = np.full(len(ids), -1)
    stamps: list[int] = []
    values: list[list[float]] = []
    covs: list[np.ndarray] = []
    w_ns = int(window_s * 1e9)
    model = RangeModel(bias_m=fit[1], scale=fit[0])
    for n in range(len(rb.stamps_ns)):
        latest[ids.index(int(rb.beacon_id[n]))] = n
        t = int(rb.stamps_ns[n])
        use = [k for k in range(len(ids)) if latest[k] >= 0 and t - rb.stamps_ns[latest[k]] <= w_ns]
        if len(use) < 3:
            continue
        res = trilaterate(
            pos[use], rb.range_m[latest[use]], sigma_m, range_model=model,
            initial_guess_m=np.array(values[-1][:2]) if values else None,
        )  # fmt: skip
        if not res.ok:
            continue
        stamps.append(t)
        values.append([float(res.position_m[0]), float(res.position_m[1]), math.nan])
        c = np.eye(3)
        c[:2, :2] = res.covariance_m2[:2, :2]
        covs.append(c)
    return MessageBatch(
        MessageKind.POSE2D,
        np.array(stamps, dtype=np.int64),
        np.array(values),
        np.array(covs),
        np.full(len(stamps), 0b011, dtype=np.int64),
        "map",
        "trilateration",
    )


def trilateration_text(text: str, sensor: str, topic: str) -> str:
    """The example with its range sensor replaced by the producer's Pose2D fixes."""
    out, n = re.subn(
        rf"\n    {sensor}:\n      message: Range\n",
        "\n    fix:\n      message: Pose2D\n",
        text,
    )
    if n != 1:
        raise RuntimeError(f"expected the {sensor} topology entry")
    start = out.index(f"\n    {sensor}:\n      rate_hz:")
    end = out.index("\n  filters:\n    ekf:\n      type:")
    params = (
        "\n    fix:\n      rate_hz: 2\n"
        f"      driver: {{kind: replay, options: {{topic: {topic}, part: pose}}}}\n"
        "      use_message_covariance: true\n"
        "      mahalanobis_threshold: 16.0\n"
    )
    return out[:start] + params + out[end:]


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
    # the range noise of the example (Plaza: noise.std; Labyrinth: each range's own variance)
    given = re.search(
        rf"\n    {sensor}:\n      rate_hz:[^\n]*\n(?:      [^\n]*\n)*?"
        r"      noise: \{std: \[([0-9.]+)\]\}",
        text,
    )
    sigma = (
        float(given.group(1))
        if given
        else float(np.sqrt(np.nanmedian(rec.ranges[topic].variance_m2)))
    )
    fits = (("trilateration, raw", (1.0, 0.0)), ("trilateration, offline fit", OFFLINE_FIT[label]))
    for kind, fit in fits:
        sub = Recording(rec.source)
        sub.streams.update(rec.streams)
        sub.streams[f"{topic}#pose"] = trilaterated(rec, topic, sigma, WINDOW_S[label], fit)
        cfg = load_config_text(trilateration_text(text, sensor, topic), config, base_dir=EXAMPLES)
        t0 = time.perf_counter()
        track = replay(cfg, sub).tracks["ekf"]
        elapsed = time.perf_counter() - t0
        est = PoseTrajectory(track.stamps_ns, track.position_m, name=kind)
        ev = evaluate(est, ref, align="none", max_dt_s=0.2)
        n_fix = float(len(sub.streams[f"{topic}#pose"]))
        fixes = {"fixes": n_fix}
        rows.append((kind, ev.ate.translation.rmse, ev.ate.translation.max, elapsed, fixes))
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
            if "scale" in extra:
                cal = f"{extra['scale']:.4f}, {extra['bias_m']:+.3f} m"
            elif "fixes" in extra:
                cal = f"{extra['fixes']:.0f} fixes"
            else:
                cal = ""
            name = {"offline": "offline fit", "online": "**online**"}.get(kind, kind)
            value = f"**{rmse:.3f}**" if kind == "online" else f"{rmse:.3f}"
            print(f"| {label} | {name} | {value} | {mx:.2f} | {cal} | {elapsed:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
