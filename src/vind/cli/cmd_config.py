"""``vind config``: check configuration files and show the options or a resolved file.

* ``vind config check FILE...`` prints ``FILE: ok (N sensors, M filters)`` per valid file, and
  every problem of every file (``vind: error: file:line:col: key.path: ...``, exit code 1):
  the schema's and cross-checks' problems, then whether it can run here (driver kinds, their
  options, and, without ``--offline``, their devices, files and programs).
* ``vind config show`` lists every option with type, default and doc (``--format yaml``: a
  commented full example; ``--format markdown``: a table).
* ``vind config show FILE`` prints the resolved configuration (bases merged, defaults filled).
* ``vind config explain FILE`` shows the topology (text, or Graphviz with ``--dot``), what each
  sensor observes, what each filter cannot observe, and every option's value and origin.
* ``vind config init`` asks a few questions (or takes ``--sensors imu,odom,gnss``) and writes a
  commented starting configuration.
* ``vind config from-robot-localization PARAMS.yaml [-o OUT]`` converts a robot_localization
  parameter file, naming every parameter it could not carry over.

Light at import: :mod:`vind.config` is imported when a command runs.
"""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``config`` subcommand to ``vind``'s subparsers."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "config",
        help="check configuration files, list the options",
        description="Check Vind configuration files and show the options or a resolved file.",
    )
    actions = parser.add_subparsers(dest="config_action", metavar="ACTION")
    check = actions.add_parser(
        "check",
        help="validate files; print every problem with file:line:col",
        description="Validate configuration files (with their bases) and whether they can run "
        "on this machine: driver kinds and options, and (without --offline) their devices and "
        "programs; print every problem.",
    )
    check.add_argument("files", nargs="+", metavar="FILE", help="configuration file(s)")
    check.add_argument(
        "--offline",
        action="store_true",
        help="skip the checks of this machine's devices, files and programs (check a robot's "
        "configuration on another computer); driver kinds and options are still checked",
    )
    check.set_defaults(func=_check)
    show = actions.add_parser(
        "show",
        help="list every option, or print a resolved file",
        description="Without FILE: every option with type, default and doc. With FILE: the "
        "configuration resolved (bases merged, defaults filled in).",
    )
    show.add_argument("file", nargs="?", metavar="FILE", help="configuration file to resolve")
    show.add_argument(
        "--format",
        choices=("text", "yaml", "markdown"),
        default=None,
        help="text (option list; default without FILE), yaml (commented example, or the "
        "resolved FILE; default with FILE), markdown (option table)",
    )
    show.set_defaults(func=_show)
    explain = actions.add_parser(
        "explain",
        help="topology diagram, what each sensor observes, unobservable states, option origins",
        description="Explain a configuration: the topology as a diagram, the states each sensor "
        "observes through its mask and model, warnings for what each filter cannot observe with "
        "its sensors (from the models' Jacobians), and the effective value and origin "
        "(file:line, extends, default) of every option.",
    )
    explain.add_argument("file", metavar="FILE", help="configuration file")
    explain.add_argument(
        "--dot", action="store_true", help="print only the topology as Graphviz dot"
    )
    explain.add_argument(
        "--no-options", action="store_true", help="leave out the option/origin table"
    )
    explain.set_defaults(func=_explain)
    init = actions.add_parser(
        "init",
        help="write a commented starting configuration (questionnaire or --sensors)",
        description="Write a commented starting configuration that `vind config check` "
        "accepts. Without --sensors, asks a few questions on the terminal.",
    )
    init.add_argument(
        "--sensors",
        metavar="LIST",
        help="comma-separated sensors, any of imu, odom, gnss, pose, vo (no questions asked)",
    )
    init.add_argument("--planar", action="store_true", help="a planar ground robot (two_d)")
    init.add_argument("--type", choices=("ekf", "ukf"), default="ekf", help="the filter")
    init.add_argument("--name", default="robot", help="the system's name (default robot)")
    init.add_argument(
        "--datum", metavar="LAT,LON,ALT", help="gnss: the local frame's origin (deg, deg, m)"
    )
    init.add_argument("-o", "--output", metavar="FILE", help="write here (default: stdout)")
    init.add_argument("--force", action="store_true", help="overwrite an existing --output")
    init.set_defaults(func=_init)
    rl = actions.add_parser(
        "from-robot-localization",
        help="convert a robot_localization parameter file (ROS 1 or ROS 2 style)",
        description="Convert the parameters of robot_localization's ekf/ukf nodes into a Vind "
        "configuration; every parameter that could not be carried over is named, in the "
        "output and as a comment in the written file.",
    )
    rl.add_argument("params", metavar="PARAMS.yaml", help="robot_localization parameter file")
    rl.add_argument("-o", "--output", metavar="OUT", help="write here (default: stdout)")
    rl.add_argument("--force", action="store_true", help="overwrite an existing OUT")
    rl.add_argument(
        "--type", choices=("ekf", "ukf"), default=None, help="the filter (default: from the file)"
    )
    rl.add_argument(
        "--mount",
        action="append",
        default=[],
        metavar="INPUT=x,y,z,yaw,pitch,roll",
        help="an input's mounting on base_link (m, degrees; tf's static transform order), "
        "e.g. imu0=0,-0.3,0.52,-90,0,90; repeatable",
    )
    rl.add_argument(
        "--rate",
        action="append",
        default=[],
        metavar="INPUT=HZ",
        help="an input's nominal rate (default: the filter's frequency); repeatable",
    )
    rl.add_argument(
        "--replay",
        metavar="RECORDING",
        help="then run the converted configuration over RECORDING, as `vind replay` does",
    )
    rl.add_argument(
        "--replay-output", metavar="DIR", help="with --replay: the output folder (required)"
    )
    rl.set_defaults(func=_from_robot_localization)

    def _help(_: argparse.Namespace) -> int:
        parser.print_help()
        return 0

    parser.set_defaults(func=_help)


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def _check(args: argparse.Namespace) -> int:
    from vind.config.loader import config_document, try_load_config
    from vind.config.source import config_error, sort_problems
    from vind.fusion.plan import fused_twice
    from vind.node.drivers import check_drivers

    problems: list[str] = []
    for file in args.files:
        if _is_calibration_file(file):
            problems.extend(_check_calibration(file))
            continue
        config, lines = try_load_config(file)
        if config is not None:
            # can it run here: drivers that exist, their options, their devices, the keys
            found = check_drivers(config, offline=args.offline)
            found.extend(fused_twice(config))
            if not args.offline:
                found.extend(_missing_keys(config))
            if found:
                doc = config_document(file)
                at = [doc.problem(path, message) for path, message in found]
                problems.extend(str(p) for p in sort_problems(doc, at))
                continue
            sensors = _plural(len(config.sensor_names), "sensor")
            filters = _plural(len(config.filter_names), "filter")
            print(f"{file}: ok ({sensors}, {filters})", flush=True)
        problems.extend(lines)
    if problems:
        raise config_error(problems)
    return 0


def _is_calibration_file(file: str) -> bool:
    """A calibration configuration (``vind calibrate``'s) names its ``reference`` sensor and
    lists ``sensors`` at the top level, where a system configuration has ``topology``."""
    import re
    from pathlib import Path

    try:
        text = Path(file).read_text(encoding="utf-8", errors="replace")[:1_000_000]
    except OSError:
        return False  # the system loader names the file's problem
    top = set(re.findall(r"^([A-Za-z_][\w-]*)\s*:", text, re.MULTILINE))
    return "topology" not in top and "reference" in top


def _check_calibration(file: str) -> list[str]:
    """``FILE: ok (calibration: ...)``, or the calibration loader's file:line:col lines."""
    from vind.calibration.io.loading import load_setup
    from vind.errors import ConfigError

    try:
        loaded = load_setup(file)
    except ConfigError as err:
        return str(err).splitlines()
    setup = loaded.setup
    n = _plural(len(setup.sensors), "sensor")
    print(f"{file}: ok (calibration: {n}, reference {setup.reference})", flush=True)
    return []


def _missing_keys(config: Any) -> list[tuple[tuple[str, ...], str]]:
    """Secure mode: the key pairs ``vind run`` needs (the directory's and every node's) that the
    keys folder lacks, with the commands that make them."""
    from pathlib import Path

    sec = config.security
    if not sec.enabled:
        return []
    keys = Path(sec.keys_dir)
    where: tuple[str, ...] = ("security", "keys_dir")
    if not keys.is_dir():
        return [
            (
                where,
                f"expected a keys folder (make one: vind keys generate directory --dir {keys}, "
                f"then one pair per node), got {str(keys)!r}, which does not exist",
            )
        ]
    from vind.node.policy import missing_key_pairs

    missing, cmds = missing_key_pairs(keys, ["directory", *sorted(config.nodes())])
    if not missing:
        return []
    return [(where, f"expected a key pair for {', '.join(missing)} in {keys} (create: {cmds})")]


def _show(args: argparse.Namespace) -> int:
    from vind.config.loader import resolve_config
    from vind.config.options import dump_yaml, example_yaml, flat_lines, format_options
    from vind.config.source import config_error

    fmt = args.format
    if args.file is None:
        if fmt == "yaml":
            print(example_yaml(), end="")
        else:
            print(format_options(markdown=fmt == "markdown"), end="")
        return 0
    if fmt == "markdown":
        raise config_error(["--format markdown applies to the option list (without FILE)"])
    config, files = resolve_config(args.file)
    data = config.model_dump(mode="json", exclude={"extends"})
    if fmt == "text":
        print("\n".join(flat_lines(data)))
        return 0
    merged = f", merged over {', '.join(files[1:])}" if len(files) > 1 else ""
    print(f"# {args.file} resolved: defaults filled in{merged}")
    print(dump_yaml(data), end="")
    return 0


def _explain(args: argparse.Namespace) -> int:
    from vind.apps.explain import explain_config, explain_dot, format_explanation

    exp = explain_config(args.file)
    if args.dot:
        print(explain_dot(exp), end="")
    else:
        print(format_explanation(exp, options=not args.no_options), end="")
    return 0


def _write(text: str, output: str | None, force: bool) -> None:
    """Print ``text``, or write it to ``output`` (refusing to overwrite without ``force``)."""
    from pathlib import Path

    from vind.errors import VindError

    if output is None:
        print(text, end="")
        return
    path = Path(output)
    if path.exists() and not force:
        raise VindError(f"{output} exists; give --force to overwrite it")
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as err:
        raise VindError(f"cannot write {output}: {err}") from err


def _init(args: argparse.Namespace) -> int:
    import math
    import sys

    from vind.config.init import (
        InitAnswers,
        name_problem,
        parse_sensor_list,
        questionnaire,
        starter_config,
    )
    from vind.errors import VindError

    # the options go into the generated text: checked here, so that a problem names the
    # option and not a line of a file the user never saw
    why = name_problem(args.name)
    if why is not None:
        raise VindError(f"--name: {why}")
    datum: tuple[float, float, float] | None = None
    if args.datum is not None:
        parts = args.datum.replace(",", " ").split()
        try:
            lat, lon, alt = (float(p) for p in parts)
        except ValueError:
            raise VindError(f"--datum: expected LAT,LON,ALT, got {args.datum!r}") from None
        if not (abs(lat) <= 90 and abs(lon) <= 180 and math.isfinite(alt)):
            raise VindError(
                f"--datum: expected a latitude in [-90, 90] deg, a longitude in [-180, 180] deg "
                f"and a finite altitude, got {args.datum!r}"
            )
        datum = (lat, lon, alt)
    base = InitAnswers(
        sensors=("imu", "odom"),
        planar=args.planar,
        name=args.name,
        filter_type=args.type,
        datum=datum,
    )
    if args.sensors is not None:
        try:
            answers = InitAnswers(
                sensors=parse_sensor_list(args.sensors),
                planar=args.planar,
                name=args.name,
                filter_type=args.type,
                datum=datum,
            )
        except ValueError as err:
            raise VindError(f"--sensors: {err}") from None
    else:

        def ask(prompt: str) -> str:
            # prompts on stderr: stdout may be the configuration itself
            print(prompt, end="", file=sys.stderr, flush=True)
            line = sys.stdin.readline()
            if not line:
                raise EOFError
            return line.rstrip("\n")

        def tell(text: str) -> None:
            print(text, file=sys.stderr, flush=True)

        try:
            answers = questionnaire(ask, tell, base)
        except EOFError:
            print(file=sys.stderr)  # end the unanswered prompt's line
            raise VindError(
                "config init: the input ended before every question was answered "
                "(give --sensors to write a configuration without questions)"
            ) from None
    try:
        text = starter_config(answers)
    except ValueError as err:
        raise VindError(f"config init: {err}") from None
    _write(text, args.output, args.force)
    if args.output is not None:
        print(
            f"wrote {args.output}: check it with `vind config check {args.output}`", file=sys.stderr
        )
    if "gnss" in answers.sensors and answers.datum is None:
        print(
            "note: gnss datum set to 0, 0, 0: replace it with a point near your site "
            "(or pass --datum LAT,LON,ALT)",
            file=sys.stderr,
        )
    return 0


def _from_robot_localization(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from vind.config.robot_localization import (
        convert_robot_localization,
        parse_mount,
        parse_rate,
    )
    from vind.errors import VindError

    mounts = {}
    for text in args.mount:
        try:
            name, mount = parse_mount(text)
        except ValueError as err:
            raise VindError(f"--mount: {err}") from None
        mounts[name] = mount
    rates: dict[str, float] = {}
    for text in args.rate:
        try:
            name, hz = parse_rate(text)
        except ValueError as err:
            raise VindError(f"--rate: {err}") from None
        rates[name] = hz
    try:
        source = Path(args.params).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise VindError(f"cannot read {args.params}: {err}") from None
    if args.replay is not None and args.replay_output is None:
        raise VindError("--replay needs --replay-output DIR (where vind replay writes)")
    if args.replay_output is not None and args.replay is None:
        raise VindError("--replay-output goes with --replay RECORDING (nothing to replay)")
    system = Path(args.output).stem if args.output else None
    conv = convert_robot_localization(
        source,
        args.params,
        filter_type=args.type,
        mounts=mounts,
        rates=rates,
        system_name=system,
    )
    _write(conv.text, args.output, args.force)
    log = sys.stderr
    filters = ", ".join(f"{v} -> {k}" for k, v in conv.filters.items())
    print(f"converted {args.params}: {filters}", file=log)
    print(f"  carried over: {len(conv.carried)} parameters", file=log)
    if conv.dropped:
        print(f"  not carried over ({len(conv.dropped)}):", file=log)
        for param, reason in conv.dropped:
            print(f"    {param}: {reason}", file=log)
    if conv.assumptions:
        print(f"  assumed ({len(conv.assumptions)}):", file=log)
        for a in conv.assumptions:
            print(f"    {a}", file=log)
    if args.output is not None:
        print(f"wrote {args.output}", file=log)
    if args.replay is not None:
        from vind.apps.replay import replay, write_outputs
        from vind.config import load_config_text
        from vind.interop import open_recording

        config = load_config_text(conv.text, args.output or f"<converted {args.params}>")
        result = replay(config, open_recording(args.replay))
        out = Path(args.replay_output)
        files = write_outputs(result, out)
        print((out / "summary.txt").read_text(encoding="utf-8"), end="", file=log)
        print(f"wrote {len(files)} files to {out}", file=log)
    return 0
