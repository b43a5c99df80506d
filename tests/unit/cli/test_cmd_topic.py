"""``vind topic list/info/echo/hz/bw`` against a live in-process system over tcp loopback."""

from __future__ import annotations

import json
import queue
import re
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tests.support.procs import LiveSystem
from vind.cli.main import main
from vind.msg import MessageKind, SensorMessage, sensor_message
from vind.node import Node, NodeOptions
from vind.transport import (
    DirectoryOptions,
    DirectoryServer,
    SecurityOptions,
    TransportOptions,
    generate_keys,
)

PLAIN = (
    "vind: plain mode (no CURVE keys: --keys-dir or $VIND_KEYS_DIR): traffic is neither "
    "encrypted nor authenticated"
)


@pytest.fixture(scope="module")
def live() -> Iterator[LiveSystem]:
    with LiveSystem(rate_hz=200.0, gap_every=10) as system:
        yield system


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_list(live: LiveSystem, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "topic", "list", "--directory", live.endpoint)
    assert code == 0
    assert err.splitlines() == [PLAIN]  # said once, on stderr
    lines = out.splitlines()
    assert lines[0].split() == ["TOPIC", "TYPE", "PUBLISHERS", "SUBSCRIBERS"]
    rows = {line.split()[0]: line.split() for line in lines[1:]}
    assert rows["pose"] == ["pose", "vind.v1.Pose2D", "cam", "ekf"]
    assert rows["imu0"] == ["imu0", "?", "-", "ekf"]
    assert rows["gappy"] == ["gappy", "vind.v1.Pose2D", "cam", "-"]
    assert rows["/vind/status"][:4] == ["/vind/status", "vind.v1.NodeStatus", "cam,", "ekf"]
    code, out, _ = run(capsys, "topic", "list", "--json", "--directory", live.endpoint)
    doc = {t["topic"]: t for t in json.loads(out)}
    assert doc["pose"] == {
        "topic": "pose",
        "type": "vind.v1.Pose2D",
        "publishers": ["cam"],
        "subscribers": ["ekf"],
    }


def test_directory_from_the_environment(
    live: LiveSystem, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("VIND_DIRECTORY", live.endpoint)
    code, out, _ = run(capsys, "topic", "list")
    assert code == 0 and "vind.v1.Pose2D" in out


def test_info(live: LiveSystem, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "topic", "info", "pose", "--directory", live.endpoint)
    assert code == 0
    lines = out.splitlines()
    assert lines[:3] == ["topic: pose", "type: vind.v1.Pose2D", "publishers: 1"]
    assert re.fullmatch(r"  cam  host \S+  pid \d+  tcp://127\.0\.0\.1:\d+  plain", lines[3])
    assert lines[4:6] == ["subscribers: 1", "  ekf"]
    assert lines[6] == "fields of vind.v1.Pose2D:"
    fields = [line.strip() for line in lines[7:]]
    assert fields[:2] == ["header: vind.v1.Header", "header.stamp_ns: int64"]
    assert {"x: double", "yaw: double", "covariance: double[]", "mask: uint32 (optional)"} <= set(
        fields
    )
    code, out, _ = run(capsys, "topic", "info", "imu0", "--json", "--directory", live.endpoint)
    assert json.loads(out) == {
        "topic": "imu0",
        "type": "",
        "publishers": [],
        "subscribers": ["ekf"],
        "fields": [],
    }
    code, _, err = run(capsys, "topic", "info", "nope", "--directory", live.endpoint)
    assert code == 1
    assert err.splitlines()[-1] == (
        f"vind: error: topic 'nope': unknown to the directory {live.endpoint}"
    )


def test_echo_text(live: LiveSystem, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "topic", "echo", "pose", "-n", "3", "--directory", live.endpoint)
    assert code == 0
    messages = out.split("---\n")
    assert messages[-1] == "" and len(messages) == 4
    first = messages[0].splitlines()
    assert first[0] == "header:" and first[1].startswith("  stamp_ns: ")
    assert '  frame_id: "odom"' in first and '  source_id: "cam"' in first
    assert "x: 1.0" in first and "yaw: 0.5" in first
    assert "covariance: [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01]" in first
    seqs = [int(m.split("seq: ")[1].split()[0]) for m in messages[:3]]
    assert seqs == sorted(seqs) and len(set(seqs)) == 3


def test_echo_json(live: LiveSystem, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["topic", "echo", "pose", "-n", "5", "--json", "--directory", live.endpoint]
    code, out, _ = run(capsys, *argv)
    assert code == 0
    lines = [json.loads(line) for line in out.splitlines()]
    assert len(lines) == 5
    for line in lines:
        assert (line["topic"], line["type"], line["publisher"]) == ("pose", "vind.v1.Pose2D", "cam")
        m = line["message"]
        assert m["header"]["seq"] == line["seq"] and m["x"] == 1.0
        assert abs(m["header"]["stamp_ns"] - time.time_ns()) < 5e9  # wall clock, as published
        assert isinstance(line["received_ns"], int)


def test_echo_without_publishers_times_out(
    live: LiveSystem, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["topic", "echo", "imu0", "-n", "1", "--duration-s", "0.5"]
    code, out, err = run(capsys, *argv, "--directory", live.endpoint)
    assert code == 1 and out == ""
    assert "vind: waiting for publishers of 'imu0'" in err
    assert err.splitlines()[-1] == "vind: error: topic 'imu0': 0 of 1 messages within 0.5 s"


def test_hz_reports_rate_jitter_and_loss(
    live: LiveSystem, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["topic", "hz", "gappy", "--duration-s", "2.2", "--window", "500"]
    code, out, _ = run(capsys, *argv, "--directory", live.endpoint)
    assert code == 0
    lines = out.splitlines()
    assert len(lines) >= 2, out
    pattern = re.compile(
        r"gappy: rate (?P<rate>[\d.]+) Hz  interval min (?P<min>[\d.]+) ms  max (?P<max>[\d.]+) "
        r"ms  std (?P<std>[\d.]+) ms  \(window (?P<n>\d+)\)  lost (?P<lost>\d+) of (?P<all>\d+) "
        r"\((?P<pct>[\d.]+)%\)"
    )
    m = pattern.fullmatch(lines[1])
    assert m is not None, lines[1]
    assert 100 < float(m["rate"]) < 300  # 200 Hz on a loaded machine
    assert float(m["min"]) <= float(m["max"])
    # the publisher skips one seq after every ten messages: 1 lost in 11
    assert float(m["pct"]) == pytest.approx(100 / 11, abs=2.0)
    code, out, _ = run(
        capsys, *argv[:3], "--duration-s", "1.3", "--json", "--directory", live.endpoint
    )
    reports = [json.loads(line) for line in out.splitlines()]
    assert reports and reports[0]["topic"] == "gappy"
    assert reports[-1]["lost"] == pytest.approx(reports[-1]["received"] / 10, abs=2)
    assert {"rate_hz", "min_s", "max_s", "std_s", "intervals"} <= reports[0].keys()


def test_bw(live: LiveSystem, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(
        capsys, "topic", "bw", "pose", "--duration-s", "1.3", "--directory", live.endpoint
    )
    assert code == 0
    m = re.fullmatch(
        r"pose: (?P<rate>[\d.]+) kB/s  mean (?P<mean>\d+) B  min \d+ B  max \d+ B  "
        r"\(window \d+ messages\)",
        out.splitlines()[0],
    )
    assert m is not None, out
    mean = int(m["mean"])
    assert 100 < mean < 250  # a Pose2D with its four frames
    assert float(m["rate"]) == pytest.approx(200 * mean / 1000, rel=0.5)


def test_unreachable_directory_is_one_line_and_exit_1(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    endpoint = f"tcp://127.0.0.1:{port}"
    for argv in (["topic", "list"], ["topic", "echo", "pose"], ["topic", "hz", "pose"]):
        code, out, err = run(capsys, *argv, "--directory", endpoint, "--timeout-s", "0.3")
        assert code == 1 and out == ""
        assert err.splitlines() == [
            PLAIN,
            f"vind: error: directory {endpoint}: no answer within 0.3 s",
        ]


def test_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "topic", "hz", "pose", "--window", "0")
    assert code == 1 and "--window: expected a positive integer, got 0" in err
    code, _, err = run(capsys, "topic", "list", "--timeout-s", "0")
    assert code == 1 and "--timeout-s: expected a positive number of seconds, got 0.0" in err
    assert main(["topic"]) == 0
    assert "list" in capsys.readouterr().out


def test_secure_mode_with_keys(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """CURVE: the tool authenticates with its own key; a plain tool gets no answer."""
    keys = tmp_path / "keys"
    for name in ("directory", "cam", "vind-tool"):
        generate_keys(keys, name)
    fast = TransportOptions(heartbeat_ivl_s=0.2, heartbeat_timeout_s=0.6, heartbeat_ttl_s=0.6)
    server = DirectoryServer(
        "tcp://127.0.0.1:*",
        ttl_s=1.5,
        transport=fast,
        security=SecurityOptions(enabled=True, keys_dir=keys, key_name="directory"),
    ).start()
    options = NodeOptions(
        transport=fast,
        directory=DirectoryOptions(endpoint=server.endpoint, ttl_s=1.5, refresh_s=0.2),
        security=SecurityOptions(enabled=True, keys_dir=keys),
        status_period_s=0,
    )
    stop = threading.Event()
    cam = Node("cam", options).start()
    try:
        pub = cam.publisher("pose", MessageKind.POSE2D)
        m = sensor_message(MessageKind.POSE2D, 5, [1.0, 2.0, 0.5], np.eye(3))

        def publish() -> None:
            while not stop.wait(0.005):
                pub.publish(m)

        threading.Thread(target=publish, daemon=True).start()
        argv = ["topic", "echo", "pose", "-n", "2", "--json", "--duration-s", "10"]
        code, out, err = run(capsys, *argv, "--directory", server.endpoint, "--keys-dir", str(keys))
        assert code == 0, err
        assert "plain mode" not in err
        lines = [json.loads(line) for line in out.splitlines()]
        assert [ln["message"]["header"]["stamp_ns"] for ln in lines] == [5, 5]
        code, out, _ = run(
            capsys, "topic", "info", "pose", "--directory", server.endpoint, "--keys-dir", str(keys)
        )
        assert code == 0 and out.splitlines()[3].endswith("  CURVE")
        code, _, err = run(
            capsys, "topic", "list", "--directory", server.endpoint, "--timeout-s", "0.3"
        )
        assert code == 1
        assert err.splitlines() == [
            PLAIN,
            f"vind: error: directory {server.endpoint}: no answer within 0.3 s",
        ]
    finally:
        stop.set()
        cam.close()
        server.stop()


def test_pub_reaches_a_subscriber(live: LiveSystem, capsys: pytest.CaptureFixture[str]) -> None:
    got: queue.Queue[object] = queue.Queue()
    options = NodeOptions(
        directory=DirectoryOptions(endpoint=live.endpoint, refresh_s=0.2), status_period_s=0
    )
    listener = Node("listener", options)
    listener.subscribe("cmd_pose", got, MessageKind.POSE3D)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: listener.spin_until(stop.is_set, timeout_s=30))
    spinner.start()
    try:
        argv = ["topic", "pub", "cmd_pose", "pose3d", "1", "2", "3", "1", "0", "0", "0"]
        argv += ["--covariance-diagonal", "1", "2", "3", "4", "5", "6", "--frame-id", "map"]
        argv += ["-n", "3", "--rate-hz", "50", "--wait-s", "10", "--directory", live.endpoint]
        code, out, err = run(capsys, *argv)
        assert code == 0, err
        assert out.strip() == "published 3 Pose3D messages on 'cmd_pose'"
        assert PLAIN in err
        msgs = [got.get(timeout=5) for _ in range(3)]
    finally:
        stop.set()
        spinner.join()
        listener.close()
    for i, m in enumerate(msgs):
        assert isinstance(m, SensorMessage)
        assert m.values.tolist() == [1.0, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0]
        assert np.diag(m.covariance).tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
        assert m.frame_id == "map" and m.seq == i
        assert abs(m.stamp_ns - time.time_ns()) < 10e9  # the wall clock


def test_pub_bad_input_is_one_line_and_exit_1(
    live: LiveSystem, capsys: pytest.CaptureFixture[str]
) -> None:
    base = ["--directory", live.endpoint, "--wait-s", "0"]
    cases = [
        (["topic", "pub", "x", "Lidar", "1"], "TYPE: expected one of Pose2D"),
        (["topic", "pub", "x", "Pose2D", "1", "2"], "Pose2D.values: expected 3 values"),
        (
            ["topic", "pub", "x", "Pose2D", "1", "2", "3", "--covariance-diagonal", "1"],
            "--covariance-diagonal: Pose2D has 3 components (x, y, yaw), got 1 values",
        ),
        (["topic", "pub", "x", "Pose2D", "1", "2", "3", "--rate-hz", "0"], "--rate-hz"),
        (["topic", "pub", "x", "Pose2D", "1", "2", "3", "-n", "-1"], "--count: expected ≥ 0"),
    ]
    for argv, expected in cases:
        code, out, err = run(capsys, *argv, *base)
        assert code == 1 and out == "", argv
        last = err.strip().splitlines()[-1]
        assert last.startswith("vind: error: ") and expected in last, (argv, last)


def test_pub_without_a_directory_fails_and_says_nothing_was_published(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    argv = ["topic", "pub", "x", "Pose2D", "1", "2", "3", "-n", "3", "--wait-s", "0"]
    code, out, err = run(
        capsys, *argv, "--directory", f"tcp://127.0.0.1:{port}", "--timeout-s", "1"
    )
    assert code == 1 and "published" not in out
    last = err.strip().splitlines()[-1]
    assert last.startswith("vind: error: directory tcp://127.0.0.1:")
    assert "no answer within 1 s; nothing published" in last


@pytest.mark.parametrize(
    "command",
    [
        ["topic", "list"],
        ["doctor"],
        ["play", "x.mcap"],
        ["record", "-o", "x.mcap", "/t"],
        ["run", "config.yaml"],
    ],
)
def test_a_malformed_directory_endpoint_is_a_usage_error(
    command: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main([*command, "--directory", "notanendpoint"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert (
        "argument --directory: expected 'tcp://host:port', 'ipc://path' or 'inproc://name', "
        "got 'notanendpoint'" in err
    )
    assert "Traceback" not in err


def test_a_malformed_directory_from_the_environment_is_one_line(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("VIND_DIRECTORY", "foo")
    assert main(["topic", "list", "--timeout-s", "0.2"]) == 1
    err = capsys.readouterr().err
    assert err.endswith(
        "vind: error: $VIND_DIRECTORY: expected 'tcp://host:port', 'ipc://path' or "
        "'inproc://name', got 'foo'\n"
    )
