"""``vind doctor [CONFIG] [--recording FILE]``: the usual mistakes in a recording, or in a
running system attached through its directory, each with its fix. The work is done by
:mod:`vind.apps.doctor` and :mod:`vind.apps.doctor_live`."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from vind.cli.cmd_topic import add_common_options, positive


def register(sub: Any) -> None:
    p = sub.add_parser(
        "doctor",
        help="check a running system or a recording for the usual mistakes, each with its fix",
        description="Without --recording: attach to the running system through its directory, "
        "watch it for --duration-s and check for: no directory answering (or another process "
        "holding its port), CURVE refusals (unknown keys, names left out of an allow list), "
        "clocks out of sync (stamps in the future or far behind, a filter's future/stale "
        "refusals), messages lost, nodes not healthy or restarting, and on the tapped sensor "
        "messages the recording checks below. With --recording FILE (any format vind replay "
        "reads): clocks out of sync, stamps repeated or going backwards, variances of 0 or 1e6, "
        "messages lost. With the configuration also an accelerometer without gravity, gravity "
        "on the wrong axis for the configured mounting, a gyro bias too large and sensors whose "
        "rate differs from rate_hz. Exit code 1 when something is found, 0 when not.",
    )
    p.add_argument("config", type=Path, nargs="?", help="the system's configuration")
    p.add_argument(
        "--recording", "-r", type=Path, help="check this recording instead of a running system"
    )
    p.add_argument(
        "--duration-s",
        type=float,
        default=3.0,
        help="how long to watch a running system [s] (default: %(default)s)",
    )
    add_common_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vind.apps.doctor import check_recording, format_findings

    config = None
    if args.config is not None:
        from vind.config import load_config

        config = load_config(args.config)
    if args.recording is not None:
        from vind.interop import open_recording

        findings = check_recording(open_recording(args.recording), config)
    else:
        positive("--duration-s", args.duration_s)
        findings = _live(args, config)
    print(format_findings(findings))
    return 1 if findings else 0


def _live(args: argparse.Namespace, config: Any) -> list[Any]:
    from vind.apps.doctor_live import no_directory, watch
    from vind.cli.cmd_topic import open_session
    from vind.errors import DirectoryError
    from vind.transport.inspection import DIRECTORY_ENV, default_directory

    if args.directory is None and not os.environ.get(DIRECTORY_ENV) and config is not None:
        args.directory = config.directory.endpoint  # the system the configuration runs
    try:
        session = open_session(args)
    except DirectoryError:
        return [no_directory(args.directory or default_directory(), secure=_secure(args))]
    try:
        return watch(session, args.duration_s, config)
    finally:
        session.close()


def _secure(args: argparse.Namespace) -> bool:
    from vind.transport.inspection import KEYS_DIR_ENV

    return args.keys_dir is not None or bool(os.environ.get(KEYS_DIR_ENV))
