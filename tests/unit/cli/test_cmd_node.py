"""``vind node list`` against a live in-process system over tcp loopback."""

from __future__ import annotations

import json
import os
import socket
from collections.abc import Iterator

import pytest

from tests.support.procs import LiveSystem
from vind.cli.main import main


@pytest.fixture(scope="module")
def live() -> Iterator[LiveSystem]:
    with LiveSystem(rate_hz=100.0) as system:
        yield system


def test_node_list(live: LiveSystem, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["node", "list", "--directory", live.endpoint]) == 0
    out, err = capsys.readouterr()
    assert "plain mode" in err
    lines = out.splitlines()
    assert lines[0].split() == ["NAME", "HOST", "PID", "HEALTH", "PUBLISHES", "SUBSCRIBES"]
    rows = {line.split()[0]: line.split() for line in lines[1:]}
    assert set(rows) == {"cam", "ekf"}
    host = socket.gethostname()
    cam, ekf = rows["cam"], rows["ekf"]
    assert cam[1:3] == [host, str(os.getpid())] and ekf[1:3] == [host, str(os.getpid())]
    assert cam[3] in ("OK", "DEGRADED") and ekf[3] in ("OK", "DEGRADED")  # from their status
    assert cam[4:] == ["pose", "-"]
    assert ekf[4:] == ["-", "imu0,", "pose"]


def test_node_list_json_and_all(live: LiveSystem, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["node", "list", "--json", "--all", "--directory", live.endpoint]) == 0
    nodes = {n["name"]: n for n in json.loads(capsys.readouterr().out)}
    assert sorted(nodes["cam"]["publishes"]) == ["/vind/status", "pose"]
    assert nodes["cam"]["health"] in ("OK", "DEGRADED")
    assert nodes["cam"]["pid"] == os.getpid() and nodes["cam"]["uptime_s"] > 0
    assert {s["topic"] for s in nodes["ekf"]["streams"]} >= {"pose", "imu0", "/vind/status"}


def test_node_list_without_waiting_for_status(
    live: LiveSystem, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["node", "list", "--status-wait-s", "0", "--directory", live.endpoint]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[1:]]
    assert [r[3] for r in rows] == ["?", "?"]


def test_node_list_unreachable_directory(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp://127.0.0.1:{s.getsockname()[1]}"
    assert main(["node", "list", "--directory", endpoint, "--timeout-s", "0.2"]) == 1
    err = capsys.readouterr().err
    assert err.splitlines()[-1] == f"vind: error: directory {endpoint}: no answer within 0.2 s"


def test_node_info(live: LiveSystem, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["node", "info", "cam", "--directory", live.endpoint]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].split() == ["node:", "cam"]
    assert lines[1].startswith(f"host, pid:   {socket.gethostname()}, {os.getpid()} (instance ")
    assert "security:    plain" in lines
    health = next(line for line in lines if line.startswith("health:")).split()[1]
    assert health in ("OK", "DEGRADED")
    pub = next(line for line in lines if line.strip().startswith("pose "))
    assert pub.split()[1] == "vind.v1.Pose2D" and pub.split()[2].startswith("tcp://")
    streams = lines[lines.index("streams (from its last status):") + 2 :]
    pose = next(s.split() for s in streams if s.split()[0] == "pose")
    assert pose[1] == "out" and int(pose[2]) > 0


def test_node_info_json_and_unknown(live: LiveSystem, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["node", "info", "ekf", "--json", "--directory", live.endpoint]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["name"] == "ekf" and doc["registration"]["expires_in_s"] > 0
    assert sorted(doc["subscribes"]) == ["imu0", "pose"]
    assert {s["topic"] for s in doc["streams"]} >= {"pose", "imu0"}
    assert main(["node", "info", "nobody", "--directory", live.endpoint]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err == "vind: error: no node 'nobody' is registered; the nodes are: cam, ekf"
