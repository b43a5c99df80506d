"""``vind convert IN OUT [--to FORMAT]``: a recording between Vind MCAP, ROS 1 ``.bag`` and ROS 2
bag folders (sqlite3 or mcap storage), with :func:`vind.interop.ros_export.convert`. Light at
import."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from vind.cli.cmd_topic import print_table

__all__ = ["register"]

# the ``--to`` choices, written out here so that ``vind --help`` imports no interop module;
# tests/unit/cli/test_cmd_convert.py checks them against vind.interop.ros_export.FORMATS
TO_CHOICES = ("vind", "ros1", "ros2", "ros2-mcap")


def register(subparsers: Any) -> None:
    p: argparse.ArgumentParser = subparsers.add_parser(
        "convert",
        help="convert a recording: Vind MCAP <-> ROS 1 .bag <-> ROS 2 bag",
        description="Read any recording Vind reads (a Vind .mcap, a ROS 1 .bag, a ROS 2 bag "
        "folder, the data set formats) and write it as a Vind recording, a ROS 1 bag or a ROS "
        "2 bag. The format comes from OUT's name (.mcap: Vind, .bag: ROS 1, anything else: a "
        "ROS 2 bag folder with sqlite3 storage) or --to. IMU streams become sensor_msgs/Imu, "
        "pose + twist of one source nav_msgs/Odometry, single streams "
        "geometry_msgs/*WithCovarianceStamped, GNSS fixes sensor_msgs/NavSatFix, a Vind "
        "recording's estimates nav_msgs/Odometry plus /tf. See docs/interop.md.",
    )
    p.add_argument("input", type=Path, metavar="IN", help="the recording to read")
    p.add_argument("output", type=Path, metavar="OUT", help="the file or folder to write (new)")
    p.add_argument(
        "--to",
        choices=TO_CHOICES,
        help="vind (.mcap), ros1 (.bag), ros2 (folder, sqlite3), ros2-mcap (folder, mcap)",
    )
    p.add_argument("--quiet", "-q", action="store_true", help="print only errors")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys

    from vind.interop.ros_export import FORMATS, convert, format_of

    by_name = format_of(args.output)
    suffix = args.output.suffix
    if (
        args.to is not None
        and suffix in (".mcap", ".bag")
        and args.to != by_name
        and not (args.to == "ros2-mcap" and suffix == ".mcap")
    ):
        # every reader (Vind's, rosbag, Foxglove) takes the file by its extension
        print(
            f"vind: warning: {args.output}: writing {FORMATS[args.to]} (--to {args.to}) under a "
            f"name that says {FORMATS[by_name]}; readers go by the extension",
            file=sys.stderr,
        )
    report = convert(args.input, args.output, to=args.to)
    if args.quiet:
        return 0
    print(f"wrote {report.output}: {FORMATS[report.format]}, {report.messages} messages")
    print_table(
        ("topic", "type", "messages"),
        [(t, ty, str(n)) for t, (ty, n) in sorted(report.topics.items())],
    )
    for name, why in sorted(report.left_out.items()):
        print(f"left out {name}: {why}")
    return 0
