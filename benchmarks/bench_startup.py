"""Cold and warm start of the commands that filter: the numba compile a new user waits for.

Targets (issue "Architecture"): the cold compile of everything a replay or the demo needs
≤ 20 s on the 2-core machine, and the warm fixed start-up of a ``vind`` command that filters
(imports and cache loading) ≤ 0.6 s.

Measured as fresh processes, each with its own ``NUMBA_CACHE_DIR``:

* ``replay_cold_s``: ``vind replay`` of robot_localization's bag 1 with an empty numba cache,
  and ``replay_compile_cpu_s`` its CPU time minus that of the warm run (the compile alone, less
  sensitive to other load on the machine than the wall time);
* ``replay_warm_s``: the same command again (cache on disk);
* ``startup_warm_s``: the fixed part of a warm command: a fresh interpreter importing the replay
  modules and loading every compiled kernel of a replay from the cache (a replay of a
  one-second recording);
* ``demo_cold_s``: ``vind demo`` with an empty numba cache (only with ``--demo``: it takes
  minutes).
"""

from __future__ import annotations

import os
import resource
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

_WARM_PROGRAM = """
import time
t0 = time.perf_counter()
from vind.apps.replay import replay
from vind.config import load_config
from vind.apps.demo import to_recording
from vind.sim.recording import simulate
from vind.sim.scenarios import pioneer_paper_scenario
import sys
cfg = load_config(sys.argv[1])
rec = to_recording(simulate(pioneer_paper_scenario(1.0), seed=1))
replay(cfg, rec)
print(time.perf_counter() - t0)
"""


def _timed(cmd: list[str], cache: str) -> tuple[float, float]:
    """(wall, CPU of the child) of one fresh process with ``NUMBA_CACHE_DIR=cache``."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, cwd=ROOT, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def run(demo: bool = False) -> dict[str, float]:
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="vind-bench-startup-") as tmp:
        if BAG.exists():
            cache = str(Path(tmp, "replay-cache"))
            cmd = [sys.executable, "-m", "vind", "replay", str(CONFIG), str(BAG)]
            cmd += ["-o", str(Path(tmp, "out")), "-q"]
            cold, cold_cpu = _timed(cmd, cache)
            warm, warm_cpu = _timed(cmd, cache)
            out |= {
                "replay_cold_s": cold,
                "replay_compile_cpu_s": cold_cpu - warm_cpu,
                "replay_warm_s": warm,
            }
        else:
            print(f"bench_startup: {BAG} not found; replay figures skipped")
        cache = str(Path(tmp, "demo-cache"))
        demo_config = ROOT / "examples" / "pioneer" / "xsens_hexamite.yaml"
        prog = [sys.executable, "-c", _WARM_PROGRAM, str(demo_config)]
        _timed(prog, cache)  # compiles into the cache
        t0 = time.perf_counter()
        _timed(prog, cache)
        out["startup_warm_s"] = time.perf_counter() - t0
        if demo:
            cache = str(Path(tmp, "demo-cold"))
            wall, _ = _timed(
                [sys.executable, "-m", "vind", "demo", "-o", str(Path(tmp, "d"))], cache
            )
            out["demo_cold_s"] = wall
    return out


if __name__ == "__main__":
    for k, v in run(demo="--demo" in sys.argv).items():
        print(f"{k:32s} {v:12.4g}")
