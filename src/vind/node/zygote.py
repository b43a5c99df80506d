"""The node processes' fork server of ``vind run``: import once, fork every node.

Six node processes starting at once on a small computer each pay for the same imports and the
same configuration before they do anything of their own; on two cores that was most of
``vind run``'s start-up. The supervisor therefore starts this one process first; it imports
the node runtime (and the fusion core when a filter runs on this host), reads the
configuration, and then forks one child per node on request. Each child is an ordinary node
process of its own (its own pid, log file, sockets and ``PR_SET_PDEATHSIG`` on the fork
server, which in turn dies with the supervisor): only the work before the fork is shared.

Protocol, one JSON object per line. The supervisor writes ``{"id", "argv", "log", "env"}``
(``argv`` as for ``python -m vind.node.launcher``); the server answers ``{"id", "pid"}`` (or
``{"id", "error"}``) and, whenever a child ends, ``{"exit": pid, "code": returncode}`` (a
negative code: the signal that ended it, as :mod:`subprocess` reports it). The server ends
when its input closes. Nothing here opens a ZeroMQ context before forking: sockets are made in
the children.

:class:`ForkServer` is the supervisor's side; its :meth:`ForkServer.spawn` returns a
:class:`ForkedProcess`, which answers the part of ``subprocess.Popen`` the launcher uses.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

__all__ = ["ForkServer", "ForkedProcess", "main"]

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


# --- the server ---------------------------------------------------------------------------


def _send(out: IO[str], msg: Mapping[str, Any]) -> None:
    out.write(json.dumps(msg) + "\n")
    out.flush()


def _reap(out: IO[str]) -> None:
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        _send(out, {"exit": pid, "code": os.waitstatus_to_exitcode(status)})


def _child(request: Mapping[str, Any], config_path: Path, config: Any, mtime_ns: int) -> int:
    """In the forked child: become the node process of ``request`` and run it."""
    fd = os.open(request["log"], os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    os.close(devnull)
    os.environ.clear()
    os.environ.update(request["env"])
    # a user's driver module on the path the supervisor gave (child_environment)
    for entry in reversed(os.environ.get("PYTHONPATH", "").split(os.pathsep)):
        if entry and entry not in sys.path:
            sys.path.insert(0, entry)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    from vind.node import launcher

    argv = list(request["argv"])
    # the configuration the server read, unless the file changed since (a restart after an
    # edit reads the new one)
    try:
        unchanged = config is not None and config_path.stat().st_mtime_ns == mtime_ns
    except OSError:
        unchanged = False
    return launcher.main(argv, config=config if unchanged else None)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry of the fork server: ``python -m vind.node.zygote CONFIG MODULE...``."""
    from vind.node.launcher import die_with_supervisor

    args = list(sys.argv[1:] if argv is None else argv)
    config_path = Path(args[0])
    die_with_supervisor()
    for name in args[1:]:
        importlib.import_module(name)
    config: Any = None
    mtime_ns = 0
    try:
        from vind.config import load_config

        mtime_ns = config_path.stat().st_mtime_ns
        config = load_config(config_path)
    except Exception:  # each node reads it again and reports its own error
        config = None
    out = sys.stdout
    stdin = sys.stdin
    while True:
        ready, _, _ = select.select([stdin], [], [], 0.2)
        _reap(out)
        if not ready:
            continue
        line = stdin.readline()
        if not line:
            break
        try:
            request = json.loads(line)
        except json.JSONDecodeError as err:
            _send(out, {"id": -1, "error": f"not JSON: {err}"})
            continue
        out.flush()
        sys.stderr.flush()
        try:
            pid = os.fork()
        except OSError as err:
            _send(out, {"id": request.get("id"), "error": str(err)})
            continue
        if pid == 0:
            code = 1
            try:
                code = _child(request, config_path, config, mtime_ns)
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            except BaseException:
                traceback.print_exc()
            finally:
                with contextlib.suppress(Exception):
                    sys.stdout.flush()
                    sys.stderr.flush()
                os._exit(code)
        _send(out, {"id": request.get("id"), "pid": pid})
    # input closed: the supervisor is done; reap what is left, then end
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            break
        if pid == 0:
            time.sleep(0.05)
            continue
        _send(out, {"exit": pid, "code": os.waitstatus_to_exitcode(status)})
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
