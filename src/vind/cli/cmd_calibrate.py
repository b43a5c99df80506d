"""``vind calibrate CONFIG RECORDING --output RESULT.yaml``: extrinsics, clock offsets and biases
of the configured sensors from one recording (docs/calibration.md, "Using vind calibrate")."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rich.console import Console
    from rich.live import Live

    from vind.calibration import StepInfo

from vind.cli._help import RECORDING_FORMATS, RegistryHelpFormatter

__all__ = ["register"]


def register(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "calibrate",
        help="estimate sensor extrinsics, clock offsets and biases from a recording",
        description="Calibrate the sensors of a calibration configuration (YAML: sensors bound "
        "to recording streams, the reference, what to estimate, initial guesses, noise, options) "
        "from one recording (formats below). Writes RESULT.yaml, a fragment a "
        "filter configuration extends or merges (parameters.sensors.<name>.extrinsic and "
        "time_offset_s, with standard deviations, biases and residuals as comments), and "
        f"RESULT.json with everything. Recording formats: {RECORDING_FORMATS}.",
        formatter_class=RegistryHelpFormatter,
    )
    p.add_argument("config", type=Path, help="calibration configuration (YAML)")
    p.add_argument("recording", type=Path, help="the recording (a format listed above)")
    p.add_argument(
        "--output",
        "-o",
        type=Path,
        required=True,
        help="result fragment (YAML; the .json beside it; -o X.json writes X.yaml and X.json). "
        "New: an existing file is refused unless --force, the configuration always",
    )
    p.add_argument(
        "--report",
        type=Path,
        metavar="DIR",
        help="also write report.txt, cross_validation.png and raw_vs_calibrated.png in this "
        "folder (created; existing report files are refused unless --force)",
    )
    p.add_argument(
        "--force", action="store_true", help="overwrite the output files if they exist already"
    )
    p.add_argument("--quiet", "-q", action="store_true", help="print only errors and warnings")
    p.set_defaults(func=run)


class _Progress:
    """Rich display of the Levenberg–Marquardt iterations: a live line for the current stage
    (iteration, cost, step, λ) and one summary line per finished stage."""

    def __init__(self, console: Console) -> None:
        self.console = console
        self.live: Live | None = None
        self.stage = ""
        self.last: StepInfo | None = None
        self.started = time.perf_counter()

    def __enter__(self) -> _Progress:
        from rich.live import Live

        self.live = Live(
            "", console=self.console, transient=True, refresh_per_second=8, auto_refresh=True
        )
        self.live.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self._finish()
        if self.live is not None:
            self.live.__exit__(None, None, None)

    def _finish(self) -> None:
        s = self.last
        if s is None:
            return
        self.console.print(
            f"  {s.stage:<18s} {s.iteration:3d} iterations  cost {s.cost:.6g}  "
            f"({time.perf_counter() - self.started:.1f} s)",
            highlight=False,
        )
        self.last = None

    def __call__(self, s: StepInfo) -> None:
        from rich.text import Text

        if s.stage != self.stage:
            self._finish()
            self.stage = s.stage
        self.last = s
        if self.live is not None:
            mark = "" if s.accepted else "  (step rejected)"
            self.live.update(
                Text(
                    f"  {s.stage:<18s} iteration {s.iteration:3d}  cost {s.cost:12.6g}  "
                    f"step {s.step_norm:9.3g}  λ {s.damping:9.3g}{mark}",
                    style="cyan",
                )
            )


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse, before the minutes of computation, every output that could not be written or
    that would destroy something: the result would otherwise be lost after the work (a folder
    as ``-o``, a file as ``--report``), or written over the configuration or another result."""
    from vind.calibration.io import report_paths, result_paths
    from vind.errors import InteropError
    from vind.interop.outputs import check_output_file

    inputs = [args.config, args.recording]
    files = list(result_paths(args.output))
    if args.report is not None:
        if args.report.exists() and not args.report.is_dir():
            raise InteropError(f"{args.report}: is a file; --report names a folder")
        files += report_paths(args.report)
    for path in files:
        check_output_file(path, inputs=inputs, overwrite_option="--force", force=args.force)


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from vind.calibration import calibrate
    from vind.calibration.io import (
        RunInfo,
        apply_offset_shifts,
        bind_setup,
        load_setup,
        write_report,
        write_result,
    )
    from vind.interop import open_recording

    t0 = time.perf_counter()
    out = Console(file=sys.stdout, highlight=False, soft_wrap=True)
    err = Console(file=sys.stderr, highlight=False, soft_wrap=True)
    _check_outputs(args)
    loaded = load_setup(args.config)
    recording = open_recording(args.recording)
    bound = bind_setup(loaded, recording, args.recording)
    if not args.quiet:
        lo, hi = bound.window_ns
        out.print(
            f"calibrating {', '.join(loaded.setup.sensors)} against {loaded.setup.reference} "
            f"on {1e-9 * (hi - lo):.1f} s of {args.recording}"
        )
    if args.quiet:
        result = calibrate(bound.series, bound.problem)
    else:
        with _Progress(err) as progress:
            result = calibrate(bound.series, bound.problem, progress=progress)
    result = apply_offset_shifts(result, bound.shifts_s)
    info = RunInfo(
        config=str(args.config),
        recording=str(args.recording),
        command=" ".join(["vind", *sys.argv[1:]]) if sys.argv[1:2] == ["calibrate"] else "",
        elapsed_s=time.perf_counter() - t0,
    )
    files = list(write_result(result, bound, args.output, info))
    if args.report is not None:
        files += write_report(result, bound, args.report, info)
    for w in result.warnings:
        err.print(f"vind: warning: {w}", style="yellow")
    if not args.quiet:
        for name in loaded.setup.sensors:
            s = result.sensors[bound.core_of(name)]
            t = ", ".join(
                f"{x:+.4f}±{e:.1g}" for x, e in zip(s.translation, s.translation_std, strict=True)
            )
            q = ", ".join(f"{x:+.5f}" for x in s.rotation_wxyz)
            out.print(
                f"{name}: translation [{t}] m, rotation_wxyz [{q}], time offset "
                f"{s.time_offset_s:+.6f}±{s.time_offset_std_s:.1g} s"
            )
        out.print(
            f"knot spacing {result.knot_spacing_s:g} s; wrote {', '.join(map(str, files))} in "
            f"{time.perf_counter() - t0:.1f} s"
        )
    return 0
