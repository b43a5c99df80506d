"""Hosts as network namespaces for the multi-host tests: a LAN of veth pairs on a bridge.

Each host is a namespace with ``lo`` up and one interface ``eth0`` (an address of a private test
range, only ever reached from inside these namespaces); the other end of each veth pair is a
port of the bridge ``br0`` in a bridge namespace of its own. Both ends are created directly
inside their namespaces, so nothing touches the machine's own namespace. Cutting a host off is
``ip -n <bridge> link set <port> down``. Names are unique per run; :func:`lan` always kills the
processes it started and deletes the namespaces, also when the test fails.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import signal
import subprocess
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

from tests.support.procs import Proc

__all__ = ["Lan", "lan", "netns_unavailable"]


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check, timeout=10)


def netns_unavailable() -> str | None:
    """Why network namespaces cannot be used here (None: they can)."""
    if os.geteuid() != 0:
        return "needs root to create network namespaces (CI runs as root)"
    if shutil.which("ip") is None:
        return "needs iproute2's `ip` (make deps-system)"
    probe = f"vindprobe{os.getpid()}{secrets.token_hex(2)}"
    try:
        done = _ip("netns", "add", probe, check=False)
    except (OSError, subprocess.SubprocessError) as err:
        return f"`ip netns add` failed: {err}"
    if done.returncode != 0:
        return f"`ip netns add` failed: {done.stderr.strip()}"
    _ip("netns", "del", probe, check=False)
    return None


@dataclass
class Lan:
    """Hosts on one bridge; see :func:`lan`."""

    run_id: str
    subnet: str
    hosts: dict[str, str] = field(default_factory=dict)  # host -> namespace
    addrs: dict[str, str] = field(default_factory=dict)  # host -> address
    ports: dict[str, str] = field(default_factory=dict)  # host -> bridge port
    procs: list[Proc] = field(default_factory=list)

    @property
    def bridge(self) -> str:
        return f"{self.run_id}-br"

    def exec_prefix(self, host: str) -> list[str]:
        return ["ip", "netns", "exec", self.hosts[host]]

    def proc(self, host: str, args: Sequence[str], *, module: str | None = None) -> Proc:
        """A process on ``host`` (killed when the LAN is torn down)."""
        p = Proc(args, module=module, prefix=self.exec_prefix(host))
        self.procs.append(p)
        return p

    def cut(self, host: str) -> None:
        """Cut ``host`` off the bridge (its port down)."""
        _ip("-n", self.bridge, "link", "set", self.ports[host], "down")

    def restore(self, host: str) -> None:
        _ip("-n", self.bridge, "link", "set", self.ports[host], "up")


def _kill_inside(namespace: str) -> None:
    """SIGKILL what still runs in one of this run's own namespaces (all started by the test)."""
    done = _ip("netns", "pids", namespace, check=False)
    for text in done.stdout.split():
        with contextlib.suppress(ValueError, ProcessLookupError, PermissionError):
            os.kill(int(text), signal.SIGKILL)


@contextlib.contextmanager
def lan(hosts: Sequence[str], subnet: str = "10.231.7") -> Iterator[Lan]:
    """Namespaces ``hosts`` with addresses ``subnet.1``, ``subnet.2``... on a bridge.

    The namespaces and the processes started with :meth:`Lan.proc` are removed on exit, also
    after a failure: processes first (SIGKILL, then whatever else runs inside), then the
    namespaces (which removes their links).
    """
    run_id = f"vind{os.getpid() % 100000}{secrets.token_hex(2)}"
    net = Lan(run_id, subnet)
    made: list[str] = []
    try:
        _ip("netns", "add", net.bridge)
        made.append(net.bridge)
        _ip("-n", net.bridge, "link", "set", "lo", "up")
        _ip("-n", net.bridge, "link", "add", "br0", "type", "bridge")
        _ip("-n", net.bridge, "link", "set", "br0", "up")
        for i, host in enumerate(hosts, start=1):
            ns = f"{run_id}-{host}"
            port = f"p{i}-{host}"[:15]
            _ip("netns", "add", ns)
            made.append(ns)
            net.hosts[host], net.ports[host] = ns, port
            net.addrs[host] = f"{subnet}.{i}"
            # both ends created directly inside their namespaces
            _ip("link", "add", "eth0", "netns", ns, "type", "veth", "peer", "name", port,
                "netns", net.bridge)  # fmt: skip
            _ip("-n", net.bridge, "link", "set", port, "master", "br0")
            _ip("-n", net.bridge, "link", "set", port, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "addr", "add", f"{net.addrs[host]}/24", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up")
        yield net
    finally:
        for p in net.procs:
            with contextlib.suppress(Exception):
                p.close()
        for ns in reversed(made):
            _kill_inside(ns)
        time.sleep(0.05)
        for ns in reversed(made):
            _ip("netns", "del", ns, check=False)
