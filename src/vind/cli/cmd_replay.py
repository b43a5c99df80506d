"""``vind replay CONFIG RECORDING --output OUT``: the configuration's filters over a recording."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from vind.cli._help import RECORDING_FORMATS, RegistryHelpFormatter
from vind.cli.cmd_topic import finite_positive

__all__ = ["register"]


def register(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "replay",
        help="run the configuration's filters over a recording, as fast as possible",
        description="Run the configuration's filters over a recording and write, per filter, "
        "the trajectory (TUM), the full state with standard deviations (CSV) and a per-sensor "
        f"summary. Recording formats: {RECORDING_FORMATS}.",
        formatter_class=RegistryHelpFormatter,
    )
    p.add_argument("config", type=Path, help="configuration file")
    p.add_argument("recording", type=Path, help="the recording (bag, folder or file)")
    p.add_argument(
        "--output",
        "-o",
        type=Path,
        required=True,
        help="output folder (an earlier replay's folder is overwritten, and the files of its "
        "filters this run does not write are removed)",
    )
    p.add_argument(
        "--filter", action="append", dest="filters", metavar="NAME", help="only this filter"
    )
    p.add_argument(
        "--rate",
        type=finite_positive,  # inf would schedule every message at once, nan never
        help="publish the recording through the transport at RATE x real time into live filter "
        "nodes (default: feed the filters directly, as fast as possible)",
    )
    p.add_argument("--quiet", "-q", action="store_true", help="print only errors")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vind.apps.replay import remove_stale_outputs, replay, write_outputs
    from vind.config import load_config
    from vind.errors import InteropError
    from vind.interop import open_recording

    t0 = time.perf_counter()
    # before the replay, which can take minutes: a file in the way would fail only when writing
    if args.output.exists() and not args.output.is_dir():
        raise InteropError(f"{args.output}: is a file; --output names a folder")
    config = load_config(args.config)
    recording = open_recording(args.recording)
    if args.rate is not None:
        from vind.apps.paced import replay_paced

        result = replay_paced(config, recording, args.rate, args.filters)
    else:
        result = replay(config, recording, args.filters)
    removed = remove_stale_outputs(args.output, result.tracks)
    files = write_outputs(result, args.output)
    if not args.quiet:
        if removed:
            print(
                f"removed {', '.join(p.name for p in removed)}: filters of an earlier replay "
                "into this folder that this run did not write"
            )
        print((args.output / "summary.txt").read_text(encoding="utf-8"), end="")
        print(f"wrote {len(files)} files to {args.output} in {time.perf_counter() - t0:.2f} s")
    return 0
