"""``vind record``, ``vind play`` and ``vind info`` against real processes: a directory, real
publishers and subscribers over tcp, the recorder as its own process stopped by SIGTERM and
killed by SIGKILL; and the whole workflow: a simulated system under ``vind run`` recorded with
``vind record``, then ``vind calibrate`` on that file recovers the simulated extrinsics and
delays; ``vind replay`` of a recording equals the replay of its messages to the bit."""

from __future__ import annotations

import math
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from ruamel.yaml import YAML

import vind.cli.main as main_module
from tests.support.procs import Proc, start_directory
from vind.interop import open_recording
from vind.interop.mcap_file import MCAP_MAGIC, RecordingFile, RecordingWriter, recording_info
from vind.msg import MessageKind, SensorMessage, encode, message_class, schema_of, sensor_message

pytest.importorskip("mcap", reason="the 'record' extra (mcap) is not installed")
pytestmark = pytest.mark.integration


@pytest.fixture
def directory() -> Any:
    proc, endpoint = start_directory()
    try:
        yield endpoint
    finally:
        proc.close()


def _recorder(endpoint: str, out: Path, *args: str) -> Proc:
    return Proc(
        ["record", *args, "-o", str(out), "--directory", endpoint, "--flush-s", "0.2"],
        module="vind",
    )


def _publisher(endpoint: str, *args: str) -> Proc:
    proc = Proc(["pub", "--name", "cam", "--topic", "pose", "--directory", endpoint, *args])
    proc.wait_for(lambda ln: ln.get("event") == "ready")
    return proc


def test_record_until_sigterm_keeps_every_message_and_its_origin(
    directory: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "rec.mcap"
    with _recorder(directory, out, "pose") as rec:
        with _publisher(directory, "--rate", "500") as pub:
            pub.stats_where(lambda ln: ln["subscribers"] >= 1)  # the recorder is connected
            first = pub.fresh_stats()["sent"]
            pub.stats_where(lambda ln: ln["sent"] >= first + 1000)
            rec.kill(signal.SIGTERM)
            assert rec.popen.wait(10) == 0, rec.stderr
            sent = pub.fresh_stats()["sent"]
        rec.wait_for(lambda ln: ln.get("text", "").startswith("wrote "), 5)
    f = RecordingFile(out)
    messages = list(f.messages())
    assert f.complete and not f.truncated
    seqs = [m.seq for m in messages]
    # from the first message it received, nothing is missing: contiguous sequence numbers
    assert len(messages) >= 1000 and seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    assert seqs[-1] < sent
    assert {(m.topic, m.type_name, m.publisher) for m in messages} == {
        ("pose", "vind.v1.Pose2D", "cam")
    }
    assert all(m.receive_ns > 1.6e18 for m in messages)  # wall-clock receive times
    info = recording_info(out)
    (channel,) = info.channels
    assert channel.lost == 0 and channel.seq_gaps == 0 and channel.messages == len(messages)
    assert info.recorder["written"] == {"pose": len(messages)}
    assert info.recorder.get("dropped", {}) == {}
    # vind info, as a user runs it
    assert main_module.main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "state:     complete" in text and "vind.v1.Pose2D" in text and " cam " in text


def test_a_recorder_killed_by_sigkill_leaves_a_readable_file(
    directory: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "killed.mcap"
    with _recorder(directory, out, "pose") as rec, _publisher(directory, "--rate", "1000") as pub:
        pub.stats_where(lambda ln: ln["subscribers"] >= 1)
        first = pub.fresh_stats()["sent"]
        pub.stats_where(lambda ln: ln["sent"] >= first + 2000)
        rec.kill(signal.SIGKILL)
        assert rec.popen.wait(10) == -signal.SIGKILL
    f = RecordingFile(out)
    messages = list(f.messages())
    assert not f.complete  # no summary, no footer: the recorder never closed it
    # everything up to the last flush (0.2 s) is there, each message whole and in order
    seqs = [m.seq for m in messages]
    assert len(messages) >= 1000 and seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    assert main_module.main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "INCOMPLETE" in text and f"messages:  {len(messages)}" in text
    rec_ = open_recording(out)  # what replay and calibrate read
    assert len(rec_.stream("pose#pose")) == len(messages)


def test_a_recorder_that_falls_behind_drops_and_counts(
    directory: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from vind.node import Node, NodeOptions
    from vind.node.recorder import Recorder, RecordOptions
    from vind.transport import DirectoryOptions

    opts = NodeOptions(directory=DirectoryOptions(endpoint=directory), status_period_s=0)
    out = tmp_path / "behind.mcap"
    recorder = Recorder(out, RecordOptions(topics=("pose",), queue_size=100, duration_s=0.5), opts)
    pub_node = Node("cam", opts)
    try:
        pub = pub_node.publisher("pose", MessageKind.POSE2D)
        recorder.start()  # receiving, but nobody writes yet: the writer is "behind"
        pub_node.spin_until(lambda: pub.subscriber_count() > 0, timeout_s=10)
        m = sensor_message(MessageKind.POSE2D, 1, [1.0, 2.0, 0.1], np.eye(3) * 0.01)
        for _ in range(1000):
            pub.publish(m)
        (sub,) = recorder.node.subscriptions
        deadline = time.monotonic() + 10
        while sub.stats.messages < 1000 and time.monotonic() < deadline:
            pub_node.spin_once(0.01)
        assert sub.stats.messages == 1000
        summary = recorder.run()
    finally:
        pub_node.close()
    assert summary.written == {"pose": 100} and summary.dropped == {"pose": 900}
    assert summary.lost == {}
    info = recording_info(out)
    assert info.messages == 100 and info.recorder["dropped"] == {"pose": 900}
    assert main_module.main(["info", str(out)]) == 0
    assert "recorder: 900 dropped (fell behind)" in capsys.readouterr().out


# --- vind play ----------------------------------------------------------------------------------

#: receive-time offsets of the recorded messages [s]: irregular, so the timing is visible
_OFFSETS_S = (0.0, 0.05, 0.30, 0.40, 0.80, 0.85, 0.90, 1.40, 1.60, 2.00)


def _pose(i: int) -> SensorMessage:
    return sensor_message(
        MessageKind.POSE2D,
        1_000_000_000 * (i + 1),
        [float(i), 2.0, 0.1],
        np.eye(3) * 0.01,
        frame_id="odom",
        source_id="cam",
    )


def _gyro(i: int) -> SensorMessage:
    return sensor_message(
        MessageKind.TWIST3D, 1_000_000_000 * (i + 1) + 5, [0, 0, 0, 0.1, 0.2, float(i)], np.eye(6)
    )


def _play_file(path: Path) -> None:
    t0 = 1_750_000_000_000_000_000
    with RecordingWriter(path) as w:
        pose = w.channel(
            "pose", "vind.v1.Pose2D", schema_of(message_class("vind.v1.Pose2D")), "cam", 3
        )
        gyro = w.channel(
            "imu/gyro", "vind.v1.Twist3D", schema_of(message_class("vind.v1.Twist3D")), "imu", 4
        )
        for i, dt in enumerate(_OFFSETS_S):
            # seqs as recorded from a publisher that had sent 100 before the recording
            w.write(pose, encode(_pose(i), 100 + i), seq=100 + i, receive_ns=t0 + round(dt * 1e9))
            if i % 3 == 0:
                w.write(gyro, encode(_gyro(i), i), seq=i, receive_ns=t0 + round(dt * 1e9) + 1000)


def _play_and_receive(
    directory: str, path: Path, expected: dict[str, int], *args: str
) -> dict[str, list[tuple[float, Any]]]:
    """``vind play`` in its own process; a subscriber node here receives what it sends."""
    from vind.node import Node, NodeOptions
    from vind.transport import DirectoryOptions

    got: dict[str, list[tuple[float, Any]]] = {"pose": [], "imu/gyro": []}
    node = Node(
        "listener",
        NodeOptions(directory=DirectoryOptions(endpoint=directory), status_period_s=0),
    )
    try:

        def sink(topic: str) -> Callable[[Any], None]:
            return lambda m: got[topic].append((time.monotonic(), m))

        for topic, kind in (("pose", MessageKind.POSE2D), ("imu/gyro", MessageKind.TWIST3D)):
            node.subscribe(topic, sink(topic), kind)
        node.start()
        play = subprocess.run(
            [
                *(sys.executable, "-m", "vind", "play", str(path)),
                *("--directory", directory, "--wait-s", "10", *args),
            ],
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        assert play.returncode == 0, play.stderr
        deadline = time.monotonic() + 5
        while any(len(got[t]) < n for t, n in expected.items()) and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        node.close()
    assert {t: len(v) for t, v in got.items()} == {"pose": 0, "imu/gyro": 0, **expected}
    return got


def _intervals(arrivals: list[tuple[float, Any]]) -> np.ndarray:
    return np.diff([t for t, _ in arrivals])


def test_play_republishes_with_the_original_timing(directory: str, tmp_path: Path) -> None:
    path = tmp_path / "play.mcap"
    _play_file(path)
    got = _play_and_receive(directory, path, {"pose": 10, "imu/gyro": 4})
    # the original timing: each interval as recorded (tolerance: a loaded 2-core machine)
    recorded = np.diff(_OFFSETS_S)
    np.testing.assert_allclose(_intervals(got["pose"]), recorded, atol=0.04)
    # the data as recorded, stamps included; header.seq is the player's own
    for i, (_, m) in enumerate(got["pose"]):
        assert m.equals(_pose(i).with_seq(i))
    assert [m.values[5] for _, m in got["imu/gyro"]] == [0.0, 3.0, 6.0, 9.0]
    # the IMU messages arrive between the poses they were recorded between
    first_gyro = got["imu/gyro"][1][0]
    assert got["pose"][3][0] <= first_gyro + 0.02 and first_gyro <= got["pose"][4][0] + 0.02


def test_play_rate_start_and_topics(directory: str, tmp_path: Path) -> None:
    path = tmp_path / "play.mcap"
    _play_file(path)
    got = _play_and_receive(
        directory, path, {"pose": 6}, "--rate", "2", "--start-s", "0.8", "--topics", "pose"
    )
    # from 0.8 s on: the poses recorded at 0.80, 0.85, 0.90, 1.40, 1.60 and 2.00 s
    assert [m.values[0] for _, m in got["pose"]] == [4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
    # at twice the speed: each interval halved
    recorded = np.diff(_OFFSETS_S[4:]) / 2
    np.testing.assert_allclose(_intervals(got["pose"]), recorded, atol=0.04)


def test_play_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "play.mcap"
    _play_file(path)
    nowhere = ["--directory", "tcp://127.0.0.1:9"]  # never reached: the mistake is found first
    text = tmp_path / "notes.mcap"
    text.write_text("not a recording", encoding="utf-8")
    for args, message in (
        (["play", str(path), "--start-s", "5", *nowhere], "is past the end"),
        (["play", str(path), "--topics", "nope", *nowhere], "no messages of nope"),
        (["play", str(path), "--rate", "0", *nowhere], "--rate: expected a positive factor"),
        (["play", str(tmp_path / "none.mcap"), *nowhere], "no such file"),
        (["info", str(tmp_path / "none.mcap")], "no such file"),
        (["info", str(text)], "not an MCAP file"),
        (["record", "-o", str(tmp_path / "x.mcap"), *nowhere], "name the topics to record"),
        (["record", "pose", "-o", str(tmp_path / "x.txt"), *nowhere], "expected a .mcap file"),
        # no directory there: one line, not a node waiting for ever
        (
            ["record", "pose", "-o", str(tmp_path / "x.mcap"), *nowhere, "--timeout-s", "0.4"],
            "no answer within 0.4 s",
        ),
        (["play", str(path), *nowhere, "--timeout-s", "0.4"], "no answer within 0.4 s"),
    ):
        assert main_module.main(args) == 1, args
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, (args, err)


# --- live → recorded → calibrated --------------------------------------------------------------

RUN_CONFIG = """\
version: 1
system: {name: record-calibrate}
directory: {endpoint: "tcp://127.0.0.1:%(port)d", ttl_s: 2.0, refresh_s: 0.5}
topology:
  sensors:
    imu: {message: imu}
    pose_a: {message: Pose3D}
    pose_b: {message: Pose3D}
parameters:
  sensors:
    imu:
      rate_hz: 200
      driver: {kind: sim, options: {scenario: calibration_imu_two_pose, duration_s: %(dur)s}}
      imu: {gyro_noise_density: 1.7e-4, accel_noise_density: 5.9e-4}
    pose_a:
      rate_hz: 100
      driver: {kind: sim, options: {scenario: calibration_imu_two_pose, duration_s: %(dur)s}}
      noise: {diagonal: [1.0e-6, 1.0e-6, 1.0e-6, 4.0e-6, 4.0e-6, 4.0e-6]}
    pose_b:
      rate_hz: 100
      driver: {kind: sim, options: {scenario: calibration_imu_two_pose, duration_s: %(dur)s}}
      noise: {diagonal: [4.0e-6, 4.0e-6, 4.0e-6, 1.6e-5, 1.6e-5, 1.6e-5]}
"""

CALIBRATION = """\
version: 1
reference: imu
sensors:
  imu:
    modality: imu
    noise: {gyro_noise_density: 1.7e-4, accel_noise_density: 5.9e-4}
  pose_a:
    modality: pose3d
    noise: {std: [0.001, 0.001, 0.001, 0.002, 0.002, 0.002]}
    estimate: [rotation, translation, time_offset]
    initial: {time_offset_s: 0.0, time_offset_search_s: 0.5}
  pose_b:
    modality: pose3d
    noise: {std: [0.002, 0.002, 0.002, 0.004, 0.004, 0.004]}
    estimate: [rotation, translation, time_offset]
    initial: {time_offset_s: 0.0, time_offset_search_s: 0.5}
options:
  knot_spacings_s: [0.1, 0.05]
"""

#: The calibration core's tolerances on this scenario (tests/unit/calibration/test_pipeline.py,
#: tests/unit/cli/test_cmd_calibrate.py).
MAX_DELAY_ERR_S = 0.5e-3
MAX_TRANSLATION_ERR_M = 3e-3
MAX_ROTATION_ERR_DEG = 0.1


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.slow
@pytest.mark.xdist_group("calibration")
def test_live_system_recorded_then_calibrated(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from vind.geometry import matrix_from_quat, so3_log
    from vind.sim import calibration_imu_two_pose, simulate

    port = _free_port()
    endpoint = f"tcp://127.0.0.1:{port}"
    config = tmp_path / "run.yaml"
    # the simulated run is longer than the test records: each sensor process starts, simulates
    # and then publishes from where the shared wall-clock start has got to, so on a loaded
    # machine the first seconds are skipped; recording stops once every sensor has given 12 s
    config.write_text(RUN_CONFIG % {"port": port, "dur": 150}, encoding="utf-8")
    out = tmp_path / "live.mcap"
    need = {"imu/gyro": 200 * 12, "imu/accel": 200 * 12, "pose_a": 100 * 12, "pose_b": 100 * 12}
    run = Proc(["run", str(config), "--quiet", "--log-dir", str(tmp_path / "logs")], module="vind")
    with run, _recorder(endpoint, out, "--all", "--timeout-s", "10") as rec:
        deadline = time.monotonic() + 130
        counts: dict[str, int] = {}
        while any(counts.get(t, 0) < n for t, n in need.items()):
            assert time.monotonic() < deadline, f"recorded {counts}; vind run: {run.stderr[-5:]}"
            assert run.popen.poll() is None, run.stderr[-5:]
            assert rec.popen.poll() is None, rec.stderr[-5:]
            time.sleep(2.0)
            # read while it is written: up to the last finished chunk (the header is written
            # at once, but the file exists a moment before it)
            if out.exists() and out.stat().st_size >= len(MCAP_MAGIC):
                counts = {row[0]: row[2] for row in recording_info(out).topics()}
        rec.kill(signal.SIGTERM)
        assert rec.popen.wait(20) == 0, rec.stderr
        run.stop(20.0)
    info = recording_info(out)
    topics = {t[0]: t for t in info.topics()}
    assert set(topics) == set(need), topics
    assert all(row[4] == 0 for row in topics.values())  # nothing lost
    calib = tmp_path / "calib.yaml"
    calib.write_text(CALIBRATION, encoding="utf-8")
    result = tmp_path / "out" / "result.yaml"
    code = main_module.main(["calibrate", str(calib), str(out), "--output", str(result)])
    assert code == 0, capsys.readouterr().err
    sensors = YAML(typ="safe").load(result.read_text(encoding="utf-8"))["parameters"]["sensors"]
    truth = simulate(calibration_imu_two_pose(1.0), seed=0).sensors
    for name in ("pose_a", "pose_b"):
        entry = sensors[name]
        d_tau = abs(entry["time_offset_s"] - truth[name].time_offset_s)
        t = np.array(entry["extrinsic"]["translation"])
        d_t = float(np.linalg.norm(t - np.array(truth[name].mounting.translation_m)))
        R = matrix_from_quat(truth[name].mounting.rotation_wxyz)
        dR = so3_log(R.T @ matrix_from_quat(entry["extrinsic"]["rotation_wxyz"]))
        d_R = math.degrees(float(np.linalg.norm(dR)))
        assert d_tau < MAX_DELAY_ERR_S, (name, d_tau)
        assert d_t < MAX_TRANSLATION_ERR_M, (name, d_t)
        assert d_R < MAX_ROTATION_ERR_DEG, (name, d_R)


@pytest.mark.slow
def test_replay_of_a_recording_equals_the_replay_of_its_messages(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``vind replay`` reads the file through the reader registry: the filter's states are the
    bits it computes from the same messages in memory."""
    from vind.apps.demo import config_dir, to_recording
    from vind.apps.replay import replay
    from vind.config import load_config
    from vind.sim.recording import simulate
    from vind.sim.scenarios import pioneer_paper_scenario

    sim = simulate(pioneer_paper_scenario(6.0), seed=2)
    path = tmp_path / "pioneer.mcap"
    parts = {MessageKind.TWIST3D: "/gyro", MessageKind.ACCEL3D: "/accel"}
    with RecordingWriter(path) as w:
        for name, messages in sim.streams.items():
            for i, m in enumerate(messages):
                topic = name + parts.get(m.kind, "")
                type_name = f"vind.v1.{m.kind.value}"
                c = w.channel(topic, type_name, schema_of(message_class(type_name)), name, 1)
                w.write(c, encode(m, i), seq=i, receive_ns=m.stamp_ns + 1_000_000)
    cfg_path = config_dir() / "xsens_hexamite.yaml"
    cfg = load_config(cfg_path)
    direct = replay(cfg, to_recording(sim)).tracks["ekf"]
    recorded = replay(cfg, open_recording(path)).tracks["ekf"]
    assert len(direct.stamps_ns) > 10
    np.testing.assert_array_equal(recorded.stamps_ns, direct.stamps_ns)
    np.testing.assert_array_equal(recorded.states, direct.states)
    np.testing.assert_array_equal(recorded.covariances, direct.covariances)
    out = tmp_path / "out"
    assert main_module.main(["replay", str(cfg_path), str(path), "-o", str(out)]) == 0
    assert (out / "ekf.tum").stat().st_size > 0, capsys.readouterr().err
