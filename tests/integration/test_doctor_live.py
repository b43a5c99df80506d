"""vind doctor on a running system: each live check sees the mistake planted in a real system
(a directory and nodes over tcp loopback in this process, or real processes for CURVE and the
command line) and names exactly that one; a healthy system gives no finding."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import zmq
import zmq.auth

from tests.support.procs import Proc, start_directory
from vind.apps.doctor import format_findings
from vind.apps.doctor_live import watch
from vind.config import load_config
from vind.msg import (
    FilterDiagnostics,
    MessageKind,
    NodeStatus,
    SensorDiagnostics,
    encode,
    sensor_message,
)
from vind.node import InprocSystem
from vind.node.clock import WallClock
from vind.node.status import HEALTH_ERROR
from vind.transport import DirectoryClient, TransportOptions, generate_keys
from vind.transport.inspection import ToolSession
from vind.transport.options import STATUS_TOPIC

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]

ROOT = Path(__file__).resolve().parents[2]
RATE_HZ = 50.0
WATCH_S = 2.5

CONFIG = """\
version: 1
system: {name: doctor-live}
topology:
  sensors:
    gps: {message: Pose2D, consumers: {ekf: measurement}}
  filters:
    ekf: {}
parameters:
  sensors:
    gps:
      rate_hz: %(rate)s
      driver: {kind: external}
      mask: [x, y]
      noise: {diagonal: [0.25, 0.25]}
  filters:
    ekf:
      motion_model: cv2d
      process_noise: {scalar_identity: 0.01}
"""


class _AheadClock(WallClock):
    """The wall clock of a host whose clock runs 2 s ahead."""

    def now_ns(self) -> int:
        return time.time_ns() + 2_000_000_000


class System:
    """``gps`` publishes Pose2D on ``gps`` at 50 Hz, stamped with the wall clock, from a thread;
    ``ekf`` subscribes to it. ``plant`` names the one mistake put in."""

    def __init__(self, plant: str = "") -> None:
        transport = TransportOptions(
            reconnect_ivl_s=0.05,
            reconnect_ivl_max_s=0.2,
            heartbeat_ivl_s=0.2,
            heartbeat_timeout_s=0.6,
            heartbeat_ttl_s=0.6,
        )
        self.system = InprocSystem(
            kind="tcp", ttl_s=1.5, refresh_s=0.2, status_period_s=0.3, transport=transport
        )
        self.plant = plant
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        try:
            gps = self.system.node("gps", clock=_AheadClock() if plant == "status-clock" else None)
            self.ekf = self.system.node("ekf")
            self.pub = gps.publisher("gps", MessageKind.POSE2D)
            self.ekf.subscribe("gps", lambda _m: None, MessageKind.POSE2D)
            if plant in ("filter-clock", "missing"):
                self.diag = self.ekf.publisher("ekf/diagnostics", FilterDiagnostics)
            if plant == "spoof":
                # a node without a status of its own sends statuses naming ekf, in ERROR
                liar = self.system.node(
                    "liar", options=dataclasses.replace(self.system.options, status_period_s=0)
                )
                self.spoof = liar.publisher(STATUS_TOPIC, NodeStatus)
            self.system.start()
            self.endpoint = self.system.directory.endpoint
            self._spawn(self._publish)
            if plant == "restart":
                self._spawn(self._restarting)
            with DirectoryClient(self.endpoint) as client:
                deadline = time.monotonic() + 20.0
                while True:
                    nodes = {n.name: n for n in client.list_nodes()}
                    if {"gps", "ekf"} <= nodes.keys() and nodes["ekf"].subscriptions:
                        break
                    if time.monotonic() > deadline:
                        raise AssertionError(f"system not registered: {sorted(nodes)}")
                    time.sleep(0.02)
        except BaseException:
            self.close()
            raise

    def _spawn(self, target: Callable[[], None]) -> None:
        t = threading.Thread(target=target, daemon=True)
        t.start()
        self._threads.append(t)

    def _publish(self) -> None:
        plant = self.plant
        cov = np.diag([0.25, 0.25, 0.01])
        if plant == "covariance":
            cov = np.diag([0.0, 0.25, 0.01])
        seq = k = 0
        stamp = 0
        next_t = time.monotonic()
        while not self._stop.is_set():
            if not (plant == "stamps" and k % 10 == 5):
                stamp = time.time_ns()  # else the previous stamp once more
            if plant == "future":
                stamp = time.time_ns() + 500_000_000
            m = sensor_message(MessageKind.POSE2D, stamp, [1.0, 2.0, 0.5], cov, frame_id="odom")
            if plant != "silent":  # a driver whose data ended: registered, publishing nothing
                self.pub.publish_payload(encode(m, seq), seq)
            seq += 1
            if plant == "lost" and k % 10 == 9:
                seq += 1
            if plant == "spoof" and k % 5 == 0:
                self.spoof.publish_raw(
                    NodeStatus(node="ekf", health=HEALTH_ERROR, last_error="ekf is broken (lie)")
                )
            if plant == "health" and k % 5 == 0:
                self.ekf.set_error("gps: decoder: field x: not a number")
            if plant == "filter-clock" and k % 10 == 0:
                self.diag.publish_raw(
                    FilterDiagnostics(
                        filter="ekf",
                        sensors=[
                            SensorDiagnostics(
                                sensor="gps",
                                stream="gps",
                                role="measurement",
                                refused={"future": k + 1},
                                clock_ahead_s=1.5,
                            )
                        ],
                    )
                )
            if plant == "missing" and k % 10 == 0:
                self.diag.publish_raw(
                    FilterDiagnostics(
                        filter="ekf",
                        sensors=[
                            SensorDiagnostics(
                                sensor="gps", stream="gps", role="measurement", missing=True
                            )
                        ],
                    )
                )
            k += 1
            next_t += 1.0 / RATE_HZ
            self._stop.wait(max(0.0, next_t - time.monotonic()))

    def _restarting(self) -> None:
        """``odom`` starts, stops and starts again (a new instance of the same name)."""
        for _ in range(4):
            node = self.system.node("odom")
            node.start()
            if self._stop.wait(1.5):
                return
            node.close()

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(5.0)
        self.system.close()


@pytest.fixture
def running() -> Iterator[Callable[[str], System]]:
    made: list[System] = []

    def make(plant: str) -> System:
        made.append(System(plant))
        return made[-1]

    try:
        yield make
    finally:
        for s in made:
            s.close()


def _doctor(
    endpoint: str, config: object = None, watch_s: float = WATCH_S
) -> tuple[list[tuple[str, str]], str]:
    """(check, stream) of the findings, sorted, and the report."""
    with ToolSession(endpoint) as session:
        found = watch(session, watch_s, config)
    text = format_findings(found)
    assert all(f"[{f.check}] {f.stream}: " in text and f.fix in text for f in found)
    return sorted({(f.check, f.stream) for f in found}), text


def _config(tmp_path: Path, rate: float) -> object:
    path = tmp_path / "doctor.yaml"
    path.write_text(CONFIG % {"rate": rate}, encoding="utf-8")
    return load_config(path)


def test_a_healthy_system_has_no_finding(running: Callable[[str], System], tmp_path: Path) -> None:
    s = running("")
    got, text = _doctor(s.endpoint, _config(tmp_path, RATE_HZ))
    assert got == [], text


@pytest.mark.parametrize(
    ("plant", "found"),
    [
        ("stamps", [("stamps", "gps")]),
        ("future", [("clock", "gps")]),
        ("covariance", [("covariance", "gps")]),
        ("lost", [("lost", "ekf <- gps"), ("lost", "gps")]),
        ("health", [("health", "ekf")]),
        ("restart", [("health", "odom")]),
        ("status-clock", [("clock", "gps")]),
        ("filter-clock", [("clock", "ekf <- gps")]),
        ("missing", [("missing", "ekf <- gps")]),
        # statuses naming another node are refused: nothing about ekf, and the liar is named
        # for sending no status of its own
        ("spoof", [("health", "liar")]),
    ],
)
def test_a_planted_mistake_is_named(
    running: Callable[[str], System], plant: str, found: list[tuple[str, str]]
) -> None:
    s = running(plant)
    # a restart is seen when the tap reads a status of two instances: watch both lives
    got, text = _doctor(s.endpoint, watch_s=4.0 if plant == "restart" else WATCH_S)
    assert got == found, text


def test_a_rate_other_than_the_configured_one(
    running: Callable[[str], System], tmp_path: Path
) -> None:
    s = running("")
    got, text = _doctor(s.endpoint, _config(tmp_path, 10))
    assert got == [("rate", "gps")], text


def test_a_registered_sensor_that_publishes_nothing(
    running: Callable[[str], System], tmp_path: Path
) -> None:
    s = running("silent")
    got, text = _doctor(s.endpoint, _config(tmp_path, RATE_HZ))
    assert got == [("rate", "gps")], text
    assert "0 messages in" in text and "the sensor is silent" in text


# --- the command line: no directory, a port held by another program, CURVE refusals -----------


def _vind(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "vind", *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_no_directory_is_one_finding_not_a_traceback() -> None:
    endpoint = f"tcp://127.0.0.1:{_free_port()}"
    r = _vind("doctor", "--directory", endpoint, "--timeout-s", "1")
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert r.stdout.splitlines()[:2] == [
        "vind doctor: 1 problem",
        f"[directory] {endpoint}: no directory answers here, and nothing on this host listens "
        f"on port {endpoint.rsplit(':', 1)[1]}",
    ]
    assert "fix: start the system (vind run CONFIG)" in r.stdout


def test_a_port_held_by_another_program_names_it() -> None:
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        endpoint = f"tcp://127.0.0.1:{port}"
        r = _vind("doctor", "--directory", endpoint, "--timeout-s", "1")
    assert r.returncode == 1, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == "vind doctor: 1 problem"
    assert re.match(
        # the holder is this test's process (a pytest-xdist worker runs as ``python -c ...``)
        rf"\[directory\] {re.escape(endpoint)}: port {port} is held by pid {os.getpid()} \(",
        lines[1],
    ), r.stdout
    assert "does not answer as a Vind directory" in lines[1]


@pytest.fixture(scope="module")
def keys(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("keys")
    for name in ("directory", "cam", "tool", "ekf"):
        generate_keys(d, name)
    return d


def _rogue(
    endpoint: str, server_key: bytes, stop: threading.Event, pair: tuple[bytes, bytes] | None
) -> None:
    """A peer knocking at ``endpoint`` with the key ``pair`` (None: one the keys folder does not
    hold)."""
    ctx = zmq.Context()
    try:
        public, secret = pair or zmq.curve_keypair()
        sock = ctx.socket(zmq.SUB)
        sock.setsockopt(zmq.CURVE_SERVERKEY, server_key)
        sock.setsockopt(zmq.CURVE_PUBLICKEY, public)
        sock.setsockopt(zmq.CURVE_SECRETKEY, secret)
        sock.setsockopt(zmq.RECONNECT_IVL, 50)
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.SUBSCRIBE, b"")
        sock.connect(endpoint)
        stop.wait(30)
        sock.close(0)
    finally:
        ctx.destroy(linger=0)


@pytest.mark.parametrize(
    ("rogue", "named"),
    [
        ("unknown", r"\[curve\] cam: node cam refused \d+ connections? from unknown keys"),
        (
            "unlisted",
            r"\[curve\] cam: node cam refused \d+ connections? from nodes its allow list "
            "leaves out",
        ),
    ],
)
def test_curve_refusals_are_named(keys: Path, rogue: str, named: str) -> None:
    directory, endpoint = start_directory(extra=["--secure", "--keys-dir", str(keys)])
    stop = threading.Event()
    args = ["--directory", endpoint, "--keys-dir", str(keys)]
    # "unlisted": cam admits only the doctor (as "ekf"); the rogue holds the known key "tool"
    allow = ["--allow-subscribers", "ekf"] if rogue == "unlisted" else []
    tool = "ekf" if rogue == "unlisted" else "tool"
    pair = None
    if rogue == "unlisted":
        pair = zmq.auth.load_certificate(keys / "tool.key_secret")
        assert pair[1] is not None
    try:
        with Proc(["pub", "--name", "cam", "--rate", "50", "--stamp-now", *args, *allow]) as cam:
            ready = cam.wait_for(lambda ln: ln["event"] == "ready")
            server_key = zmq.auth.load_certificate(keys / "cam.key")[0]
            knock = threading.Thread(
                target=_rogue,
                args=(ready["endpoint"], server_key, stop, pair),
                daemon=True,
            )
            knock.start()
            r = _vind("doctor", *args, "--key-name", tool, "--duration-s", str(WATCH_S))
            assert r.returncode == 1, r.stdout + r.stderr
            lines = r.stdout.splitlines()
            assert lines[:1] == ["vind doctor: 1 problem"], r.stdout + r.stderr
            assert re.fullmatch(named, lines[1]), r.stdout
            info = _vind("node", "info", "cam", *args, "--key-name", tool, "--json")
            assert info.returncode == 0, info.stderr
            reason = "curve: unknown key" if rogue == "unknown" else "curve: not in allow list"
            assert json.loads(info.stdout)["rejected_by_reason"][reason] > 0
    finally:
        stop.set()
        directory.close()


def test_a_node_that_refuses_the_doctor_itself_is_named(keys: Path) -> None:
    directory, endpoint = start_directory(extra=["--secure", "--keys-dir", str(keys)])
    args = ["--directory", endpoint, "--keys-dir", str(keys)]
    try:
        only_ekf = ["--allow-subscribers", "ekf"]
        with Proc(["pub", "--name", "cam", "--rate", "50", "--stamp-now", *args, *only_ekf]) as cam:
            cam.wait_for(lambda ln: ln["event"] == "ready")
            r = _vind("doctor", *args, "--key-name", "tool", "--duration-s", str(WATCH_S))
            assert r.returncode == 1, r.stdout + r.stderr
            lines = r.stdout.splitlines()
            assert lines[:1] == ["vind doctor: 1 problem"], r.stdout + r.stderr
            assert re.fullmatch(
                r"\[health\] cam: registered, but no NodeStatus arrived in \d+\.\d s", lines[1]
            ), r.stdout
            assert "refuses this tool's key (--key-name)" in lines[2]
    finally:
        directory.close()


def test_a_secure_directory_asked_in_plain_mode_is_named(keys: Path) -> None:
    directory, endpoint = start_directory(extra=["--secure", "--keys-dir", str(keys)])
    try:
        r = _vind("doctor", "--directory", endpoint, "--timeout-s", "1")
    finally:
        directory.close()
    assert r.returncode == 1, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == "vind doctor: 1 problem", r.stdout
    assert re.fullmatch(
        rf"\[directory\] {re.escape(endpoint)}: pid \d+ \(.* -m vind directory .*\) holds port "
        r"\d+ but does not answer a plain request: a secure directory\?",
        lines[1],
    ), r.stdout
    assert "fix: give the keys folder (--keys-dir" in lines[2]


def test_a_healthy_secure_system_has_no_finding(keys: Path) -> None:
    directory, endpoint = start_directory(extra=["--secure", "--keys-dir", str(keys)])
    args = ["--directory", endpoint, "--keys-dir", str(keys), "--key-name", "tool"]
    try:
        with Proc(["pub", "--name", "cam", "--rate", "50", "--stamp-now", *args[:4]]) as cam:
            cam.wait_for(lambda ln: ln["event"] == "ready")
            r = _vind("doctor", *args, "--duration-s", str(WATCH_S))
            assert (r.returncode, r.stdout.strip()) == (0, "vind doctor: no problems found"), (
                r.stdout + r.stderr
            )
    finally:
        directory.close()


# --- a whole system under vind run -------------------------------------------------------------


@pytest.mark.xdist_group("vind-run")
@pytest.mark.timeout(300)
def test_vind_run_is_healthy_and_a_wrong_rate_in_its_configuration_is_named(
    tmp_path: Path,
) -> None:
    from tests.integration._live import live_run

    with live_run(tmp_path, wait_topics=("ekf", "hexamite", "xsens/gyro")) as endpoint:
        cfg = tmp_path / "live.yaml"
        good = _vind("doctor", str(cfg), "--directory", endpoint)
        assert (good.returncode, good.stdout.strip()) == (0, "vind doctor: no problems found"), (
            good.stdout + good.stderr
        )
        wrong = tmp_path / "wrong_rate.yaml"
        text = cfg.read_text(encoding="utf-8")
        assert text.count("rate_hz: 10\n") == 1
        wrong.write_text(text.replace("rate_hz: 10\n", "rate_hz: 25\n"), encoding="utf-8")
        bad = _vind("doctor", str(wrong), "--directory", endpoint)
        assert bad.returncode == 1, bad.stdout + bad.stderr
        lines = bad.stdout.splitlines()
        assert lines[0] == "vind doctor: 1 problem", bad.stdout
        assert re.fullmatch(
            r"\[rate\] hexamite: \d+\.\d Hz, but sensors.hexamite.rate_hz is 25", lines[1]
        ), bad.stdout
