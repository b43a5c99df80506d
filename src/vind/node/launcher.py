"""``vind run``: start the directory and every node the configuration places on this host.

Each node runs in its own process (``python -m vind.node.launcher CONFIG NODE ...``),
supervised: a node that exits unexpectedly is restarted with exponential back-off and the
event is reported; or every node runs in this process over inproc transport
(``single_process``). One configuration deploys a system over several computers: each
computer runs ``vind run CONFIG --host NAME`` for its part, and the one that hosts the
directory's address runs the directory.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vind.config import VindConfig, load_config
from vind.errors import ConfigError

__all__ = ["Launcher", "NodeProcess", "SupervisorEvent", "child_environment", "main"]

log = logging.getLogger(__name__)

#: First restart delay and its cap [s]; the delay doubles per crash and resets after a node has
#: run this long without crashing.
BACKOFF_FIRST_S = 0.5
BACKOFF_MAX_S = 8.0
STABLE_AFTER_S = 10.0


def child_environment(environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment of a node process: this one's, with ``PYTHONPATH`` holding this
    process's ``sys.path`` after the ``PYTHONPATH`` entries already set.

    A child finds the plugins (entry points ``vind.drivers``, ``vind.readers``; ``module:callable``
    drivers) through ``importlib.metadata`` and ``import`` on its own ``sys.path``; giving it the
    parent's path makes it find what the parent finds, including directories the parent added
    at run time (a test, a notebook, an application embedding the launcher).
    """
    env = dict(os.environ if environ is None else environ)
    entries = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    entries += [p for p in sys.path if p and p not in entries]
    env["PYTHONPATH"] = os.pathsep.join(entries)
    return env


@dataclass
class SupervisorEvent:
    """Something the supervisor did or saw."""

    t_s: float
    node: str
    what: str  # "started", "exited", "restarting", "stopped"
    detail: str = ""


@dataclass
class NodeProcess:
    """One supervised node process."""

    name: str
    argv: list[str]
    proc: subprocess.Popen[bytes] | None = None
    started_s: float = 0.0
    restarts: int = 0
    backoff_s: float = BACKOFF_FIRST_S
    restart_at_s: float | None = None

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None else None


@dataclass
class Launcher:
    """Supervises the node processes of one host.

    Args:
        config_path: the configuration file.
        host: run only the nodes of this host (None: every node).
        directory: run a directory here (True), or join the configured one (False).
        on_event: called with every :class:`SupervisorEvent`.
    """

    config_path: Path
    host: str | None = None
    directory: bool = True
    on_event: Callable[[SupervisorEvent], None] | None = None
    log_dir: Path | None = None
    events: list[SupervisorEvent] = field(default_factory=list)
    processes: dict[str, NodeProcess] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.config: VindConfig = load_config(self.config_path)
        nodes = self.config.nodes()
        if self.host is not None and self.host not in self.config.host_names:
            raise ConfigError(
                f"--host {self.host}: not a host of the configuration; it has "
                + ", ".join(self.config.host_names)
            )
        # a node made only of ``external`` sensors is a program of the user's, not ours to start
        self.node_names = [
            n
            for n, spec in nodes.items()
            if (self.host is None or spec.host == self.host)
            and (
                spec.filters
                or any(self.config.sensor(s).params.driver.kind != "external" for s in spec.sensors)
            )
        ]
        if not self.node_names:
            raise ConfigError(f"no node of the configuration runs on host {self.host!r}")
        from vind.node.drivers import check_driver_kind, check_known_options

        path = child_environment()["PYTHONPATH"].split(os.pathsep)
        for name in self.node_names:
            for sensor in nodes[name].sensors:
                kind = self.config.sensor(sensor).params.driver.kind
                check_driver_kind(kind, f"sensors.{sensor}.driver.kind", path)
                # a misspelt option is one clear error now, not a node restarting forever
                check_known_options(self.config.sensor(sensor))
        self._server: Any = None
        self.start_ns = 0
        self._t0 = time.monotonic()

    def _event(self, node: str, what: str, detail: str = "") -> None:
        ev = SupervisorEvent(time.monotonic() - self._t0, node, what, detail)
        self.events.append(ev)
        log.info("%s %s %s", node, what, detail)
        if self.on_event is not None:
            self.on_event(ev)

    @property
    def directory_endpoint(self) -> str:
        if self._server is not None:
            return str(self._server.endpoint)
        return self.config.directory.endpoint

    def start(self, start_delay_s: float = 2.0) -> None:
        """Start the directory (if asked) and every node process.

        ``start_delay_s`` places the shared time origin of simulated sensors that far in the
        future, so that every process is up before the first sample is due.
        """
        if self.directory:
            from vind.transport.directory import DirectoryServer

            d = self.config.directory
            self._server = DirectoryServer(d.endpoint, ttl_s=d.ttl_s)
            self._server.start()
            self._event("directory", "started", self._server.endpoint)
        self.start_ns = time.time_ns() + round(start_delay_s * 1e9)
        for name in self.node_names:
            argv = [
                sys.executable,
                "-m",
                "vind.node.launcher",
                str(self.config_path),
                name,
                "--directory",
                self.directory_endpoint,
                "--start-ns",
                str(self.start_ns),
            ]
            np_ = NodeProcess(name, argv)
            self.processes[name] = np_
            self._spawn(np_)

    def _spawn(self, np_: NodeProcess) -> None:
        out: Any = subprocess.DEVNULL
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            out = (self.log_dir / f"{np_.name}.log").open("ab")
        np_.proc = subprocess.Popen(
            np_.argv, stdout=out, stderr=subprocess.STDOUT, env=child_environment()
        )
        if out is not subprocess.DEVNULL:
            out.close()
        np_.started_s = time.monotonic()
        np_.restart_at_s = None
        self._event(np_.name, "started", f"pid {np_.proc.pid}")

    def poll(self) -> None:
        """Check the processes: report exits, restart after their back-off."""
        now = time.monotonic()
        for np_ in self.processes.values():
            if np_.restart_at_s is not None:
                if now >= np_.restart_at_s:
                    np_.restarts += 1
                    self._spawn(np_)
                continue
            if np_.proc is None:
                continue
            code = np_.proc.poll()
            if code is None:
                if now - np_.started_s > STABLE_AFTER_S:
                    np_.backoff_s = BACKOFF_FIRST_S
                continue
            how = f"signal {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
            self._event(np_.name, "exited", how)
            np_.restart_at_s = now + np_.backoff_s
            self._event(np_.name, "restarting", f"in {np_.backoff_s:.1f} s")
            np_.backoff_s = min(np_.backoff_s * 2.0, BACKOFF_MAX_S)

    def stop(self, timeout_s: float = 3.0) -> None:
        """Stop every process (SIGTERM, then SIGKILL after ``timeout_s``) and the directory."""
        procs = [p for p in self.processes.values() if p.proc is not None]
        for p in procs:
            assert p.proc is not None
            if p.proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    p.proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        for p in procs:
            assert p.proc is not None
            try:
                p.proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.proc.kill()
                p.proc.wait()
            self._event(p.name, "stopped", f"exit code {p.proc.returncode}")
        if self._server is not None:
            self._server.stop()
            self._event("directory", "stopped")
            self._server = None

    def run(
        self,
        duration_s: float | None = None,
        tick: Callable[[], None] | None = None,
        period_s: float = 0.2,
    ) -> None:
        """Supervise until SIGINT/SIGTERM or ``duration_s``; ``tick`` runs every period."""
        stop: list[int] = []

        def handler(signum: int, _frame: object) -> None:
            stop.append(signum)

        previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
        end = None if duration_s is None else time.monotonic() + duration_s
        try:
            while not stop and (end is None or time.monotonic() < end):
                self.poll()
                if tick is not None:
                    tick()
                time.sleep(period_s)
        finally:
            for s, h in previous.items():
                signal.signal(s, h)
            self.stop()


def run_single_process(
    config: VindConfig, duration_s: float | None, tick: Callable[[], None] | None = None
) -> dict[str, Any]:
    """Every node of the configuration in this process over inproc transport; returns the
    filter nodes by name."""
    from vind.node.drivers import attach_drivers, make_driver
    from vind.node.inproc import InprocSystem
    from vind.node.runtime import FilterNode

    filters: dict[str, Any] = {}
    with InprocSystem(ttl_s=config.directory.ttl_s, refresh_s=config.directory.refresh_s) as s:
        start = time.time_ns() + 1_000_000_000
        for name, spec in config.nodes().items():
            node = s.node(name)
            drivers = [make_driver(node, config, config.sensor(x), start) for x in spec.sensors]
            for f in spec.filters:
                filters[f] = FilterNode(node, config, f)
            attach_drivers(node, drivers)
        s.start()
        stop: list[int] = []
        previous = {
            sig: signal.signal(sig, lambda n, _f: stop.append(n))
            for sig in (signal.SIGINT, signal.SIGTERM)
        }
        end = None if duration_s is None else time.monotonic() + duration_s
        try:
            while not stop and (end is None or time.monotonic() < end):
                if tick is not None:
                    tick()
                time.sleep(0.2)
        finally:
            for sig, h in previous.items():
                signal.signal(sig, h)
    return filters


def main(argv: Sequence[str] | None = None) -> int:
    """Entry of one node process (what the launcher spawns)."""
    from vind.errors import VindError
    from vind.node.runtime import run_node_process

    p = argparse.ArgumentParser(prog="python -m vind.node.launcher")
    p.add_argument("config", type=Path)
    p.add_argument("node")
    p.add_argument("--directory", default=None)
    p.add_argument("--start-ns", type=int, default=None)
    p.add_argument("--duration-s", type=float, default=None)
    ns = p.parse_args(argv)
    logging.basicConfig(
        level=os.environ.get("VIND_LOG_LEVEL", "WARNING"),
        format=f"%(asctime)s {ns.node} %(levelname)s %(name)s: %(message)s",
    )
    try:
        config = load_config(ns.config)
        return run_node_process(
            config,
            ns.node,
            directory_endpoint=ns.directory,
            start_ns=ns.start_ns,
            duration_s=ns.duration_s,
        )
    except VindError as err:
        print(f"vind: error: {ns.node}: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
