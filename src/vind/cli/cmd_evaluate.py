"""``vind evaluate EST... --reference REF``: ATE, RPE, MSE, heading error (and NEES) per estimate.

EST and REF are TUM files, ASL/EuRoC pose CSVs (or their folders), or ``vind replay`` output
folders (every ``<filter>.tum`` in it; with ``<filter>_state.csv`` beside it the position NEES is
reported too). The metrics are defined in ``docs/tools.md``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vind.tools import Evaluation, NeesResult, PoseTrajectory

__all__ = ["add_alignment_arguments", "load_estimates", "register"]

_TRAJ_HELP = "TUM file, ASL/EuRoC pose CSV (or its folder), or a vind replay output folder"


def add_alignment_arguments(p: argparse.ArgumentParser, *, align_default: str | None) -> None:
    """The association and alignment options shared by ``vind evaluate`` and ``vind plot``."""
    p.add_argument(
        "--align",
        choices=("se3", "se2", "origin", "none"),
        default=align_default,
        help="alignment of each estimate onto the reference: se3 (Umeyama), se2 (yaw and "
        "translation only), origin (first pose), none"
        + (f" (default {align_default})" if align_default else " (default se3 with a reference)"),
    )
    p.add_argument("--scale", action="store_true", help="fit a scale too (se3/se2)")
    p.add_argument(
        "--association",
        choices=("interpolate", "nearest"),
        default="interpolate",
        help="reference at the estimate's stamps: interpolated (slerp for orientation) or the "
        "nearest sample (default interpolate)",
    )
    p.add_argument(
        "--max-dt-s",
        type=float,
        default=0.05,
        metavar="S",
        help="no reference sample further than this from an estimate stamp is used (default 0.05)",
    )
    p.add_argument(
        "--time-offset-s",
        type=float,
        default=0.0,
        metavar="S",
        help="added to the estimates' stamps to put them on the reference clock (default 0)",
    )


def load_estimates(paths: list[Path]) -> list[tuple[Path, PoseTrajectory]]:
    """Every trajectory the paths stand for, with its file; names made unique (``dir/stem``)."""
    from vind.tools import read_trajectory, trajectory_files

    files = [f for p in paths for f in trajectory_files(p)]
    trajs = [read_trajectory(f) for f in files]
    names = [t.name for t in trajs]
    out: list[tuple[Path, PoseTrajectory]] = []
    for f, t in zip(files, trajs, strict=True):
        name = t.name
        if names.count(name) > 1:
            name = f"{f.resolve().parent.name}/{name}"
        out.append((f, t.renamed(name)))
    return out


def register(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "evaluate",
        help="compare estimated trajectories with a reference (ATE, RPE, MSE, heading, NEES)",
        description="Pair each estimate with the reference by time, align it, and print its "
        "absolute trajectory error, relative pose error, mean squared error and heading error "
        "(and the position NEES when a vind replay state CSV is beside it).",
    )
    p.add_argument("estimates", nargs="+", type=Path, metavar="EST", help=_TRAJ_HELP)
    p.add_argument("--reference", "-r", type=Path, required=True, metavar="REF", help=_TRAJ_HELP)
    add_alignment_arguments(p, align_default="se3")
    p.add_argument(
        "--rpe-delta", type=float, default=1.0, metavar="D", help="RPE pair separation (default 1)"
    )
    p.add_argument(
        "--rpe-unit",
        choices=("m", "s"),
        default="m",
        help="RPE separation in metres travelled or in seconds (default m)",
    )
    p.add_argument("--json", type=Path, metavar="FILE", help="also write the results as JSON")
    p.set_defaults(func=run)


def _position_nees(tum: Path, traj: PoseTrajectory, ev: Evaluation) -> NeesResult | str:
    """NEES of the paired positions from ``<stem>_state.csv``, or why it is not available."""
    import numpy as np

    from vind.tools import EvaluationError, nees_test, read_state_csv, state_csv_for

    csv = state_csv_for(tum)
    if csv is None:
        return "no state CSV"
    table = read_state_csv(csv)
    if len(table) != len(traj):
        return f"{csv.name} has {len(table)} rows for {len(traj)} poses"
    axes = table.position_axes()
    if not axes:
        return f"{csv.name} has no position standard deviations"
    P = table.position_covariance()[ev.association.estimate_index]
    d = P.shape[-1]
    P3 = np.zeros((P.shape[0], 3, 3))
    P3[:, :d, :d] = P
    P3 = ev.alignment.apply_covariance(P3)[:, :d, :d]
    try:
        return nees_test(ev.aligned.position_m[:, :d], P3, ev.reference.position_m[:, :d])
    except EvaluationError as err:
        return str(err)


def _json_safe(obj: Any) -> Any:
    """NaN and infinities become null (JSON has no such numbers)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_safe(v) for v in obj]
    return obj


def _fmt(x: float, digits: int = 4) -> str:
    return "nan" if math.isnan(x) else f"{x:.{digits}g}"


def _report(ev: Evaluation, total: int, nees: NeesResult | str) -> list[str]:
    a, al = ev.association, ev.alignment
    t = ev.ate.translation
    head = f"{ev.name}: {len(a)} of {total} poses paired ({a.method}, max dt {a.max_dt_s:g} s"
    head += f", time offset {a.time_offset_s:g} s)" if a.time_offset_s else ")"
    if al.method != "none":
        tx, ty, tz = (float(v) for v in al.translation_m)
        head += (
            f"; {al.method} alignment: yaw {math.degrees(al.yaw_rad):.2f} deg, "
            f"t ({tx:.3f}, {ty:.3f}, {tz:.3f}) m"
        )
        if al.scale != 1.0:
            head += f", scale {al.scale:.5g}"
    lines = [
        head,
        f"  ATE      rmse {_fmt(t.rmse)} m, mean {_fmt(t.mean)}, median {_fmt(t.median)}, "
        f"max {_fmt(t.max)} m",
    ]
    if ev.ate.rotation is not None:
        r = ev.ate.rotation
        lines.append(
            f"  ATE rot  rmse {_fmt(math.degrees(r.rmse))} deg, max {_fmt(math.degrees(r.max))} deg"
        )
    rpe = ev.rpe
    rpe_line = (
        f"  RPE {rpe.delta:g} {rpe.unit}  translation rmse {_fmt(rpe.translation.rmse)} m, "
        f"max {_fmt(rpe.translation.max)} m"
    )
    if rpe.rotation is not None:
        rpe_line += f"; rotation rmse {_fmt(math.degrees(rpe.rotation.rmse))} deg"
    lines.append(rpe_line + f" ({rpe.translation.count} pairs)")
    lines.append(f"  MSE      {_fmt(ev.mse_m2)} m²")
    if ev.heading is not None:
        h = ev.heading.stats
        lines.append(
            f"  heading  rmse {_fmt(math.degrees(h.rmse))} deg, max {_fmt(math.degrees(h.max))} deg"
        )
    if not isinstance(nees, str):
        lines.append(
            f"  NEES     position ({nees.dof} dof, diagonal covariance): mean {_fmt(nees.mean)}, "
            f"{100 * nees.fraction_inside:.1f} % inside the {100 * nees.confidence:g} % interval"
        )
    return lines


def run(args: argparse.Namespace) -> int:
    from vind.tools import evaluate, read_trajectory

    reference = read_trajectory(args.reference)
    estimates = load_estimates(list(args.estimates))
    print(
        f"reference: {reference.name} ({args.reference}, {len(reference)} poses, "
        f"{reference.duration_s:.1f} s)"
    )
    results: list[dict[str, Any]] = []
    for path, traj in estimates:
        ev = evaluate(
            traj,
            reference,
            align=args.align,
            with_scale=args.scale,
            association=args.association,
            max_dt_s=args.max_dt_s,
            time_offset_s=args.time_offset_s,
            rpe_delta=args.rpe_delta,
            rpe_unit=args.rpe_unit,
        )
        nees = _position_nees(path, traj, ev)
        print("\n".join(_report(ev, len(traj), nees)))
        entry = ev.as_dict()
        entry["file"] = str(path)
        entry["nees_position"] = None if isinstance(nees, str) else nees.as_dict()
        results.append(entry)
    if args.json is not None:
        doc = {
            "reference": {
                "file": str(args.reference),
                "name": reference.name,
                "poses": len(reference),
            },
            "estimates": results,
        }
        text = json.dumps(_json_safe(doc), indent=2, allow_nan=False) + "\n"
        try:
            args.json.write_text(text, encoding="utf-8")
        except OSError as err:
            from vind.errors import InteropError

            raise InteropError(f"{args.json}: cannot write: {err.strerror or err}") from err
        print(f"wrote {args.json}")
    return 0
