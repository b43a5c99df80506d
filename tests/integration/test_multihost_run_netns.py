"""The README's multi-computer commands as they run: ``vind run robot.yaml --host robot`` on
one host and ``vind run robot.yaml --host ws`` on another, each a network namespace.

The directory endpoint names the robot's address, so the robot's ``vind run`` serves the
directory and its sensor nodes; the workstation's joins it (no ``--join`` typed) and runs the
filter. A third host only looks: ``vind topic echo`` through the directory receives the
filter's estimates, which needs the workstation's filter to have found the robot's sensors
across the bridge. ``vind run --host ws`` alone, with nobody serving the directory, ends with
exit code 1 and says no node registered.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.integration import _netns
from tests.integration.test_run_supervised import CONFIG
from vind.config import load_config_text
from vind.fusion.plan import build_fusion

pytestmark = [
    pytest.mark.integration,
    pytest.mark.netns,
    pytest.mark.timeout(240),
    pytest.mark.xdist_group("netns"),
]

ROOT = Path(__file__).resolve().parents[2]
PORT = 5550


@pytest.fixture
def net() -> Iterator[_netns.Lan]:
    reason = _netns.netns_unavailable()
    if reason is not None:
        pytest.skip(reason)
    with _netns.lan(["robot", "ws", "viewer"], subnet="10.231.9") as lan:
        yield lan


def _config(net: _netns.Lan) -> str:
    text = CONFIG % {"port": PORT}
    text = text.replace(
        f'directory: {{endpoint: "tcp://127.0.0.1:{PORT}"',
        f"hosts:\n  robot: {{address: {net.addrs['robot']}}}\n"
        f"  ws: {{address: {net.addrs['ws']}}}\n"
        f'directory: {{endpoint: "tcp://{net.addrs["robot"]}:{PORT}"',
    )
    text = text.replace(
        "    xsens: {message: imu, consumers: {ekf: input}}",
        "    xsens: {message: imu, host: robot, consumers: {ekf: input}}",
    )
    text = text.replace(
        "    hexamite: {message: Pose2D, producer: trilateration,",
        "    hexamite: {message: Pose2D, producer: trilateration, host: robot,",
    )
    text = text.replace("    ekf: {}\n", "    ekf: {host: ws}\n")
    assert text.count("host: robot") == 2 and "ekf: {host: ws}" in text
    return text.replace("duration_s: 60", "duration_s: 300")


def _run(net: _netns.Lan, host: str, cfg: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*net.exec_prefix(host), sys.executable, "-m", "vind", "run", str(cfg), "--host", host,
         "--quiet", *extra],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip


def _stop(proc: subprocess.Popen[str]) -> tuple[str, str]:
    if proc.poll() is None:
        proc.terminate()
    try:
        return proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate(timeout=10)


def test_the_readme_commands_run_a_system_over_two_hosts(net: _netns.Lan, tmp_path: Path) -> None:
    text = _config(net)
    cfg = tmp_path / "robot.yaml"
    cfg.write_text(text, encoding="utf-8")
    # the workstation's filter node would otherwise compile its kernels for minutes from a
    # cold cache (the cache on disk is shared by the namespaces)
    build_fusion(load_config_text(text, str(cfg)), "ekf").core.warm_up()
    endpoint = f"tcp://{net.addrs['robot']}:{PORT}"

    robot = _run(net, "robot", cfg)
    ws = _run(net, "ws", cfg)
    try:
        deadline = time.monotonic() + 120
        received: list[dict[str, object]] = []
        while not received:
            assert time.monotonic() < deadline, "no estimate reached the viewer within 120 s"
            for p, who in ((robot, "robot"), (ws, "ws")):
                if p.poll() is not None:
                    _out, err = p.communicate()
                    raise AssertionError(f"vind run --host {who} ended ({p.returncode}): {err}")
            echo = subprocess.run(
                [*net.exec_prefix("viewer"), sys.executable, "-m", "vind", "topic", "echo",
                 "ekf", "-n", "3", "--duration-s", "10", "--json", "--directory", endpoint,
                 "--timeout-s", "5"],
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=60,
                check=False,
            )  # fmt: skip
            lines = [ln for ln in echo.stdout.splitlines() if ln.startswith("{")]
            if echo.returncode == 0 and len(lines) >= 3:
                received = [json.loads(ln) for ln in lines]
            else:
                time.sleep(1.0)
        assert len(received) == 3, received
        # the viewer sees the workstation's filter, which fuses the robot's sensors: its
        # diagnostics name both streams as received
        diag = subprocess.run(
            [*net.exec_prefix("viewer"), sys.executable, "-m", "vind", "topic", "echo",
             "ekf/diagnostics", "-n", "1", "--duration-s", "10", "--json",
             "--directory", endpoint, "--timeout-s", "10"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )  # fmt: skip
        assert diag.returncode == 0, diag.stderr
        streams = json.loads(diag.stdout.splitlines()[0])["message"]["sensors"]
        by_topic = {s["stream"]: int(s.get("received", 0)) for s in streams}
        assert by_topic.get("xsens/gyro", 0) > 0 and by_topic.get("hexamite", 0) > 0, by_topic
    finally:
        _ws_out, ws_err = _stop(ws)
        _robot_out, robot_err = _stop(robot)
    assert "Traceback" not in ws_err + robot_err, ws_err + robot_err


def test_a_joining_host_with_no_directory_says_no_node_registered(
    net: _netns.Lan, tmp_path: Path
) -> None:
    cfg = tmp_path / "robot.yaml"
    cfg.write_text(_config(net), encoding="utf-8")
    ws = _run(net, "ws", cfg, "--give-up-after", "1")
    try:
        _out, err = ws.communicate(timeout=150)
    except subprocess.TimeoutExpired:
        _stop(ws)
        raise AssertionError("vind run --host ws with no directory did not end") from None
    assert ws.returncode == 1, err
    assert "Traceback" not in err, err
    assert "no node registered with the directory at" in err and "this run joins it" in err, err
