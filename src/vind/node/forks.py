"""The supervisor's side of the node fork server (:mod:`vind.node.zygote`): start it, ask it
for node processes, watch them.

:meth:`ForkServer.spawn` returns a :class:`ForkedProcess`, which answers the part of
``subprocess.Popen`` the launcher uses. This module imports nothing of the launcher or the
server: the server runs as ``python -m vind.node.zygote``.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["BASE_MODULES", "FILTER_MODULES", "ForkServer", "ForkedProcess"]

#: what every node process imports; the fusion core is added when a filter runs on the host
BASE_MODULES = ("vind.node.launcher", "vind.node.runtime", "vind.node.node", "vind.config")
FILTER_MODULES = ("vind.fusion.plan",)


class ForkedProcess:
    """A node process forked by the :class:`ForkServer`: ``pid``, ``returncode``, ``poll``,
    ``wait``, ``send_signal``, ``terminate`` and ``kill`` as ``subprocess.Popen`` has them."""

    def __init__(self, server: ForkServer, pid: int, argv: Sequence[str]) -> None:
        self._server = server
        self.pid = pid
        self.args = list(argv)
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            self.returncode = self._server.exit_code(self.pid)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() >= deadline:
                raise subprocess.TimeoutExpired(self.args, timeout or 0.0)
            self._server.wait_exit(0.05)
        assert self.returncode is not None
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, sig)

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


class ForkServer:
    """The supervisor's side: start the server, ask it for node processes.

    Args:
        config_path: the configuration every node reads (loaded once in the server).
        filters: whether a filter node runs on this host (the server then imports the fusion
            core before forking).
        env: the server's environment (the nodes' environment less their own variables).
    """

    def __init__(self, config_path: Path, *, filters: bool, env: Mapping[str, str]) -> None:
        modules = [*BASE_MODULES, *(FILTER_MODULES if filters else ())]
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "vind.node.zygote", str(config_path), *modules],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=dict(env),
            text=True,
            bufsize=1,
        )
        self._lock = threading.Condition()
        self._replies: dict[int, dict[str, Any]] = {}
        self._exits: dict[int, int] = {}
        self._next_id = 0
        self._closed = False
        self._reader = threading.Thread(target=self._read, name="vind-zygote-reader", daemon=True)
        self._reader.start()

    @property
    def pid(self) -> int:
        return self._proc.pid

    def _read(self) -> None:
        assert self._proc.stdout is not None
        for line in self._proc.stdout:
            try:
                msg = json.loads(line)
            except json.JSONDecodeError:
                continue
            with self._lock:
                if "exit" in msg:
                    self._exits[int(msg["exit"])] = int(msg["code"])
                elif "id" in msg:
                    self._replies[int(msg["id"])] = msg
                self._lock.notify_all()
        with self._lock:
            self._closed = True
            self._lock.notify_all()

    def alive(self) -> bool:
        return self._proc.poll() is None and not self._closed

    def spawn(
        self, argv: Sequence[str], log_path: Path, env: Mapping[str, str], timeout_s: float = 30.0
    ) -> ForkedProcess:
        """Fork one node (``argv`` as for ``python -m vind.node.launcher``).

        Raises:
            OSError: the server is gone or did not answer within ``timeout_s``.
        """
        with self._lock:
            self._next_id += 1
            request_id = self._next_id
        request = {"id": request_id, "argv": list(argv), "log": str(log_path), "env": dict(env)}
        assert self._proc.stdin is not None
        try:
            self._proc.stdin.write(json.dumps(request) + "\n")
            self._proc.stdin.flush()
        except (BrokenPipeError, ValueError) as err:
            raise OSError(f"the node fork server (pid {self.pid}) is gone: {err}") from err
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while request_id not in self._replies:
                left = deadline - time.monotonic()
                if self._closed or left <= 0:
                    raise OSError(
                        f"the node fork server (pid {self.pid}) did not fork "
                        f"{' '.join(argv[:2])} (exit code {self._proc.poll()})"
                    )
                self._lock.wait(min(left, 0.5))
            reply = self._replies.pop(request_id)
        if "pid" not in reply:
            raise OSError(f"the node fork server could not fork: {reply.get('error')}")
        return ForkedProcess(self, int(reply["pid"]), argv)

    def exit_code(self, pid: int) -> int | None:
        with self._lock:
            code = self._exits.get(pid)
            if code is None and self._closed:
                # the server is gone: its children got SIGTERM from the kernel (parent death)
                code = -signal.SIGTERM
            return code

    def wait_exit(self, timeout_s: float) -> None:
        with self._lock:
            self._lock.wait(timeout_s)

    def close(self, timeout_s: float = 5.0) -> None:
        """End the server (its children must have been stopped first)."""
        if self._proc.stdin is not None:
            with contextlib.suppress(OSError, ValueError):
                self._proc.stdin.close()
        try:
            self._proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._reader.join(timeout_s)
