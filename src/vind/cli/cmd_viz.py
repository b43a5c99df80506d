"""``vind viz``: a running system in Foxglove (a Foxglove WebSocket server on loopback), a
recording as an MCAP file with the same views, and the Foxglove layout of a configuration. The
work is done by :mod:`vind.apps.viz`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from vind.cli.cmd_topic import add_common_options, open_session, positive


def register(sub: Any) -> None:
    p = sub.add_parser(
        "viz",
        help="see a running system (or a recording) in Foxglove",
        description="Serve a running system to Foxglove over its WebSocket protocol (open "
        "'Foxglove WebSocket' at the printed URL): every Vind topic with its protobuf schema, "
        "and views: /tf, /viz/<filter>/pose and /path, /viz/estimates (1σ ellipsoids), "
        "/viz/sensors (raw positions), /viz/<filter>/nis (NIS per stream with its χ² 95 %% "
        "bound). With --recording, write those views beside a recording's topics into an "
        "MCAP file instead. docs/foxglove-layout.json (or --write-layout) lays them out.",
    )
    p.add_argument(
        "--port",
        type=int,
        default=8765,
        help="WebSocket port; 0: any free one (default: %(default)s)",
    )
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default: %(default)s, loopback only; 0.0.0.0 serves every "
        "interface, without authentication)",
    )
    p.add_argument(
        "--topic",
        action="append",
        metavar="TOPIC",
        help="forward only these Vind topics as they are (repeatable; the views are made from "
        "every topic); default: every topic",
    )
    p.add_argument("--duration-s", type=float, help="stop serving after this long")
    p.add_argument("--recording", type=Path, help="a vind record MCAP file: export, not serve")
    p.add_argument("-o", "--output", type=Path, help="with --recording: the MCAP file to write")
    p.add_argument(
        "--write-layout",
        type=Path,
        metavar="FILE",
        help="write the Foxglove layout for --config's filters and streams and exit",
    )
    p.add_argument("--config", type=Path, help="with --write-layout: the system's configuration")
    add_common_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vind.errors import ConfigError

    if args.write_layout is not None:
        return _write_layout(args)
    if args.recording is not None:
        from vind.apps.viz import export_recording

        if args.output is None:
            raise ConfigError("--recording: also give -o/--output, the MCAP file to write")
        counts = export_recording(args.recording, args.output, topics=args.topic)
        print(
            f"vind viz: wrote {args.output} ({counts['messages']} messages read, "
            f"{counts['rejected']} not decodable)"
        )
        return 0
    if not 0 <= args.port <= 65535:
        raise ConfigError(f"--port: expected 0..65535, got {args.port}")
    positive("--duration-s", args.duration_s)
    from vind.apps.viz import serve

    def ready(url: str) -> None:
        print(
            f"vind viz: serving {url} (Foxglove: Open connection → Foxglove WebSocket)", flush=True
        )
        if args.host not in ("127.0.0.1", "localhost", "::1"):
            print(
                f"vind viz: listening on {args.host}: reachable from other hosts, "
                "without authentication",
                file=sys.stderr,
                flush=True,
            )

    session = open_session(args)
    try:
        return serve(
            session,
            host=args.host,
            port=args.port,
            topics=args.topic,
            duration_s=args.duration_s,
            on_ready=ready,
        )
    finally:
        session.close()


def _write_layout(args: argparse.Namespace) -> int:
    from vind.apps.viz import write_layout
    from vind.config import load_config
    from vind.errors import ConfigError

    if args.config is None:
        raise ConfigError("--write-layout: also give --config, the system's configuration")
    config = load_config(args.config)
    filters = [f.name for f in config.filters()]
    streams = [
        f"{f}/{s.topic}"
        for f in filters
        for sensor in config.sensors_for_filter(f, "measurement")
        for s in sensor.streams
    ]
    write_layout(args.write_layout, filters, streams)
    print(
        f"vind viz: wrote {args.write_layout} ({len(filters)} filters, {len(streams)} NIS series)"
    )
    return 0
