"""``vind bridge ros1 CONFIG`` / ``vind bridge ros2 CONFIG``: live bridges between ROS topics
and a Vind system (:mod:`vind.node.ros_bridge`); ``vind bridge json`` for MATLAB and Octave
(:mod:`vind.cli.cmd_bridge_json`). Light at import."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from typing import Any

from vind.cli.cmd_bridge_json import add_json_kind
from vind.cli.cmd_record import node_options
from vind.cli.cmd_topic import add_common_options, positive, print_table

__all__ = ["register"]


def register(subparsers: Any) -> None:
    p: argparse.ArgumentParser = subparsers.add_parser(
        "bridge",
        help="live bridges to other systems (ROS 1, ROS 2, JSON for MATLAB / Octave)",
        description="Live bridges between a Vind system and another one: ROS 1, ROS 2 "
        "(docs/interop.md), MATLAB and Octave through JSON (docs/interop-matlab.md).",
    )
    kinds = p.add_subparsers(dest="bridge", metavar="KIND", required=True)
    _ros_kind(
        kinds,
        "ros1",
        "ROS 1 topics in, a filter's estimates out as nav_msgs/Odometry and /tf",
        "Subscribe to the configured ROS 1 topics (sensor_msgs/Imu, "
        "nav_msgs/Odometry, geometry_msgs/*WithCovarianceStamped) and publish them as Vind "
        "messages; publish the configured filters' estimates to ROS 1 as nav_msgs/Odometry "
        "and /tf. The ROS 1 side runs under Debian's Python (rospy); a ROS master must be "
        "running. Stops on Ctrl-C, SIGTERM or --duration-s.",
        run_ros1,
    )
    _ros_kind(
        kinds,
        "ros2",
        "ROS 2 topics in over DDS, a filter's estimates out as nav_msgs/Odometry and /tf",
        "The same over ROS 2's DDS wire conventions (topics rt/<name>, types "
        "<pkg>::msg::dds_::<Type>_, CDR, ROS 2's sensor-data and default QoS) with Eclipse "
        "Cyclone DDS, in this process: pip install 'vind[ros2]'. No rclpy is needed. Stops "
        "on Ctrl-C, SIGTERM or --duration-s.",
        run_ros2,
    )
    add_json_kind(kinds)


def _ros_kind(kinds: Any, name: str, help_: str, description: str, func: Any) -> None:
    """One ROS bridge kind: its configuration file and the options both kinds take."""
    p = kinds.add_parser(name, help=help_, description=description)
    p.add_argument("config", type=Path, metavar="CONFIG", help="the bridge's YAML file")
    p.add_argument("--duration-s", type=float, default=None, help="stop after this long")
    p.add_argument("--name", default=f"vind-bridge-{name}", help="the Vind node's name")
    p.add_argument("--quiet", "-q", action="store_true", help="print only errors")
    add_common_options(p)
    p.set_defaults(func=func)


def run_ros1(args: argparse.Namespace) -> int:
    from vind.node.ros_bridge import Ros1Bridge

    return _run(args, Ros1Bridge, "ros1")


def run_ros2(args: argparse.Namespace) -> int:
    from vind.node.ros_bridge import Ros2Bridge

    return _run(args, Ros2Bridge, "ros2")


def _run(args: argparse.Namespace, kind: Any, label: str) -> int:
    from vind.node.ros_bridge import load_bridge_config

    positive("--duration-s", args.duration_s)
    config = load_bridge_config(args.config)
    options = node_options(args)
    with kind(config, options, name=args.name) as bridge:
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, lambda *_: bridge.stop())
        if not args.quiet:
            print(
                f"vind bridge {label}: {len(config.to_vind)} ROS topic(s) in, "
                f"{len(config.to_ros)} estimate topic(s) out; Ctrl-C stops",
                file=sys.stderr,
                flush=True,
            )
        stats = bridge.run(args.duration_s)
    if not args.quiet:
        rows = [("ros -> vind", t, str(n)) for t, n in sorted(stats.received.items())]
        rows += [("vind topic", t, str(n)) for t, n in sorted(stats.published.items())]
        rows += [("vind -> ros", t, str(n)) for t, n in sorted(stats.estimates.items())]
        print_table(("direction", "topic", "messages"), rows)
        for what, d in (
            ("ROS stamp -> ROS side", stats.ros_delay),
            ("ROS side -> Vind", stats.bridge_delay),
        ):
            if d.count:
                print(f"delay {what}: mean {d.mean_s * 1e3:.1f} ms, max {d.max_s * 1e3:.1f} ms")
        for t, n in sorted(stats.not_given.items()):
            print(f"not given (ROS -1 covariance): {t}: {n}")
        for why, n in sorted(stats.rejected.items()):
            print(f"rejected {n}: {why}")
    return 0
