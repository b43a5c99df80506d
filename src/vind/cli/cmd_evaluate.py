"""``vind evaluate EST... --reference REF``: ATE, RPE, MSE, heading error (and NEES) per estimate.

EST are TUM files, ASL/EuRoC pose CSVs (or their folders), or ``vind replay`` output folders
(every ``<filter>.tum`` in it; with ``<filter>_state.csv`` beside it the position NEES is
reported too). REF is any of those or a data set's own reference (:mod:`vind.tools.references`:
Plaza ``.mat``, Labyrinth ground truth, a bag's NavSatFix as ENU); ``--extrinsic`` places the
reference sensor on the body. The metrics are defined in ``docs/tools.md``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vind.cli.cmd_topic import finite

if TYPE_CHECKING:
    from vind.tools import Evaluation, NeesResult, PoseTrajectory
    from vind.tools.references import ReferenceFrame

__all__ = [
    "REFERENCE_HELP",
    "add_alignment_arguments",
    "add_reference_arguments",
    "load_estimates",
    "load_reference",
    "reference_frame",
    "register",
]

_TRAJ_HELP = "TUM file, ASL/EuRoC pose CSV (or its folder), or a vind replay output folder"
#: what ``--reference`` takes (``vind report -r`` takes the same, read the same way)
REFERENCE_HELP = (
    "the reference: TUM, ASL/EuRoC pose CSV or folder (state_groundtruth_estimate0, vicon0), "
    "CMU Plaza .mat, Labyrinth folder or *_GT.txt, a ROS bag's NavSatFix (as ENU)"
)


def add_reference_arguments(p: argparse.ArgumentParser) -> None:
    """The reference's options shared by ``vind evaluate`` and ``vind plot``."""
    p.add_argument(
        "--extrinsic",
        metavar="SPEC",
        help="the reference sensor's pose on the body the estimate tracks: FILE[:SENSOR] (a "
        "configuration or a vind calibrate result: parameters.sensors.SENSOR.extrinsic and "
        "time_offset_s) or tx,ty,tz[,qw,qx,qy,qz] (m; p_body = R p_sensor + t); the estimate "
        "is mapped onto the sensor before it is compared",
    )
    p.add_argument(
        "--reference-time-offset-s",
        type=finite,
        metavar="S",
        help="added to the reference's stamps to put them on the estimate's clock, as a "
        "sensor's time_offset_s (default: the --extrinsic file's, else 0)",
    )
    p.add_argument(
        "--horizontal",
        action="store_true",
        help="score positions in the x-y plane only (z set to 0 on both sides; NEES on x, y)",
    )
    p.add_argument(
        "--position-only",
        action="store_true",
        help="ignore the reference's orientation (when its heading is not the body's)",
    )
    p.add_argument("--topic", help="the bag's NavSatFix topic (default: its only one)")
    p.add_argument(
        "--datum",
        metavar="LAT,LON[,ALT]",
        help="ENU origin of a NavSatFix reference (default: the first valid fix)",
    )


def load_reference(args: argparse.Namespace) -> tuple[PoseTrajectory, ReferenceFrame | None]:
    """The reference trajectory and, with ``--extrinsic`` or an offset, its sensor's frame."""
    from vind.tools.references import parse_datum, projected, read_reference

    datum = parse_datum(args.datum) if args.datum is not None else None
    reference = read_reference(args.reference, topic=args.topic, datum=datum)
    reference = projected(reference, horizontal=args.horizontal, orientation=not args.position_only)
    return reference, reference_frame(args.extrinsic, args.reference_time_offset_s)


def reference_frame(spec: str | None, time_offset_s: float | None) -> ReferenceFrame | None:
    """The reference sensor's frame from ``--extrinsic SPEC`` (``FILE[:SENSOR]`` or numbers)
    and ``--reference-time-offset-s`` (which overrides the file's offset); None without
    either."""
    from vind.errors import ConfigError
    from vind.tools.references import ReferenceFrame, read_reference_frame

    frame: ReferenceFrame | None = None
    if spec is not None:
        file, _, sensor = spec.partition(":")
        if Path(file).is_file():
            frame = read_reference_frame(file, sensor or None)
        elif sensor or Path(file).suffix in (".yaml", ".yml", ".json"):
            raise ConfigError(f"--extrinsic {spec}: no such file {file}")
        else:
            frame = ReferenceFrame.parse(spec)
    if time_offset_s is not None:
        frame = frame or ReferenceFrame(source="command line")
        frame = ReferenceFrame(frame.translation_m, frame.q_wxyz, time_offset_s, frame.source)
    return frame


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
        type=finite,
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
    p.add_argument(
        "--reference", "-r", type=Path, required=True, metavar="REF", help=REFERENCE_HELP
    )
    add_reference_arguments(p)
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


def _position_nees(
    tum: Path, traj: PoseTrajectory, ev: Evaluation, horizontal: bool = False
) -> NeesResult | str:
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
    d = min(P.shape[-1], 2) if horizontal else P.shape[-1]
    P = P[:, :d, :d]
    P3 = np.zeros((P.shape[0], 3, 3))
    P3[:, :d, :d] = P
    P3 = ev.alignment.apply_covariance(P3)[:, :d, :d]
    est_p, ref_p = ev.aligned.position_m, ev.reference.position_m
    frame = ev.reference_frame
    if frame is not None and not frame.is_identity and ev.aligned.q_wxyz is not None:
        from vind.tools.references import body_positions

        # the covariance is the body's: compare the body positions behind both sensor poses
        # (the reference's own orientation where it has one), not the lever arm's end
        q_ref = ev.reference.q_wxyz if ev.reference.q_wxyz is not None else ev.aligned.q_wxyz
        est_p = body_positions(ev.aligned, frame, ev.aligned.q_wxyz)
        ref_p = body_positions(ev.reference, frame, q_ref)
    try:
        return nees_test(est_p[:, :d], P3, ref_p[:, :d])
    except EvaluationError as err:
        return str(err)


def _fmt(x: float, digits: int = 4) -> str:
    return "nan" if math.isnan(x) else f"{x:.{digits}g}"


def _report(ev: Evaluation, total: int, nees: NeesResult | str) -> list[str]:
    a, al = ev.association, ev.alignment
    t = ev.ate.translation
    head = f"{ev.name}: {len(a)} of {total} poses paired ({a.method}, max dt {a.max_dt_s:g} s"
    head += f", time offset {a.time_offset_s:g} s)" if a.time_offset_s else ")"
    fr = ev.reference_frame
    if fr is not None:
        tx, ty, tz = fr.translation_m
        head += (
            f"; reference sensor at t ({tx:.4f}, {ty:.4f}, {tz:.4f}) m, q_wxyz "
            f"({', '.join(f'{c:.5f}' for c in fr.q_wxyz)}), clock {fr.time_offset_s:+g} s"
        )
        if fr.source:
            head += f" ({fr.source})"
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
    from vind.tools import evaluate

    reference, frame = load_reference(args)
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
            reference_frame=frame,
            horizontal=args.horizontal,
        )
        nees = _position_nees(path, traj, ev, args.horizontal)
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
        from vind.interop import json_text

        text = json_text.dumps(doc) + "\n"
        try:
            args.json.write_text(text, encoding="utf-8")
        except OSError as err:
            from vind.errors import InteropError

            raise InteropError(f"{args.json}: cannot write: {err.strerror or err}") from err
        print(f"wrote {args.json}")
    return 0
