"""``vind plot TRAJ... [--reference REF]``: figures of trajectories, their errors and covariances.

TRAJ and REF are TUM files, ASL/EuRoC pose CSVs (or their folders), or ``vind replay`` output
folders (every ``<filter>.tum`` in it). matplotlib (the ``plot`` extra) is imported only when
the command runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from vind.cli.cmd_evaluate import add_alignment_arguments, add_reference_arguments
from vind.cli.cmd_topic import finite_between, finite_positive

__all__ = ["register"]

_TRAJ_HELP = "TUM file, ASL/EuRoC pose CSV (or its folder), or a vind replay output folder"


def register(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "plot",
        help="plot trajectories (top view, x/y/z/yaw over time), errors, covariance ellipses",
        description="Plot trajectories in a top view and as x, y, z and yaw over time, with an "
        "optional reference; with a reference the trajectories are aligned onto it first "
        "(--align). Optionally plot the errors over time and 2σ covariance ellipses from the "
        "state CSV that vind replay writes beside each trajectory.",
    )
    p.add_argument("trajectories", nargs="+", type=Path, metavar="TRAJ", help=_TRAJ_HELP)
    p.add_argument(
        "--reference",
        "-r",
        type=Path,
        metavar="REF",
        help=_TRAJ_HELP + ", or a data set's own reference (as vind evaluate reads)",
    )
    add_reference_arguments(p)
    add_alignment_arguments(p, align_default=None)
    p.add_argument(
        "--output",
        "-o",
        type=Path,
        default=Path("trajectories.png"),
        metavar="FILE",
        help="figure file; .png, .pdf or .svg (default trajectories.png)",
    )
    p.add_argument("--title", help="figure title")
    p.add_argument(
        "--errors", type=Path, metavar="FILE", help="also plot the errors over time (needs REF)"
    )
    p.add_argument(
        "--ellipses",
        type=int,
        metavar="K",
        help="also plot covariance ellipses every K samples, one figure per trajectory with a "
        "<name>_state.csv beside it: <output stem>_<name>_cov<suffix>",
    )
    p.add_argument(
        "--n-sigma",
        type=finite_positive,
        default=2.0,
        metavar="N",
        help="ellipse size (default 2σ)",
    )
    p.add_argument(
        "--dpi",
        # beyond 1200 a figure's pixels do not fit in memory (MemoryError), below 10 nothing shows
        type=finite_between(10.0, 1200.0),
        default=150.0,
        help="resolution of raster figures, 10 to 1200 (default 150)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from vind.cli.cmd_evaluate import load_estimates, load_reference
    from vind.tools import (
        Alignment,
        AlignMethod,
        EvaluationError,
        PoseTrajectory,
        StateTable,
        align_trajectory,
        evaluate,
        read_state_csv,
        state_csv_for,
    )
    from vind.tools.plot import (
        plot_covariance_ellipses,
        plot_errors,
        plot_trajectories,
        save_figure,
    )
    from vind.tools.references import projected, sensor_trajectory

    for option, path in (("--output", args.output), ("--errors", args.errors)):
        # before the trajectories are read and aligned, not after
        if path is not None and path.is_dir():
            raise EvaluationError(
                f"{option} {path}: is a directory; expected a figure file (.png, .pdf, .svg)"
            )
    reference, frame = load_reference(args) if args.reference is not None else (None, None)
    align: AlignMethod = args.align or ("se3" if reference is not None else "none")
    if reference is None and align != "none":
        raise EvaluationError(f"--align {align} needs a --reference to align onto")
    if reference is None and args.errors is not None:
        raise EvaluationError("--errors needs a --reference to compare with")
    if args.ellipses is not None and args.ellipses < 1:
        raise EvaluationError(f"--ellipses: expected a number of samples ≥ 1, got {args.ellipses}")
    inputs = load_estimates(list(args.trajectories))
    time_offset_s = args.time_offset_s
    if frame is not None:
        # drawn as the reference sensor would have moved, on the reference's clock
        inputs = [(p, sensor_trajectory(t, frame)) for p, t in inputs]
        time_offset_s -= frame.time_offset_s
    if args.horizontal:
        inputs = [(p, projected(t, horizontal=True)) for p, t in inputs]
    if args.ellipses is not None and all(state_csv_for(p) is None for p, _ in inputs):
        raise EvaluationError(
            "--ellipses: no <name>_state.csv beside any trajectory (vind replay writes one "
            "beside each <name>.tum)"
        )
    tables: list[StateTable | None] = []
    for path, traj in inputs:
        csv = state_csv_for(path) if args.ellipses is not None else None
        table = read_state_csv(csv) if csv is not None else None
        if table is not None and len(table) != len(traj):
            raise EvaluationError(
                f"{csv}: {len(table)} rows for the {len(traj)} poses of {path}; expected "
                "one row per pose"
            )
        tables.append(table)
    options: dict[str, Any] = {
        "with_scale": args.scale,
        "association": args.association,
        "max_dt_s": args.max_dt_s,
        "time_offset_s": time_offset_s,
    }
    shown: list[PoseTrajectory] = []
    alignments = []
    for _, traj in inputs:
        if reference is not None and align != "none":
            moved, al = align_trajectory(traj, reference, align, **options)
        else:
            moved, al = traj, Alignment.identity()
        shown.append(moved)
        alignments.append(al)
    title = args.title
    if title is None and reference is not None and align != "none":
        title = f"aligned onto {reference.name or 'the reference'} ({align})"
    written = [
        save_figure(plot_trajectories(shown, reference, title=title), args.output, dpi=args.dpi)
    ]
    if args.errors is not None and reference is not None:
        evals = [evaluate(t, reference, align=align, **options) for _, t in inputs]
        written.append(save_figure(plot_errors(evals, title=args.title), args.errors, dpi=args.dpi))
    for table, moved, al in zip(tables, shown, alignments, strict=True):
        if table is None:
            continue
        P = table.position_covariance()
        d = P.shape[-1]
        P3 = np.zeros((len(table), 3, 3))
        P3[:, :d, :d] = P
        fig = plot_covariance_ellipses(
            moved,
            al.apply_covariance(P3),
            every=args.ellipses,
            n_sigma=args.n_sigma,
            reference=reference,
            title=args.title,
        )
        safe = moved.name.replace("/", "_")
        out = args.output.with_name(f"{args.output.stem}_{safe}_cov{args.output.suffix}")
        written.append(save_figure(fig, out, dpi=args.dpi))
    for f in written:
        print(f"wrote {f}")
    return 0
