"""The fork server of ``vind run``'s node processes: real forks, their exit codes and logs."""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

import pytest

from tests.integration.test_run_supervised import CONFIG, _free_port
from vind.node.forks import ForkServer
from vind.node.launcher import SUPERVISOR_PID_ENV, child_environment

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork server: Linux")


def _server(cfg: Path) -> ForkServer:
    env = child_environment()
    env[SUPERVISOR_PID_ENV] = str(os.getpid())
    return ForkServer(cfg, filters=False, env=env)


def _env(server: ForkServer) -> dict[str, str]:
    env = child_environment()
    env[SUPERVISOR_PID_ENV] = str(server.pid)
    return env


def test_a_forked_node_reports_its_error_and_exit_code(tmp_path: Path) -> None:
    cfg = tmp_path / "robot.yaml"
    cfg.write_text(CONFIG % {"port": _free_port()}, encoding="utf-8")
    server = _server(cfg)
    try:
        log = tmp_path / "nobody.log"
        proc = server.spawn([str(cfg), "nobody"], log, _env(server))
        assert proc.pid != server.pid and proc.wait(30) == 1
        assert "vind: error: nobody:" in log.read_text(encoding="utf-8")
        # a node waiting for a directory that is not there, ended by a signal
        sensor = server.spawn([str(cfg), "xsens"], tmp_path / "xsens.log", _env(server))
        assert sensor.poll() is None
        sensor.send_signal(signal.SIGKILL)
        assert sensor.wait(30) == -signal.SIGKILL
    finally:
        server.close()
    assert not server.alive()


def test_a_changed_configuration_is_read_again(tmp_path: Path) -> None:
    """The server reads the file once; a node forked after an edit reads the new file (a
    restart after fixing a mistake must not run the old configuration)."""
    cfg = tmp_path / "robot.yaml"
    cfg.write_text(CONFIG % {"port": _free_port()}, encoding="utf-8")
    server = _server(cfg)
    try:
        text = cfg.read_text(encoding="utf-8").replace("rate_hz: 100", "rate_hz: -100")
        cfg.write_text(text, encoding="utf-8")
        os.utime(cfg, ns=(1, 1))  # a different mtime whatever the clock's resolution
        log = tmp_path / "xsens.log"
        proc = server.spawn([str(cfg), "xsens"], log, _env(server))
        assert proc.wait(30) == 1
        assert "rate_hz" in log.read_text(encoding="utf-8")
    finally:
        server.close()


def test_requests_in_flight_together_are_all_forked(tmp_path: Path) -> None:
    """Requests written back to back (several in one read of the server) are each answered."""
    import threading

    cfg = tmp_path / "robot.yaml"
    cfg.write_text(CONFIG % {"port": _free_port()}, encoding="utf-8")
    server = _server(cfg)
    codes: dict[int, int] = {}
    try:

        def one(i: int) -> None:
            proc = server.spawn([str(cfg), f"nobody{i}"], tmp_path / f"n{i}.log", _env(server))
            codes[i] = proc.wait(30)

        threads = [threading.Thread(target=one, args=(i,)) for i in range(6)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
    finally:
        server.close()
    assert codes == dict.fromkeys(range(6), 1)
