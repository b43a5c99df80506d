"""``vind report OUT_DIR [-r REFERENCE] [--config CONFIG]``: a replay's output as one HTML page
with PNG figures. The work is done by :mod:`vind.apps.report`."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from vind.cli.cmd_evaluate import REFERENCE_HELP
from vind.cli.cmd_topic import finite


def register(sub: Any) -> None:
    p = sub.add_parser(
        "report",
        help="a replay's output as one HTML page (and PNGs)",
        description="Turn the folder `vind replay ... --output OUT_DIR` wrote into "
        "OUT_DIR/report.html with PNG figures: per filter the trajectory (against a reference), "
        "the error per axis with ±3σ, the covariance ellipses; with --config also the NIS of "
        "every update per stream against χ² bounds and the sensors' timing (rate, jitter, "
        "receive delay, losses), from running the filters over the recording again.",
    )
    p.add_argument("out_dir", type=Path, help="the replay's output folder")
    p.add_argument(
        "-r",
        "--reference",
        type=Path,
        metavar="REF",
        help=f"{REFERENCE_HELP}; read as vind evaluate reads it",
    )
    p.add_argument("--topic", help="the NavSatFix topic of a bag reference (default: its only one)")
    p.add_argument(
        "--datum",
        metavar="LAT,LON[,ALT]",
        help="ENU origin of a NavSatFix reference (default: the first valid fix)",
    )
    p.add_argument(
        "--extrinsic",
        metavar="SPEC",
        help="the reference sensor's pose on the body, as vind evaluate takes it: "
        "FILE[:SENSOR] (a configuration or a vind calibrate result: "
        "parameters.sensors.SENSOR.extrinsic and time_offset_s) or tx,ty,tz[,qw,qx,qy,qz]; "
        "the estimate is mapped onto the sensor and the reference put on its clock before "
        "the errors are taken",
    )
    p.add_argument(
        "--reference-time-offset-s",
        type=finite,
        metavar="S",
        help="added to the reference's stamps to put them on the estimate's clock "
        "(default: the --extrinsic file's, else 0)",
    )
    p.add_argument("--config", type=Path, help="the replay's configuration (NIS and timing)")
    p.add_argument(
        "--recording",
        type=Path,
        help="with --config: the recording (default: the source in summary.json)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vind.apps.report import write_report
    from vind.cli.cmd_evaluate import reference_frame
    from vind.errors import VindError
    from vind.tools.references import parse_datum

    if args.recording is not None and args.config is None:
        # the recording is read only to re-run the filter for its NIS, which needs the config
        raise VindError("--recording goes with --config CONFIG (the replay's configuration)")
    page = write_report(
        args.out_dir,
        reference=args.reference,
        config=args.config,
        recording=args.recording,
        topic=args.topic,
        datum=parse_datum(args.datum) if args.datum is not None else None,
        reference_frame=reference_frame(args.extrinsic, args.reference_time_offset_s),
    )
    print(f"vind report: wrote {page}")
    return 0
