"""``vind doctor [CONFIG] --recording FILE``: the usual mistakes in a recording, each with its
fix. The work is done by :mod:`vind.apps.doctor`."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def register(sub: Any) -> None:
    p = sub.add_parser(
        "doctor",
        help="check a recording for the usual mistakes, each with its fix",
        description="Check a recording (any format vind replay reads) for: clocks out of sync "
        "(stamps in the future or far behind), stamps repeated or going backwards, variances "
        "of 0 or 1e6, messages lost; with the configuration also an accelerometer without "
        "gravity, gravity on the wrong axis for the configured mounting, a gyro bias too large "
        "and sensors whose rate differs from rate_hz. Exit code 1 when something is found.",
    )
    p.add_argument("config", type=Path, nargs="?", help="the configuration that replays it")
    p.add_argument("--recording", "-r", type=Path, required=True, help="the recording")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vind.apps.doctor import check_recording, format_findings
    from vind.interop import open_recording

    config = None
    if args.config is not None:
        from vind.config import load_config

        config = load_config(args.config)
    findings = check_recording(open_recording(args.recording), config)
    print(format_findings(findings))
    return 1 if findings else 0
