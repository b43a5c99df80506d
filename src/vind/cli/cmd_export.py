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
    m.add_argument(
        "--output",
        "-o",
        type=Path,
        required=True,
        metavar="FILE.mat",
        help="the .mat file to write (new: an existing file is refused unless --force; one of "
        "the inputs always)",
    )
    m.add_argument("--force", action="store_true", help="overwrite the output if it exists already")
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
        help="the pose file for one trajectory (and OUT's <stem>.times.txt); for several, or "
        "if OUT is a folder already, a folder of <name>.txt and <name>.times.txt (created, "
        "whatever OUT's name); an existing file is refused unless --force, an input always",
    )
    k.add_argument(
        "--force", action="store_true", help="overwrite the output files if they exist already"
    )
    k.set_defaults(func=run_kitti)


def run_mat(args: argparse.Namespace) -> int:
    from vind.interop.outputs import check_output_file
    from vind.tools.export import export_mat

    # before reading anything: the inputs can be minutes of loading, and an output that is an
    # input (export mat lab -o lab/ekf.tum) would replace the data being exported
    check_output_file(args.output, inputs=args.inputs, overwrite_option="--force", force=args.force)
    path, lines = export_mat(list(args.inputs), args.output)
    for line in lines:
        print(f"  {line}")
    print(f"wrote {path}")
    return 0


def _trajectories(paths: list[Path]) -> list[tuple[Path, Any]]:
    """Each input's trajectories: a filter's output, or else a data set's ground truth in any
    format vind evaluate reads as a reference (KITTI's tools want the truth in their format
    too)."""
    from vind.cli.cmd_evaluate import load_estimates
    from vind.errors import VindError
    from vind.tools.references import read_reference

    out: list[tuple[Path, Any]] = []
    for p in paths:
        try:
            out += load_estimates([p])
        except VindError as as_estimate:
            if not p.exists():
                raise
            try:
                out.append((p, read_reference(p)))
            except VindError as as_reference:
                raise VindError(
                    f"{p}: neither a trajectory ({as_estimate}) nor a reference ({as_reference})"
                ) from as_reference
    return out


def run_kitti(args: argparse.Namespace) -> int:
    from vind.errors import InteropError
    from vind.interop.outputs import check_output_file
    from vind.tools.export import kitti_times_path, write_kitti

    trajs = _trajectories(list(args.trajectories))
    out: Path = args.output
    folder = len(trajs) > 1 or out.is_dir()
    if folder:
        if out.exists() and not out.is_dir():
            raise InteropError(
                f"{out}: is a file; {len(trajs)} trajectories are written as a folder of "
                "<name>.txt: name a folder"
            )
        targets = [out / f"{t.name.replace('/', '_')}.txt" for _, t in trajs]
    else:
        targets = [out]
    # every file checked before the first is written, so that a refusal leaves nothing half done
    for target in targets:
        for path in (target, kitti_times_path(target)):
            check_output_file(
                path, inputs=args.trajectories, overwrite_option="--force", force=args.force
            )
    if folder:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise InteropError(f"{out}: cannot create the folder: {err.strerror or err}") from err
        if len(trajs) > 1:
            # a folder named k3.txt surprises; say that OUT is one on purpose
            print(f"{out}: a folder of {len(trajs)} KITTI pose files, one per trajectory")
    for (_, traj), target in zip(trajs, targets, strict=True):
        poses, times = write_kitti(target, traj)
        print(f"wrote {poses} and {times} ({len(traj)} poses)")
    return 0
