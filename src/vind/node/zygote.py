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

:mod:`vind.node.forks` is the supervisor's side (``ForkServer``, ``ForkedProcess``).
"""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import select
import signal
import sys
import time
import traceback
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

__all__ = ["main"]


# --- the server ---------------------------------------------------------------------------


def _send(out: IO[str], msg: Mapping[str, Any]) -> None:
    out.write(json.dumps(msg) + "\n")
    out.flush()


def _reap(out: IO[str]) -> bool:
    """Report every child that has ended; whether children are left."""
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return False
        if pid == 0:
            return True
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
    # a terminal's Ctrl-C reaches the whole process group; this server ends with its
    # supervisor (its input closes, or the supervisor's death signal), so SIGINT here would
    # only print a KeyboardInterrupt traceback into vind run's output
    signal.signal(signal.SIGINT, signal.SIG_IGN)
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
    fd = sys.stdin.fileno()
    # requests read from the file descriptor itself: a buffered reader could hold a second
    # request that select() then no longer sees
    pending = b""
    lines: list[bytes] = []
    while True:
        if not lines:
            ready, _, _ = select.select([fd], [], [], 0.2)
            _reap(out)
            if not ready:
                continue
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            pending += chunk
            *lines, pending = pending.split(b"\n")
            continue
        line = lines.pop(0)
        if not line.strip():
            continue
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
    while _reap(out) and time.monotonic() < deadline:
        time.sleep(0.05)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
