"""Offline replay of robot_localization's bag 1 (395 s of IMU, odometry; decode, filter, write).

Target (issue "Estimation"): the whole run in one process under 1 s on a 2-core machine, i.e.
over 400x faster than real time. Measured two ways in the same run: in-process stages
(read + decode, filter, write) best of N after a warm-up, and the `vind replay` command end to
end as a fresh process (interpreter start, imports and the numba cache load included). Two
reference figures say what the command's fixed start-up is: a fresh interpreter importing
Vind's replay modules, and any numba program's floor (import numba, first call of a trivial
cached kernel).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BAG = (
    ROOT / ".." / "shared" / "data" / "robot_localization" / "test1_husky_gps_imu_odom.bag"
).resolve()
CONFIG = ROOT / "examples" / "robot_localization" / "bag1_ekf.yaml"


def run(repeats: int = 3) -> dict[str, float]:
    from vind.apps.replay import replay, write_outputs
    from vind.config import load_config
    from vind.interop import open_recording

    if not BAG.exists():
        print(f"bench_replay: {BAG} not found; skipped")
        return {}
    cfg = load_config(CONFIG)
    best = {"read_s": 1e9, "filter_s": 1e9, "write_s": 1e9}
    out = Path(tempfile.mkdtemp(prefix="vind-bench-replay-"))
    duration = 0.0
    for _ in range(repeats + 1):  # the first run warms the caches
        t0 = time.perf_counter()
        rec = open_recording(BAG)
        t1 = time.perf_counter()
        res = replay(cfg, rec)
        t2 = time.perf_counter()
        write_outputs(res, out)
        t3 = time.perf_counter()
        duration = rec.duration_s
        for key, dt in (("read_s", t1 - t0), ("filter_s", t2 - t1), ("write_s", t3 - t2)):
            best[key] = min(best[key], dt)
    in_process = best["read_s"] + best["filter_s"] + best["write_s"]
    messages = sum(int(s["received"]) for s in res.tracks["husky"].stats.values())
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "vind", "replay", str(CONFIG), str(BAG), "-o", str(out), "-q"],
        check=True,
    )
    command = time.perf_counter() - t0
    floor = _numba_floor_s()
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-c", "import vind.config, vind.interop, vind.apps.replay"], check=True
    )
    imports = time.perf_counter() - t0
    return {
        "recording_s": duration,
        "messages_fused_or_applied": float(messages),
        "read_decode_s": best["read_s"],
        "filter_s": best["filter_s"],
        "write_s": best["write_s"],
        "in_process_total_s": in_process,
        "in_process_x_real_time": duration / in_process,
        "filter_us_per_message": best["filter_s"] / messages * 1e6,
        "command_end_to_end_s": command,
        "command_x_real_time": duration / command,
        "command_imports_s": imports,
        "numba_floor_s": floor,
    }


def _numba_floor_s() -> float:
    """What any numba program pays at start: a fresh interpreter importing numba and making the
    first call of a trivial cached ``@njit`` function (its cache already on disk)."""
    with tempfile.TemporaryDirectory(prefix="vind-bench-numba-") as tmp:
        Path(tmp, "trivial_kernel.py").write_text(
            "from numba import njit\n\n\n@njit(cache=True)\ndef f(x):\n    return x + 1\n",
            encoding="utf-8",
        )
        code = "import trivial_kernel; trivial_kernel.f(1)"
        subprocess.run([sys.executable, "-c", code], cwd=tmp, check=True)  # writes the cache
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], cwd=tmp, check=True)
        return time.perf_counter() - t0


if __name__ == "__main__":
    for k, v in run().items():
        print(f"{k:32s} {v:12.4g}")
