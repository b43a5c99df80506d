"""Every performance figure beside the anchor measured in the same run, as one table.

``python benchmarks/results_speed.py`` runs the benchmark modules (``python -m benchmarks
filters attitude transport replay calibration``, their figures written to a JSON file), then
measures the peak memory of ``vind replay`` on robot_localization's bag 1 and of a bare
interpreter with numpy and numba, and prints the table of ``docs/results.md`` "Speed".
``--from FILE`` reads the figures of an earlier ``python -m benchmarks --json FILE`` run
instead of running the modules again.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BAG1 = ROOT.parent / "shared" / "data" / "robot_localization" / "test1_husky_gps_imu_odom.bag"
MODULES = ("filters", "attitude", "transport", "replay", "calibration")
#: the design's budget for a calibration of one experiment
CALIBRATION_BUDGET_S = 120.0


def _figures(source: Path | None) -> dict[str, dict[str, float]]:
    if source is None:
        with tempfile.TemporaryDirectory(prefix="vind-speed-") as tmp:
            out = Path(tmp) / "bench.json"
            subprocess.run(
                [sys.executable, "-m", "benchmarks", *MODULES, "--json", str(out)],
                cwd=ROOT,
                check=True,
            )
            data = json.loads(out.read_text())
    else:
        data = json.loads(source.read_text())
    results: dict[str, dict[str, float]] = data["results"]
    return results


def _peak_rss_mb(argv: list[str]) -> float:
    """Peak resident memory (MB) of one child process run to its end (its own rusage)."""
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _pid, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)}: exit code {proc.returncode}")
    return usage.ru_maxrss / 1024.0  # kB on Linux


def memory() -> dict[str, float]:
    """Peak RSS of ``vind replay`` bag 1 (EKF, output written) and of the numba floor."""
    out: dict[str, float] = {}
    if BAG1.is_file():
        with tempfile.TemporaryDirectory(prefix="vind-speed-") as tmp:
            out["replay_bag1_peak_rss_mb"] = _peak_rss_mb(
                [sys.executable, "-m", "vind", "replay",
                 "examples/robot_localization/bag1_ekf.yaml", str(BAG1), "-o", tmp],
            )  # fmt: skip
    out["numpy_numba_floor_rss_mb"] = _peak_rss_mb([sys.executable, "-c", "import numpy, numba"])
    return out


def _row(what: str, vind: str, anchor: str, ratio: str) -> str:
    return f"| {what} | {vind} | {anchor} | {ratio} |"


def table(f: dict[str, dict[str, float]], mem: dict[str, float]) -> str:
    fl, at, tr, rp, ca = (f[m] for m in MODULES)
    rows = [
        "| figure | Vind | anchor, same run | ratio |",
        "|---|---:|---:|---:|",
    ]
    cases = (
        ("planar_ekf", "EKF step, planar IMU model + 2D position"),
        ("planar_ukf", "UKF step, same"),
        ("omni_ekf", "EKF step, 15-state omni model + 6-DoF pose"),
        ("omni_ukf", "UKF step, same"),
    )
    for key, what in cases:
        v, p, floor = fl[f"{key}_vind_into_us"], fl[f"{key}_filterpy_us"], fl[f"{key}_floor_us"]
        rows.append(
            _row(
                f"{what} (`step_into`, median)",
                f"{v:.1f} µs",
                f"FilterPy {p:.1f} µs; compiled floor {floor:.1f} µs",
                f"{v / p:.3f}× FilterPy; {v / floor:.2f}× the floor",
            )
        )
    va, vq, mad = at["vind-attitude_us9_mean5"], at["vqf_us9_mean5"], at["ahrs-madgwick_us9_mean5"]
    rows.append(
        _row(
            "attitude filter, 9D, per BROAD sample (batch)",
            f"{va:.2f} µs",
            f"VQF (C++) {vq:.2f} µs; ahrs Madgwick {mad:.1f} µs",
            f"{va / vq:.2f}× VQF; {va / mad:.4f}× ahrs",
        )
    )
    vm, am = at["vind-mahony_us9_mean5"], at["ahrs-mahony_us9_mean5"]
    rows.append(
        _row(
            "Mahony observer, 9D, per sample",
            f"{vm:.2f} µs",
            f"ahrs Mahony {am:.1f} µs",
            f"{vm / am:.4f}×",
        )
    )
    rows.append(
        _row(
            "attitude filter, one live update from Python",
            f"{at['vind-attitude_live_update_us']:.2f} µs",
            "a 1 kHz IMU's period, 1000 µs",
            f"{at['vind-attitude_live_update_us'] / 1000.0:.4f}×",
        )
    )
    for mode in ("plain", "curve"):
        v = tr[f"{mode}_vind_throughput_median_msg_s"]
        r1 = tr[f"{mode}_raw1_throughput_median_msg_s"]
        r2 = tr[f"{mode}_raw_throughput_median_msg_s"]
        rows.append(
            _row(
                f"publish/subscribe flood, tcp loopback, {mode} (median of trials)",
                f"{v / 1e3:.0f} k msg/s",
                f"raw pyzmq + protobuf: one frame {r1 / 1e3:.0f} k, two frames {r2 / 1e3:.0f} k",
                f"{v / r1:.2f}× one frame; {v / r2:.2f}× two frames",
            )
        )
        vp, rp1 = tr[f"{mode}_vind_latency_p50_us"], tr[f"{mode}_raw1_latency_p50_us"]
        rows.append(
            _row(
                f"latency p50 at 1 kHz, {mode}",
                f"{vp:.0f} µs",
                f"raw one frame {rp1:.0f} µs",
                f"+{vp - rp1:.0f} µs",
            )
        )
    rec = rp["recording_s"]
    rows.append(
        _row(
            "replay of bag 1 in process (read, fuse, write)",
            f"{rp['in_process_total_s']:.2f} s",
            f"the recording's {rec:.0f} s",
            f"{rp['in_process_x_real_time']:.0f}× real time",
        )
    )
    rows.append(
        _row(
            "`vind replay` of bag 1 as a fresh process",
            f"{rp['command_end_to_end_s']:.2f} s",
            f"the recording's {rec:.0f} s",
            f"{rp['command_x_real_time']:.0f}× real time",
        )
    )
    rows.append(
        _row(
            "filter work per fused or applied message, bag 1",
            f"{rp['filter_us_per_message']:.1f} µs",
            "-",
            "-",
        )
    )
    cw = ca["calibrate_30s_wall_s"]
    rows.append(
        _row(
            "calibration of 30 s (200 Hz IMU + two 100 Hz pose sensors)",
            f"{cw:.1f} s",
            f"the design's {CALIBRATION_BUDGET_S:.0f} s",
            f"{cw / CALIBRATION_BUDGET_S:.3f}×",
        )
    )
    if "replay_bag1_peak_rss_mb" in mem:
        rows.append(
            _row(
                "peak memory of `vind replay` bag 1",
                f"{mem['replay_bag1_peak_rss_mb']:.0f} MB",
                f"an interpreter with numpy and numba {mem['numpy_numba_floor_rss_mb']:.0f} MB",
                f"{mem['replay_bag1_peak_rss_mb'] / mem['numpy_numba_floor_rss_mb']:.1f}×",
            )
        )
    return "\n".join(rows)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--from", dest="source", type=Path, help="figures of an earlier run")
    ns = parser.parse_args()
    if ns.source is not None and not ns.source.is_file():
        parser.error(f"--from {ns.source}: no such file (python -m benchmarks --json FILE)")
    figures = _figures(ns.source)
    missing = [m for m in MODULES if m not in figures]
    if missing:
        parser.error(
            f"--from {ns.source}: no figures of {', '.join(missing)} "
            f"(python -m benchmarks {' '.join(MODULES)} --json FILE)"
        )
    print(table(figures, memory()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
