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
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vind.config import VindConfig, load_config
from vind.errors import ConfigError, TransportError

if TYPE_CHECKING:
    from vind.node.forks import ForkedProcess, ForkServer

__all__ = [
    "SUPERVISOR_PID_ENV",
    "Launcher",
    "NodeProcess",
    "SupervisorEvent",
    "child_environment",
    "die_with_supervisor",
    "last_error",
    "main",
    "port_holder",
]

log = logging.getLogger(__name__)

#: First restart delay and its cap [s]; the delay doubles per crash and resets after a node has
#: run this long without crashing.
BACKOFF_FIRST_S = 0.5
BACKOFF_MAX_S = 8.0
STABLE_AFTER_S = 10.0
#: Restarts of a node that keeps failing before it has run STABLE_AFTER_S, before giving up.
GIVE_UP_AFTER = 5
#: How long the nodes have to register with the run's own directory [s].
REGISTER_TIMEOUT_S = 60.0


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
    what: str  # "started", "exited", "restarting", "failed", "stopped"
    detail: str = ""


@dataclass
class NodeProcess:
    """One supervised node process."""

    name: str
    argv: list[str]
    proc: subprocess.Popen[bytes] | ForkedProcess | None = None
    started_s: float = 0.0
    restarts: int = 0
    backoff_s: float = BACKOFF_FIRST_S
    restart_at_s: float | None = None
    failures: int = 0  # exits in a row, each before the node had run STABLE_AFTER_S
    log_path: Path | None = None
    #: why the supervisor gave up on the node (None while it is supervised)
    failed: str | None = None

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
        directory_endpoint_override: the directory's endpoint, instead of the configuration's.
        log_dir: where each node's output goes, ``<node>.log`` (None: a private folder, removed
            at :meth:`stop`; the supervisor reads a failing node's last error from it).
        give_up_after: restarts of a node that keeps failing at start before the supervisor
            gives up on it and the run ends (see :attr:`failures`).
        register_timeout_s: the run ends as failed when no node has registered by then (with
            the run's own directory: none at all; joining one: none of this run's nodes).
    """

    config_path: Path
    host: str | None = None
    directory: bool = True
    #: the directory's endpoint instead of the configuration's (``vind run --directory``)
    directory_endpoint_override: str | None = None
    on_event: Callable[[SupervisorEvent], None] | None = None
    log_dir: Path | None = None
    give_up_after: int = GIVE_UP_AFTER
    register_timeout_s: float = REGISTER_TIMEOUT_S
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
        if self.give_up_after < 0:
            raise ConfigError(f"give_up_after: expected ≥ 0 restarts, got {self.give_up_after}")
        if self.config.security.enabled and self.directory:
            self._check_keys()
        self._server: Any = None
        self.start_ns = 0
        self._t0 = time.monotonic()
        self._private_logs: Path | None = None
        #: why the run failed: one line per node given up on, or the registration timeout
        self.failures: list[str] = []
        self._registered_once = False
        self._last_join_check_s = -math.inf
        self._forks: ForkServer | None = None
        self._forks_failed = False

    def _check_keys(self) -> None:
        """Secure mode: the directory's key pair and every node's must be in the keys folder
        before anything starts (a node without its key could only crash-loop)."""
        from vind.errors import SecurityError
        from vind.node.policy import missing_key_pairs

        keys = Path(self.config.security.keys_dir)
        missing, cmds = missing_key_pairs(keys, ["directory", *self.node_names])
        if missing:
            raise SecurityError(
                f"security.enabled: no key pair in {keys} for {', '.join(missing)} (create: {cmds})"
            )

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
        return self.directory_endpoint_override or self.config.directory.endpoint

    def start(self, start_delay_s: float = 2.0) -> None:
        """Start the directory (if asked) and every node process.

        ``start_delay_s`` places the shared time origin of simulated sensors that far in the
        future, so that every process is up before the first sample is due.
        """
        if self.directory:
            from vind.transport.directory import DirectoryServer

            d = self.config.directory
            security = None
            if self.config.security.enabled:
                from vind.node.policy import security_options

                security = security_options(self.config, "directory")
            endpoint = self.directory_endpoint_override or d.endpoint
            try:
                self._server = DirectoryServer(endpoint, ttl_s=d.ttl_s, security=security)
                self._server.start()
            except TransportError as err:
                if "Address already in use" not in str(err):
                    raise
                holder = port_holder(_port_of(endpoint))
                by = f"held by {holder}" if holder else "held by another process"
                raise TransportError(
                    f"directory: {endpoint} is in use ({by}); another system on this host? "
                    f"Give this one its own port with --directory tcp://HOST:PORT or "
                    f"directory.endpoint in {self.config_path}, or join the running directory "
                    "with --join"
                ) from err
            self._event("directory", "started", self._server.endpoint)
        self.start_ns = time.time_ns() + round(start_delay_s * 1e9)
        log_dir = self._log_folder()
        # a new run starts from the configured initial states, not from an earlier run's
        for old in log_dir.glob("*.estimate.npz"):
            old.unlink(missing_ok=True)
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
                # where its filters leave their last estimate for a restarted process
                "--state-dir",
                str(log_dir),
            ]
            np_ = NodeProcess(name, argv)
            self.processes[name] = np_
            self._spawn(np_)

    def _log_folder(self) -> Path:
        log_dir = self.log_dir
        if log_dir is None:
            if self._private_logs is None:
                self._private_logs = Path(tempfile.mkdtemp(prefix="vind-run-logs-"))
            log_dir = self._private_logs
        log_dir.mkdir(parents=True, exist_ok=True)
        return log_dir

    def _spawn(self, np_: NodeProcess) -> None:
        log_dir = self._log_folder()
        np_.log_path = log_dir / f"{np_.name}.log"
        env = child_environment()
        proc: subprocess.Popen[bytes] | ForkedProcess | None = None
        server = self._fork_server()
        if server is not None:
            # the node ends when the fork server dies, which ends when this process dies
            env[SUPERVISOR_PID_ENV] = str(server.pid)
            try:
                proc = server.spawn(np_.argv[3:], np_.log_path, env)
            except OSError as err:
                log.warning("node fork server: %s; new interpreters from now on", err)
                self._forks_failed = True
        if proc is None:
            env[SUPERVISOR_PID_ENV] = str(os.getpid())  # the node ends when this process dies
            with np_.log_path.open("ab") as out:
                proc = subprocess.Popen(np_.argv, stdout=out, stderr=subprocess.STDOUT, env=env)
        np_.proc = proc
        np_.started_s = time.monotonic()
        np_.restart_at_s = None
        self._event(np_.name, "started", f"pid {proc.pid}")

    def _fork_server(self) -> ForkServer | None:
        """The fork server of this run's nodes, started on first use (Linux; not when
        ``VIND_NO_FORK_SERVER`` is set, or once it has failed)."""
        if self._forks_failed or not sys.platform.startswith("linux"):
            return None
        if self._forks is not None:
            return self._forks if self._forks.alive() else None
        if os.environ.get(NO_FORK_SERVER_ENV):
            return None
        from vind.node.forks import ForkServer

        nodes = self.config.nodes()
        env = child_environment()
        env[SUPERVISOR_PID_ENV] = str(os.getpid())
        try:
            self._forks = ForkServer(
                self.config_path,
                filters=any(nodes[n].filters for n in self.node_names),
                env=env,
            )
        except OSError as err:
            log.warning("node fork server not started (%s): new interpreters instead", err)
            self._forks_failed = True
            return None
        return self._forks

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
            if np_.failed is not None:
                continue
            how = f"signal {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
            self._event(np_.name, "exited", how)
            quick = now - np_.started_s < STABLE_AFTER_S
            np_.failures = np_.failures + 1 if quick else 1
            if quick and np_.failures > self.give_up_after:
                np_.failed = (
                    f"{np_.name}: failed at start {np_.failures} times in a row ({how}); "
                    f"last error: {last_error(np_.log_path)}"
                )
                self.failures.append(np_.failed)
                self._event(np_.name, "failed", np_.failed)
                continue
            np_.restart_at_s = now + np_.backoff_s
            self._event(np_.name, "restarting", f"in {np_.backoff_s:.1f} s")
            np_.backoff_s = min(np_.backoff_s * 2.0, BACKOFF_MAX_S)
        self._check_registered(now)

    def _check_registered(self, now: float) -> None:
        if self._registered_once or self.failures:
            return
        if self._server is not None:
            registered = bool(self._server.registered_nodes())
        else:
            registered = self._joined_directory_lists_ours(now)
        if registered:
            self._registered_once = True
        elif now - self._t0 > self.register_timeout_s:
            where = f"the directory at {self.directory_endpoint}"
            hint = (
                ""
                if self._server is not None
                else " (this run joins it: is the directory's host running, "
                "e.g. `vind run CONFIG --host HOST` on the host its address names, and "
                "reachable from here?)"
            )
            self.failures.append(
                f"no node registered with {where} within {self.register_timeout_s:g} s{hint}"
            )
            self._event("directory", "failed", self.failures[-1])

    def _joined_directory_lists_ours(self, now: float) -> bool:
        """A joining run asks the directory, every 2 s, whether one of its nodes is there."""
        if now - self._last_join_check_s < 2.0:
            return False
        self._last_join_check_s = now
        from vind.errors import SecurityError, VindError
        from vind.node.policy import TOOL_KEY, tool_security
        from vind.transport.client import DirectoryClient
        from vind.transport.options import DirectoryOptions

        try:
            security = tool_security(self.config, purpose="checking the joined directory")
        except SecurityError:
            return True  # without the tools' key nothing can be asked: not judged
        options = DirectoryOptions(
            endpoint=self.directory_endpoint, request_timeout_s=0.5, retries=0
        )
        try:
            with DirectoryClient(options, security=security, name=TOOL_KEY) as client:
                names = {n.name for n in client.list_nodes()}
        except VindError:
            return False
        return any(n in names for n in self.node_names)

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
        if self._forks is not None:
            self._forks.close()
            self._forks = None
        if self._server is not None:
            self._server.stop()
            self._event("directory", "stopped")
            self._server = None
        if self._private_logs is not None:
            shutil.rmtree(self._private_logs, ignore_errors=True)
            self._private_logs = None

    def run(
        self,
        duration_s: float | None = None,
        tick: Callable[[], None] | None = None,
        period_s: float = 0.2,
    ) -> None:
        """Supervise until SIGINT/SIGTERM, ``duration_s`` or a failure (:attr:`failures`);
        ``tick`` runs every period."""
        stop: list[int] = []

        def handler(signum: int, _frame: object) -> None:
            stop.append(signum)

        previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
        end = None if duration_s is None else time.monotonic() + duration_s
        try:
            while not stop and not self.failures and (end is None or time.monotonic() < end):
                self.poll()
                if tick is not None:
                    tick()
                time.sleep(period_s)
        finally:
            for s, h in previous.items():
                signal.signal(s, h)
            self.stop()


def _port_of(endpoint: str) -> int | None:
    head, _, port = endpoint.rpartition(":")
    return int(port) if head.startswith("tcp://") and port.isdigit() else None


def port_holder(port: int | None) -> str | None:
    """Which process listens on TCP ``port`` ("pid N (command line)"), from ``/proc`` (Linux;
    None where it cannot be told, e.g. another user's process or another system)."""
    if port is None:
        return None
    inodes: set[str] = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with contextlib.suppress(OSError), Path(table).open(encoding="ascii") as f:
            for line in f.readlines()[1:]:
                fields = line.split()
                # local address "HEX_IP:HEX_PORT", state 0A is LISTEN
                if int(fields[1].rsplit(":", 1)[1], 16) == port and fields[3] == "0A":
                    inodes.add(fields[9])
    if not inodes:
        return None
    targets = {f"socket:[{i}]" for i in inodes}
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        with contextlib.suppress(OSError):
            for fd in (proc / "fd").iterdir():
                if str(fd.readlink()) in targets:
                    cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode().strip()
                    return f"pid {proc.name} ({cmd[:120]})"
    return None


def last_error(log_path: Path | None, max_chars: int = 300) -> str:
    """The last error a node process wrote: its last ``vind: error:`` line, else the last line
    of a traceback or log line naming an error, else its last line ("-" if it wrote nothing)."""
    if log_path is None or not log_path.is_file():
        return "-"
    with log_path.open("rb") as f:
        f.seek(max(0, log_path.stat().st_size - 16384))
        lines = [ln.strip() for ln in f.read().decode("utf-8", "replace").splitlines()]
    lines = [ln for ln in lines if ln]
    if not lines:
        return "-"
    for pick in (
        lambda ln: ln.startswith("vind: error:"),
        lambda ln: "Error" in ln or " ERROR " in ln or "error" in ln,
    ):
        found = [ln for ln in lines if pick(ln)]
        if found:
            return found[-1][:max_chars]
    return lines[-1][:max_chars]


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


#: Set by the supervisor in each node's environment: its pid, so that the node ends with it.
SUPERVISOR_PID_ENV = "VIND_SUPERVISOR_PID"
#: set (to anything) for node processes started as new interpreters, not forked
NO_FORK_SERVER_ENV = "VIND_NO_FORK_SERVER"


def die_with_supervisor(environ: Mapping[str, str] | None = None) -> None:
    """In a node process of ``vind run``: ask the kernel for SIGTERM when the supervisor dies
    (``PR_SET_PDEATHSIG``; a SIGKILLed supervisor cannot stop its nodes itself), and end at
    once if it died before this ran. Nothing outside Linux, or without the variable."""
    env = os.environ if environ is None else environ
    parent = env.get(SUPERVISOR_PID_ENV, "")
    if not parent.isdigit() or not sys.platform.startswith("linux"):
        return
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    pr_set_pdeathsig = 1
    libc.prctl(pr_set_pdeathsig, signal.SIGTERM, 0, 0, 0)
    if os.getppid() != int(parent):  # the supervisor was gone before the request
        sys.exit(0)


def main(argv: Sequence[str] | None = None, *, config: VindConfig | None = None) -> int:
    """Entry of one node process (what the launcher spawns); ``config``: the configuration
    already read (by the fork server, :mod:`vind.node.zygote`) instead of reading the file."""
    from vind.errors import VindError
    from vind.node.runtime import run_node_process

    die_with_supervisor()

    p = argparse.ArgumentParser(prog="python -m vind.node.launcher")
    p.add_argument("config", type=Path)
    p.add_argument("node")
    p.add_argument("--directory", default=None)
    p.add_argument("--start-ns", type=int, default=None)
    p.add_argument("--duration-s", type=float, default=None)
    p.add_argument("--state-dir", type=Path, default=None)
    ns = p.parse_args(argv)
    logging.basicConfig(
        level=os.environ.get("VIND_LOG_LEVEL", "WARNING"),
        format=f"%(asctime)s {ns.node} %(levelname)s %(name)s: %(message)s",
    )
    try:
        if config is None:
            config = load_config(ns.config)
        return run_node_process(
            config,
            ns.node,
            directory_endpoint=ns.directory,
            start_ns=ns.start_ns,
            duration_s=ns.duration_s,
            state_dir=ns.state_dir,
        )
    except VindError as err:
        print(f"vind: error: {ns.node}: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
