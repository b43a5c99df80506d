"""``vind demo``: the design paper's filtering experiment on the simulated Pioneer."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["register"]


def register(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "demo",
        help="simulate the Pioneer experiment and fuse every sensor combination",
        description="Simulate the design paper's experiment (a Pioneer with an XSens and an "
        "ArduIMU IMU, Hexamite ultrasound positions, OptiTrack with added noise), fuse every "
        "sensor combination of examples/pioneer/ with the EKF, and print each combination's "
        "mean squared position error against the un-noised OptiTrack. No network, no service.",
    )
    p.add_argument("--duration-s", type=float, default=90.0, help="simulated run length (90)")
    p.add_argument("--seed", type=int, default=0, help="simulation seed (0)")
    p.add_argument(
        "--output", "-o", type=Path, default=Path("vind-demo-output"), help="output folder"
    )
    p.add_argument("--no-figure", action="store_true", help="skip the figure")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vind.apps.demo import run_paper_experiment
    from vind.errors import ConfigError

    if not args.duration_s >= 10.0:
        raise ConfigError(f"--duration-s: expected at least 10 s, got {args.duration_s}")
    print(
        f"vind demo: simulating the Pioneer experiment ({args.duration_s:.0f} s, seed "
        f"{args.seed}) and fusing 6 sensor combinations ...",
        flush=True,
    )
    result = run_paper_experiment(
        args.duration_s, args.seed, args.output, figure=not args.no_figure
    )
    print()
    print("Mean squared position error against the ground truth (un-noised OptiTrack):")
    print(result.table())
    print()
    print(f"outputs (trajectories, states, summaries): {args.output.resolve()}/<combination>/")
    if result.figure is not None:
        print(f"figure: {result.figure.resolve()}")
    print(f"done in {result.wall_time_s:.1f} s")
    return 0
