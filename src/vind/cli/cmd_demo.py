"""``vind demo``: the design paper's filtering experiment on the simulated Pioneer, or with
``--calibration`` its calibration experiment."""

from __future__ import annotations

import argparse
import sys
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
    p.add_argument(
        "--duration-s",
        type=float,
        default=None,
        help="simulated run length (90; 30 with --calibration)",
    )
    p.add_argument("--seed", type=int, default=0, help="simulation seed (0)")
    p.add_argument(
        "--output", "-o", type=Path, default=Path("vind-demo-output"), help="output folder"
    )
    p.add_argument("--no-figure", action="store_true", help="skip the figure")
    p.add_argument(
        "--calibration",
        action="store_true",
        help="instead, the paper's calibration experiment (its Figure 4): the Pioneer's "
        "OptiTrack and Hexamite mounted with unknown offsets and delays, calibrated against "
        "the XSens, raw against calibrated, the solve time against the design's 2 minutes",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vind.apps.demo import run_paper_experiment
    from vind.errors import ConfigError

    if args.calibration:
        return _calibration(args)
    if args.duration_s is None:
        args.duration_s = 90.0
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
    print("Position and heading errors against the ground truth (un-noised OptiTrack):")
    print(result.table())
    print()
    print(f"outputs (trajectories, states, summaries): {args.output.resolve()}/<combination>/")
    if result.figure is not None:
        print(f"figure: {result.figure.resolve()}")
    print(f"done in {result.wall_time_s:.1f} s")
    return 0


def _calibration(args: argparse.Namespace) -> int:
    from vind.apps.calibration_demo import DESIGN_SOLVE_TIME_S, run_calibration_demo
    from vind.errors import ConfigError

    duration = 30.0 if args.duration_s is None else args.duration_s
    if not duration >= 10.0:
        raise ConfigError(f"--duration-s: expected at least 10 s, got {duration}")
    print(
        f"vind demo --calibration: simulating the Pioneer ({duration:.0f} s, seed {args.seed}) "
        "and calibrating its OptiTrack and Hexamite against the XSens ...",
        flush=True,
    )
    result = run_calibration_demo(duration, args.seed, args.output, figure=not args.no_figure)
    print()
    print("Errors against the simulator's truth (±σ: the reported standard deviation):")
    print(result.table())
    print()
    ratio = result.solve_time_s / DESIGN_SOLVE_TIME_S
    print(
        f"solve time {result.solve_time_s:.1f} s (the design: {DESIGN_SOLVE_TIME_S:.0f} s; "
        f"×{ratio:.2f})"
    )
    for w in result.warnings:
        print(f"vind: warning: {w}", file=sys.stderr)
    for f in result.files:
        print(f"wrote {f.resolve()}")
    return 0
