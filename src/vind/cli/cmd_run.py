"""``vind run CONFIG``: the directory, sensor nodes and filter nodes of this host, supervised."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from vind.cli._help import DRIVER_KINDS, RegistryHelpFormatter
from vind.cli.cmd_topic import endpoint

__all__ = ["register"]


def register(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "run",
        help="start the directory and the nodes the configuration places on this host",
        description="Start the directory (or join the configured one) and every sensor and "
        "filter node of this host, each as its own supervised process (a crashed node is "
        "restarted with back-off), or all in this process with inproc transport. Ctrl-C stops "
        f"everything. Driver kinds: {DRIVER_KINDS}; or a module:callable naming a DriverSpec or "
        "a driver factory.",
        formatter_class=RegistryHelpFormatter,
    )
    p.add_argument("config", type=Path, help="configuration file")
    p.add_argument("--host", help="run only this host's nodes (default: every node)")
    p.add_argument(
        "--join", action="store_true", help="join the configured directory instead of running one"
    )
    p.add_argument(
        "--directory",
        metavar="ENDPOINT",
        type=endpoint,
        help="the directory's endpoint, tcp://host:port, instead of the configuration's",
    )
    p.add_argument(
        "--single-process", action="store_true", help="every node in this process (inproc)"
    )
    p.add_argument("--duration-s", type=float, help="stop after this long")
    p.add_argument("--log-dir", type=Path, help="write each node's output to DIR/<node>.log")
    p.add_argument(
        "--quiet", "-q", action="store_true", help="no live view (failures are still printed)"
    )
    p.add_argument(
        "--give-up-after",
        type=int,
        default=5,
        metavar="N",
        help="end the run, exit code 1, when a node has failed at start N+1 times in a row "
        "(default: %(default)s)",
    )
    p.set_defaults(func=run)


class _Monitor:
    """A node in the launcher that watches status, estimates and diagnostics for the view."""

    def __init__(self, endpoint: str, filters: list[tuple[str, str]], security: Any = None) -> None:
        from vind.msg import Estimate, FilterDiagnostics, NodeStatus
        from vind.node.node import Node, NodeOptions
        from vind.transport.options import DirectoryOptions, SecurityOptions

        self.status: dict[str, Any] = {}
        self.estimates: dict[str, Any] = {}
        self.diagnostics: dict[str, Any] = {}
        opts = NodeOptions(
            directory=DirectoryOptions(endpoint=endpoint),
            security=security or SecurityOptions(),
            status_period_s=0,
        )
        self.node = Node(f"vind-run-monitor-{time.time_ns() % 10**6}", opts)
        self.node.subscribe("/vind/status", self._on_status, NodeStatus)
        for name, topic in filters:
            self.node.subscribe(
                topic, self._store(self.estimates, name), Estimate, latest_only=True
            )
            self.node.subscribe(
                f"{topic}/diagnostics", self._store(self.diagnostics, name), FilterDiagnostics
            )
        self.node.start()

    def _on_status(self, msg: Any) -> None:
        self.status[msg.node] = msg

    @staticmethod
    def _store(table: dict[str, Any], key: str) -> Any:
        def put(msg: Any) -> None:
            table[key] = msg

        return put

    def close(self) -> None:
        self.node.close()


def _render(launcher: Any, monitor: _Monitor) -> Any:
    from rich.console import Group
    from rich.table import Table

    from vind.apps.top import filter_status_name
    from vind.node.status import health_name

    nodes = Table(title="nodes", expand=True)
    for col in ("node", "pid", "health", "restarts", "streams (rate Hz / lost)", "last error"):
        nodes.add_column(col)
    for name, p in launcher.processes.items():
        st = monitor.status.get(name)
        streams = ""
        if st is not None:
            streams = ", ".join(
                f"{s.topic} {s.rate_hz:.0f}/{s.lost}"
                for s in st.streams
                if s.topic != "/vind/status"
            )
        nodes.add_row(
            name,
            str(p.pid or "-"),
            health_name(st.health) if st is not None else "starting",
            str(p.restarts),
            streams,
            (st.last_error if st is not None else "")[:40],
        )
    filt = Table(title="filters", expand=True)
    for col in ("filter", "stamp", "position [m]", "status", "missing", "fused / rejected"):
        filt.add_column(col)
    for name, est in monitor.estimates.items():
        pos = est.pose.values[:3] if est.pose is not None else []
        # the status in words (as vind top shows it), with the health of the filter's node
        node = launcher.config.filter(name).node if name in launcher.config.filter_names else name
        node_status = monitor.status.get(node)
        health = health_name(node_status.health) if node_status is not None else ""
        filt.add_row(
            name,
            f"{est.stamp_ns * 1e-9:.2f}",
            " ".join(f"{v:8.3f}" for v in pos),
            filter_status_name(int(est.status), health),
            ", ".join(est.missing_sensors) or "-",
            f"{est.measurements_fused} / {est.measurements_rejected}",
        )
    events = Table(title="supervisor", expand=True)
    events.add_column("t [s]")
    events.add_column("node")
    events.add_column("event")
    for ev in launcher.events[-6:]:
        events.add_row(f"{ev.t_s:7.1f}", ev.node, f"{ev.what} {ev.detail}")
    return Group(nodes, filt, events)


def run(args: argparse.Namespace) -> int:
    from vind.config import load_config
    from vind.node.launcher import Launcher, run_single_process

    if args.single_process:
        config = load_config(args.config)
        nodes = run_single_process(config, args.duration_s)
        if not args.quiet:
            for name, f in nodes.items():
                est = f.last_estimate
                where = (
                    est.pose.values[:3].round(3).tolist() if est is not None and est.pose else "-"
                )
                print(f"{name}: {f.estimates_published} estimates, last position {where}")
        return 0

    def report(ev: Any) -> None:
        if ev.what == "failed":
            if live is not None:
                live.console.print(f"vind run: {ev.node} failed: {ev.detail}")
            else:
                print(f"vind run: {ev.node} failed: {ev.detail}", file=sys.stderr, flush=True)
            return
        if args.quiet:
            return
        if ev.what in ("exited", "restarting") and live is None:
            print(f"vind run: {ev.node} {ev.what} {ev.detail}", flush=True)

    live: Any = None
    config = load_config(args.config)
    launcher = Launcher(
        args.config,
        host=args.host,
        directory=_runs_directory(config, args.host, args.join, args.directory),
        directory_endpoint_override=args.directory,
        on_event=report,
        log_dir=args.log_dir,
        give_up_after=args.give_up_after,
    )
    # checked before anything starts, so that an error leaves nothing running
    monitor_security = None if args.quiet else _monitor_security(launcher.config)
    launcher.start()
    if args.quiet:
        launcher.run(args.duration_s)
        return _verdict(launcher)
    from rich.live import Live

    filters = [(f.name, f.topic) for f in launcher.config.filters()]
    try:
        monitor = _Monitor(launcher.directory_endpoint, filters, monitor_security)
    except BaseException:
        launcher.stop()
        raise
    try:
        with Live(_render(launcher, monitor), refresh_per_second=2, transient=False) as live_view:
            live = live_view

            def tick() -> None:
                live_view.update(_render(launcher, monitor))

            launcher.run(args.duration_s, tick=tick)
    finally:
        monitor.close()
    return _verdict(launcher)


def _runs_directory(config: Any, host: str | None, join: bool, endpoint: str | None) -> bool:
    """Whether this ``vind run`` runs the directory: unless ``--join``, the one that runs every
    host's nodes does, and with ``--host`` the host whose address the directory's endpoint
    names (the others join it; said on stderr)."""
    if join:
        return False
    if host is None:
        return True
    where = (endpoint or config.directory.endpoint).removeprefix("tcp://").rpartition(":")[0]
    local = {"*", "0.0.0.0", "127.0.0.1", "localhost", host}
    if host in config.host_names:
        local.add(config.host_address(host))
    if where in local:
        return True
    print(
        f"vind run: joining the directory at {endpoint or config.directory.endpoint} "
        f"(it runs on the host of that address; this is {host})",
        file=sys.stderr,
    )
    return False


def _monitor_security(config: Any) -> Any:
    """The live view's node in secure mode: the tools' key pair, ``vind-tool``, of the keys
    folder (its status and estimates are then read authenticated, like any node's)."""
    from vind.node.policy import tool_security

    return tool_security(config, purpose="the live view (or run with --quiet)")


def _verdict(launcher: Any) -> int:
    """Exit code of the run, with one line per failure on stderr (also under --quiet)."""
    if not launcher.failures:
        return 0
    print(f"vind run: failed ({len(launcher.failures)}):", file=sys.stderr)
    for line in launcher.failures:
        print(f"  {line}", file=sys.stderr)
    return 1
