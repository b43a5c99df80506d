"""Run every benchmark module (``bench_*.py``) and print their figures.

Each module exposes ``run() -> dict[str, float]``. ``python -m benchmarks [NAME ...]`` runs the
named ones (``filters``, ``mahony``, ...) or all; ``--json FILE`` also writes the figures.
"""

from __future__ import annotations

import argparse
import importlib
import json
import platform
import sys
import time
from pathlib import Path


def main() -> int:
    here = Path(__file__).resolve().parent
    available = sorted(p.stem.removeprefix("bench_") for p in here.glob("bench_*.py"))
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("names", nargs="*", help=f"benchmarks to run (default all: {available})")
    parser.add_argument("--json", type=Path, help="write all figures to this file")
    ns = parser.parse_args()
    names = ns.names or available
    unknown = [n for n in names if n not in available]
    if unknown:
        parser.error(f"unknown benchmark(s) {unknown}; expected some of {available}")
    sys.path.insert(0, str(here.parent))
    results: dict[str, dict[str, float]] = {}
    for name in names:
        module = importlib.import_module(f"benchmarks.bench_{name}")
        print(f"== {name} ==", flush=True)
        t0 = time.perf_counter()
        figures: dict[str, float] = module.run()
        results[name] = figures
        for key, value in figures.items():
            print(f"  {key:48s} {value:14.6g}")
        print(f"  ({time.perf_counter() - t0:.1f} s)", flush=True)
    if ns.json:
        meta = {"python": platform.python_version(), "machine": platform.machine()}
        ns.json.write_text(json.dumps({"meta": meta, "results": results}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
