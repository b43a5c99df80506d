"""Regenerate the data-set figures of docs/datasets.md and print their measured figures.

    python docs/figures/make_figures.py [--data ../shared/data] [--out docs/figures]
    vind demo -o vind-demo-output && cp vind-demo-output/trajectories.png docs/figures/demo.png

Each example configuration is replayed over its recording (as ``vind replay`` does), scored
with :func:`vind.tools.evaluate` against the data set's reference, and drawn with
:func:`vind.tools.plot.plot_trajectories` (beacons added to the top view). The demo's figure is
``vind demo``'s own.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vind.config import load_config
from vind.interop import Recording, open_recording
from vind.apps.replay import FilterTrack, replay
from vind.observers import EnuDatum, enu_from_geodetic
from vind.tools import PoseTrajectory, align_trajectory, evaluate
from vind.tools.plot import plot_trajectories, save_figure

ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class RangeCase:
    figure: str
    config: str
    data: str
    name: str
    title: str
    truth_heading: bool  # False: the ground truth's heading is absent or not the robot's


RANGE_CASES = (
    RangeCase("plaza1", "plaza1_ekf", "plaza_cmu/Plaza1_.mat", "Plaza1", "CMU Plaza 1", True),
    RangeCase("plaza2", "plaza2_ekf", "plaza_cmu/Plaza2_.mat", "Plaza2", "CMU Plaza 2", False),
    RangeCase(
        "labyrinth", "labyrinth_ekf", "labyrinth_tuc", "Indoor_UWB", "TU Chemnitz Labyrinth", False
    ),
)


def _trajectory(track: FilterTrack, name: str) -> PoseTrajectory:
    return PoseTrajectory(track.stamps_ns, track.position_m, track.q_wxyz, name)


def _truth(rec: Recording, name: str, heading: bool) -> PoseTrajectory:
    truth = rec.stream(f"{name}#truth")
    xyz = np.column_stack([truth.values[:, :2], np.zeros(len(truth))])
    q = None
    if heading:
        half = truth.values[:, 2] / 2
        q = np.column_stack([np.cos(half), np.zeros((len(truth), 2)), np.sin(half)])
    return PoseTrajectory(truth.stamps_ns, xyz, q, "ground truth")


def range_figure(case: RangeCase, data: Path, out: Path) -> str:
    """Replay, score and draw one range-beacon example; returns its line of figures."""
    rec = open_recording(data / "range_beacons" / case.data)
    config = load_config(ROOT / "examples" / "range_beacons" / f"{case.config}.yaml")
    track = replay(config, rec).tracks["ekf"]
    est = _trajectory(track, "EKF: odometry + ranges")
    ref = _truth(rec, case.name, case.truth_heading)
    ev = evaluate(est, ref, align="none", max_dt_s=0.2)
    ate = ev.ate.translation
    title = (
        f"{case.title} ({rec.duration_s:.0f} s, {ref.path_length_m()[-1]:.0f} m): "
        f"ATE {ate.rmse:.3f} m RMS, {ate.max:.2f} m max (no alignment)"
    )
    fig = plot_trajectories([est], ref, title=title)
    top = fig.axes[0]
    beacons = rec.ranges[case.name].beacons
    bx = [p[0] for p in beacons.values()]
    by = [p[1] for p in beacons.values()]
    top.scatter(bx, by, marker="^", s=60, color="C3", zorder=3, label="beacons")
    for bid, p in beacons.items():
        top.annotate(str(bid), (p[0], p[1]), textcoords="offset points", xytext=(5, 5))
    top.legend(loc="best")
    save_figure(fig, out / f"{case.figure}.png")
    st = track.stats
    radio = next(v for k, v in st.items() if k in {"radio", "uwb"})
    return (
        f"{case.figure}: ATE rmse {ate.rmse:.3f} m, mean {ate.mean:.3f}, median {ate.median:.3f}, "
        f"max {ate.max:.3f}; {len(ev.association)} poses; ranges fused {radio['applied']:.0f}"
        f"/{radio['received']:.0f} (gated {radio['gated']:.0f}), mean NIS {radio['mean_nis']:.2f}; "
        f"replay {track.wall_time_s:.2f} s"
    )


def bag1_figure(data: Path, out: Path) -> str:
    """robot_localization test1 (Husky): the EKF without and with the GPS, against the fixes."""
    bag = data / "robot_localization" / "test1_husky_gps_imu_odom.bag"
    rec = open_recording(bag)
    ex = ROOT / "examples" / "robot_localization"
    plain = replay(load_config(ex / "bag1_ekf.yaml"), rec).tracks["husky"]
    gps_cfg = load_config(ex / "bag1_gps_ekf.yaml")
    with_gps = replay(gps_cfg, rec).tracks["husky"]
    options = gps_cfg.sensor("gps").params.producer_options
    assert options is not None and options.datum is not None
    fixes = rec.gnss["/fix"]
    lla = fixes.lat_lon_alt
    enu = enu_from_geodetic(lla[:, 0], lla[:, 1], lla[:, 2], EnuDatum(*options.datum))
    ref = PoseTrajectory(fixes.stamps_ns, enu, None, "GPS fixes (ENU)")
    est_gps = _trajectory(with_gps, "EKF + GPS (bag1_gps_ekf)")
    est_plain, al = align_trajectory(
        _trajectory(plain, "EKF, no GPS (bag1_ekf), aligned se2"), ref, "se2", max_dt_s=0.5
    )
    ev_gps = evaluate(est_gps, ref, align="none", max_dt_s=0.5)
    ev_plain = evaluate(_trajectory(plain, "plain"), ref, align="se2", max_dt_s=0.5)
    h_gps = _horizontal_rms(ev_gps.aligned, ev_gps.reference)
    h_plain = _horizontal_rms(ev_plain.aligned, ev_plain.reference)
    title = (
        f"robot_localization test1 (Husky, {rec.duration_s:.0f} s): horizontal RMS to the fixes "
        f"{h_gps:.2f} m with GPS, {h_plain:.2f} m without (se2-aligned)"
    )
    save_figure(
        plot_trajectories([est_plain, est_gps], ref, title=title),
        out / "robot_localization_bag1.png",
    )
    final = plain.position_m[-1]
    return (
        f"bag1: with GPS horizontal RMS to the fixes {h_gps:.2f} m (3D ATE "
        f"{ev_gps.ate.translation.rmse:.2f}); without GPS {h_plain:.2f} m after se2 alignment "
        f"(rotation {math.degrees(math.atan2(al.rotation[1, 0], al.rotation[0, 0])):.1f}°); "
        f"bag1_ekf final pose {final.round(3).tolist()} (robot_localization: "
        "[-39.7333, -76.982, -2.4427]); "
        f"replay {plain.wall_time_s:.2f} s + {with_gps.wall_time_s:.2f} s"
    )


def _horizontal_rms(est: PoseTrajectory, ref: PoseTrajectory) -> float:
    d = est.position_m[:, :2] - ref.position_m[:, :2]
    return float(np.sqrt(np.mean(np.sum(d**2, axis=1))))


def bag2_figure(data: Path, out: Path) -> str:
    """robot_localization test2 (Jackal, simulated): the EKF and robot_localization's final
    pose (the bag has no reference; its odometry pose spins and is not fused, only the twist)."""
    bag = data / "robot_localization" / "test2_jackal_imu_odom.bag"
    rec = open_recording(bag)
    track = replay(load_config(ROOT / "examples/robot_localization/bag2_ekf.yaml"), rec)
    est = _trajectory(track.tracks["jackal"], "EKF (bag2_ekf)")
    expected = np.array([1.0110, 3.5774, 0.7376])
    final = est.position_m[-1]
    miss = float(np.linalg.norm(final - expected))
    title = (
        f"robot_localization test2 (Jackal, simulated, {rec.duration_s:.0f} s): final pose "
        f"{miss:.2f} m from robot_localization's test expectation (×)"
    )
    fig = plot_trajectories([est], title=title)
    top = fig.axes[0]
    top.scatter([expected[0]], [expected[1]], marker="x", s=80, color="C3", zorder=4,
                label="robot_localization's final pose")  # fmt: skip
    top.legend(loc="best")
    save_figure(fig, out / "robot_localization_bag2.png")
    return (
        f"bag2: final pose {final.round(3).tolist()}, {miss:.3f} m from robot_localization's "
        f"expected {expected.tolist()}; path {est.path_length_m()[-1]:.1f} m; "
        f"replay {track.tracks['jackal'].wall_time_s:.2f} s"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for case in RANGE_CASES:
        print(range_figure(case, args.data, args.out))
    print(bag1_figure(args.data, args.out))
    print(bag2_figure(args.data, args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
