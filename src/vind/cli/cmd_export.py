"""``vind export mat|kitti``: recordings and filter outputs for MATLAB/Octave and KITTI tools."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["register"]


def register(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "export",
        help="export recordings and filter outputs (MATLAB/Octave .mat, KITTI poses)",
        description="Export data for other tools. 'mat': recordings and vind replay outputs "
        "into one MAT v5 file of Vind's layout (docs/interop-matlab.md), which MATLAB and GNU "
        "Octave load and vind replay / calibrate read back. 'kitti': trajectories as KITTI "
        "pose files (12 numbers per line) with a <stem>.times.txt beside each.",
    )
    verbs = p.add_subparsers(dest="format", metavar="FORMAT", required=True)
    m = verbs.add_parser(
        "mat",
        help="recordings and replay outputs into one .mat file",
        description="One struct per sensor stream (sensors.<name>), range set, GNSS topic and "
        "filter (filters.<name>, from a vind replay output folder): stamps, values, "
        "covariances, masks, state names (docs/interop-matlab.md).",
    )
    m.add_argument(
        "inputs", nargs="+", type=Path, metavar="IN", help="a recording or a vind replay output"
    )
    m.add_argument("--output", "-o", type=Path, required=True, metavar="FILE.mat")
    m.set_defaults(func=run_mat)
    k = verbs.add_parser(
        "kitti",
        help="trajectories as KITTI pose files",
        description="Each trajectory (TUM, ASL pose CSV, or every <filter>.tum of a replay "
        "output) as a KITTI pose file: [R | t] row-major per line, T_world_body, and its "
        "stamps in seconds in <stem>.times.txt beside it.",
    )
    k.add_argument("trajectories", nargs="+", type=Path, metavar="TRAJ")
    k.add_argument(
        "--output",
        "-o",
        type=Path,
        required=True,
        metavar="OUT",
        help="the pose file for one trajectory; a folder (<name>.txt each) for several",
    )
    k.set_defaults(func=run_kitti)


def run_mat(args: argparse.Namespace) -> int:
    from vind.tools.export import export_mat

    path, lines = export_mat(list(args.inputs), args.output)
    for line in lines:
        print(f"  {line}")
    print(f"wrote {path}")
    return 0


def run_kitti(args: argparse.Namespace) -> int:
    from vind.cli.cmd_evaluate import load_estimates
    from vind.errors import InteropError
    from vind.tools.export import write_kitti

    trajs = load_estimates(list(args.trajectories))
    out: Path = args.output
    if len(trajs) > 1 or out.is_dir():
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise InteropError(f"{out}: cannot create the folder: {err.strerror or err}") from err
        targets = [out / f"{t.name.replace('/', '_')}.txt" for _, t in trajs]
    else:
        targets = [out]
    for (_, traj), target in zip(trajs, targets, strict=True):
        poses, times = write_kitti(target, traj)
        print(f"wrote {poses} and {times} ({len(traj)} poses)")
    return 0
