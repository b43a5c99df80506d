"""``vind report OUT_DIR [-r REFERENCE] [--config CONFIG]``: a replay's output as one HTML page
with PNG figures. The work is done by :mod:`vind.apps.report`."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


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
    p.add_argument("-r", "--reference", type=Path, help="reference trajectory (TUM, ASL, ...)")
    p.add_argument("--config", type=Path, help="the replay's configuration (NIS and timing)")
    p.add_argument(
        "--recording", type=Path, help="the recording (default: the source in summary.json)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vind.apps.report import write_report

    page = write_report(
        args.out_dir, reference=args.reference, config=args.config, recording=args.recording
    )
    print(f"vind report: wrote {page}")
    return 0
