"""The robot_localization bags: accuracy and run time of the examples' configurations.

``python benchmarks/results_rl.py`` prints the table of ``docs/results.md`` "Ground robot":
for each configuration of ``examples/robot_localization`` on its bag (``../shared/data``),
EKF and UKF, with and without bag 1's GPS:

* the final pose against the one robot_localization's own regression test expects;
* on bag 1, the horizontal RMS distance to the GPS fixes (ENU about the first fix): without
  any alignment when the filter fuses the fixes, and after the best rotation about z plus
  translation (se2) when it does not (its world frame is then the IMU's, not ENU); for the
  configurations that fuse the GPS, also with every other fix fused and the score taken on the
  fixes the filter did not see (the fused fixes are in-sample);
* the in-process replay time (warm kernels; the replay of each file run once beforehand).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from vind.apps.replay import FilterTrack

ROOT = Path(__file__).resolve().parents[1]
DATA = (ROOT / ".." / "shared" / "data" / "robot_localization").resolve()
EXAMPLES = ROOT / "examples" / "robot_localization"
BAG1 = "test1_husky_gps_imu_odom.bag"
BAG2 = "test2_jackal_imu_odom.bag"
#: robot_localization's expected final positions (its test_ekf/ukf_localization_node_bag*.test)
EXPECTED = {BAG1: (-39.7333, -76.9820, -2.4427), BAG2: (1.0110, 3.5774, 0.7376)}
CASES = (
    ("bag1_ekf", BAG1, False),
    ("bag1_ukf", BAG1, False),
    ("bag1_gps_ekf", BAG1, True),
    ("bag1_gps_ukf", BAG1, True),
    ("bag2_ekf", BAG2, False),
    ("bag2_ukf", BAG2, False),
)


def _se2_rms(est: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """Horizontal RMS after the best rotation about z and translation, and that rotation."""
    from vind.tools.alignment import umeyama

    R, t, _s = umeyama(est, ref)  # 2D points: a rotation in the plane plus a translation
    rms = float(np.sqrt(np.mean(np.sum((est @ R.T + t - ref) ** 2, axis=1))))
    return rms, float(np.degrees(np.arctan2(R[1, 0], R[0, 0])))


def _score(track: FilterTrack, fixes_t: np.ndarray) -> np.ndarray:
    t = track.stamps_ns
    p = track.position_m
    out: np.ndarray = np.c_[np.interp(fixes_t, t, p[:, 0]), np.interp(fixes_t, t, p[:, 1])]
    return out


def run() -> list[dict[str, object]]:
    from vind.apps.replay import replay
    from vind.config import load_config
    from vind.interop import open_recording
    from vind.observers import EnuDatum, enu_from_geodetic

    recs = {bag: open_recording(DATA / bag) for bag in (BAG1, BAG2)}
    fixes = recs[BAG1].gnss["/fix"]
    lla = fixes.lat_lon_alt
    enu = enu_from_geodetic(lla[:, 0], lla[:, 1], lla[:, 2], EnuDatum(*lla[0]))[:, :2]
    rows: list[dict[str, object]] = []
    for name, bag, gps in CASES:
        cfg = load_config(EXAMPLES / f"{name}.yaml")
        replay(cfg, recs[bag])  # compile or load the kernels first: time the filtering alone
        t0 = time.perf_counter()
        track = replay(cfg, recs[bag]).tracks["husky" if bag == BAG1 else "jackal"]
        wall = time.perf_counter() - t0
        row: dict[str, object] = {
            "config": name,
            "final_m": [round(float(v), 3) for v in track.position_m[-1]],
            # with the GPS the world frame is ENU, not the odometry frame robot_localization's
            # test expects its final pose in: no comparison
            "final_vs_rl_m": None
            if gps
            else float(np.linalg.norm(track.position_m[-1] - EXPECTED[bag])),
            "replay_s": wall,
        }
        if bag == BAG1:
            xy = _score(track, fixes.stamps_ns)
            if gps:
                row["gps_rms_m"] = float(np.sqrt(np.mean(np.sum((xy - enu) ** 2, axis=1))))
                row["alignment"] = "none"
                keep = np.arange(len(fixes.stamps_ns)) % 2 == 0
                half = dataclasses.replace(
                    fixes,
                    stamps_ns=fixes.stamps_ns[keep],
                    lat_lon_alt=fixes.lat_lon_alt[keep],
                    covariance_enu=fixes.covariance_enu[keep],
                    status=fixes.status[keep],
                )
                held = open_recording(DATA / BAG1)
                held.gnss["/fix"] = half
                tr2 = replay(cfg, held).tracks["husky"]
                xy2 = _score(tr2, fixes.stamps_ns[~keep])
                row["gps_heldout_rms_m"] = float(
                    np.sqrt(np.mean(np.sum((xy2 - enu[~keep]) ** 2, axis=1)))
                )
            else:
                row["gps_rms_m"], row["se2_rotation_deg"] = _se2_rms(xy, enu)
                row["alignment"] = "se2"
        rows.append(row)
    return rows


def _fmt(value: object) -> str:
    return "- (ENU)" if value is None else f"{value:.2f}"


def table(rows: list[dict[str, object]]) -> str:
    out = [
        "| configuration | final position [m] | from robot_localization's [m] | horizontal RMS "
        "to the GPS fixes [m] | held-out fixes [m] | replay [s] |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        rms = r.get("gps_rms_m")
        rms_text = "-" if rms is None else f"{rms:.2f} ({r['alignment']})"
        held = r.get("gps_heldout_rms_m")
        out.append(
            f"| `{r['config']}` | {r['final_m']} | {_fmt(r['final_vs_rl_m'])} | {rms_text} | "
            f"{'-' if held is None else f'{held:.2f}'} | {r['replay_s']:.2f} |"
        )
    return "\n".join(out)


if __name__ == "__main__":
    if not DATA.is_dir():
        raise SystemExit(f"robot_localization's bags not found at {DATA} (../shared/data)")
    print(table(run()))
