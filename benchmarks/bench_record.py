"""``vind record`` throughput and CPU share, and its MCAP writer against mcap-protobuf-support.

**Live.** Three processes over tcp loopback, as a user runs them: ``vind directory``; a
publisher node (this file with ``--publisher``) sending an IMU (``imu/gyro`` Twist3D and
``imu/accel`` Accel3D at ``imu_hz`` each) and a pose sensor (``pose`` Pose3D at ``pose_hz``),
stamped with the wall clock (paced in 1 ms ticks: past a few thousand messages/s the Python
publisher, not the recorder, may set the offered rate); and ``vind record TOPICS -o
FILE.mcap`` as its own process. The publisher waits until the recorder is connected to all
three topics, sends for ``duration_s`` and reports what it sent per topic. Figures per load
(the base system, 1 kHz IMU + 100 Hz pose = 2100 messages/s, and multiples of it):

* messages/s offered (sent over the sending window) and recorded (over the span of the
  recorder's receive times), and ``lost`` = sent − recorded (0 = recorded without loss; the
  publisher's sockets linger until what is queued is delivered);
* the recorder's CPU share over the sending window [% of one core], from its
  ``/proc/<pid>/stat`` user + system ticks;
* the recorder's own account (dropped because it fell behind; sequence gaps it saw);
* the 1-minute load average when the run started (the machine is shared: a loaded machine
  gives the recorder less than a core).

**Writer alone** (one process, best of ``repeats``): :class:`~vind.interop.mcap_file
.RecordingWriter` writing received payloads (what the recorder does) against
``mcap_protobuf.writer.Writer.write_message``, the writer a Python user would reach for
(protobuf objects in, schema from the class), on the same 21 000 messages (IMU and pose
interleaved, zstd chunks of 1 MiB both); ratio = Vind / mcap-protobuf-support messages/s.

Run: ``.venv/bin/python benchmarks/bench_record.py`` (or ``python -m benchmarks record``).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from vind.interop.mcap_file import RecordingWriter, recording_info
from vind.msg import MessageKind, encode, message_class, schema_of, sensor_message

BASE_IMU_HZ = 1000.0
BASE_POSE_HZ = 100.0
TOPICS = ("imu/gyro", "imu/accel", "pose")
_TICK = os.sysconf("SC_CLK_TCK")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / _TICK  # utime, stime


def _messages(n: int) -> list[tuple[str, Any]]:
    """IMU gyro, accel and (every tenth) pose messages, as the live system sends them."""
    out: list[tuple[str, Any]] = []
    t0 = time.time_ns()
    for i in range(n):
        t = t0 + i * 1_000_000
        gyro = [0, 0, 0, 0.01 * i, 0.2, -0.1]
        m = sensor_message(
            MessageKind.TWIST3D, t, gyro, np.eye(6) * 1e-5, frame_id="imu", source_id="imu"
        )
        out.append(("imu/gyro", m))
        accel = [0, 0, 0, 0.1, 0.2, 9.81]
        m = sensor_message(
            MessageKind.ACCEL3D, t, accel, np.eye(6) * 1e-3, frame_id="imu", source_id="imu"
        )
        out.append(("imu/accel", m))
        if i % 10 == 0:
            c, s = np.cos(1e-3 * i), np.sin(1e-3 * i)
            pose = [0.001 * i, 2.0, 1.0, c, 0, 0, s]
            m = sensor_message(
                MessageKind.POSE3D, t, pose, np.eye(6) * 1e-6, frame_id="world", source_id="mocap"
            )
            out.append(("pose", m))
    return out


# --- the publisher process ----------------------------------------------------------------------


def _publish(ns: argparse.Namespace) -> int:
    from vind.node import Node, NodeOptions
    from vind.transport import DirectoryOptions, TransportOptions

    # a long linger: closing waits until what is queued for a slow recorder is delivered, so
    # the tail a recorder is behind by is not discarded and counted as lost
    opts = NodeOptions(
        directory=DirectoryOptions(endpoint=ns.directory), transport=TransportOptions(linger_s=60)
    )
    node = Node("bench-imu", opts)
    kinds = (MessageKind.TWIST3D, MessageKind.ACCEL3D, MessageKind.POSE3D)
    pubs = {t: node.publisher(t, k, hwm=100_000) for t, k in zip(TOPICS, kinds, strict=True)}
    node.spin_until(lambda: all(p.subscriber_count() > 0 for p in pubs.values()), timeout_s=30)
    node.start()
    print(json.dumps({"event": "start"}), flush=True)
    template = dict(_messages(1))
    sent = dict.fromkeys(TOPICS, 0)
    # 1 ms ticks; each tick sends the messages due by then (the pose once every 1/pose_hz)
    imu_period, pose_period = 1.0 / ns.imu_hz, 1.0 / ns.pose_hz
    start = time.monotonic()
    imu_due = pose_due = 0.0
    while (now := time.monotonic() - start) < ns.duration_s:
        while imu_due <= now:
            stamp = time.time_ns()
            for topic in ("imu/gyro", "imu/accel"):
                m = template[topic]
                pubs[topic].publish(m.shifted(stamp - m.stamp_ns))
                sent[topic] += 1
            imu_due += imu_period
        while pose_due <= now:
            m = template["pose"]
            pubs["pose"].publish(m.shifted(time.time_ns() - m.stamp_ns))
            sent["pose"] += 1
            pose_due += pose_period
        time.sleep(max(0.0, min(imu_due, pose_due) - (time.monotonic() - start)))
    elapsed = time.monotonic() - start
    print(json.dumps({"event": "end", "sent": sent, "elapsed_s": elapsed}), flush=True)
    time.sleep(0.5)  # the last messages leave before the sockets close
    node.close()
    return 0


# --- one live run -------------------------------------------------------------------------------


def _live(scale: float, duration_s: float, folder: Path) -> dict[str, float]:
    port = _free_port()
    endpoint = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    out = folder / f"rec-{scale:g}.mcap"
    directory = subprocess.Popen(
        [sys.executable, "-m", "vind", "directory", "--endpoint", endpoint],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    procs: list[subprocess.Popen[str]] = [directory]
    load = os.getloadavg()[0]
    try:
        time.sleep(1.0)
        recorder = subprocess.Popen(
            [
                *(sys.executable, "-m", "vind", "record", *TOPICS),
                *("-o", str(out), "-q", "--directory", endpoint),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        procs.append(recorder)
        publisher = subprocess.Popen(
            [
                *(sys.executable, __file__, "--publisher", "--directory", endpoint),
                *("--imu-hz", str(BASE_IMU_HZ * scale), "--pose-hz", str(BASE_POSE_HZ * scale)),
                *("--duration-s", str(duration_s)),
            ],
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        procs.append(publisher)
        # the recorder's CPU over the sending window (the publisher says when it starts, once
        # the recorder is connected, and when it ends)
        assert publisher.stdout is not None
        json.loads(publisher.stdout.readline())
        cpu0, wall0 = _cpu_s(recorder.pid), time.monotonic()
        report = json.loads(publisher.stdout.readline())
        cpu1, wall1 = _cpu_s(recorder.pid), time.monotonic()
        publisher.wait(60)
        # the recorder writes what is still queued (a chunk every 0.5 s): wait until the file
        # stops growing, so that a recorder behind the publisher is not cut short
        size, still = -1, 0.0
        while still < 1.5:
            time.sleep(0.25)
            now_size = out.stat().st_size if out.exists() else 0
            still = still + 0.25 if now_size == size else 0.0
            size = now_size
        recorder.terminate()
        recorder.communicate(timeout=60)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(10)
    info = recording_info(out)
    recorded = {t[0]: t[2] for t in info.topics()}
    sent: dict[str, int] = report["sent"]
    lost = sum(max(0, n - recorded.get(t, 0)) for t, n in sent.items())
    total = sum(sent.values())
    key = f"x{scale:g}"
    return {
        f"{key}_load_avg_1min": load,
        f"{key}_offered_msgs_per_s": total / report["elapsed_s"],
        # over the span of its receive times: a recorder behind the publisher takes longer
        f"{key}_recorded_msgs_per_s": sum(recorded.values()) / info.duration_s,
        f"{key}_lost_msgs": float(lost),
        f"{key}_recorder_dropped": float(sum((info.recorder.get("dropped") or {}).values())),
        f"{key}_recorder_seq_gaps_seen": float(sum((info.recorder.get("lost") or {}).values())),
        f"{key}_recorder_cpu_pct_of_core": 100.0 * (cpu1 - cpu0) / (wall1 - wall0),
    }


# --- the writer alone ---------------------------------------------------------------------------


def _writers(n: int, repeats: int, folder: Path) -> dict[str, float]:
    from mcap_protobuf.writer import Writer as ProtobufWriter

    from vind.msg import to_proto

    messages = _messages(n)
    payloads = [(t, encode(m, i), m.stamp_ns) for i, (t, m) in enumerate(messages)]
    protos = [(t, to_proto(m), m.stamp_ns) for t, m in messages]
    types = {
        "imu/gyro": "vind.v1.Twist3D",
        "imu/accel": "vind.v1.Accel3D",
        "pose": "vind.v1.Pose3D",
    }
    best_vind = best_ref = 0.0
    for _ in range(repeats):
        path = folder / "vind.mcap"
        t0 = time.perf_counter()
        w = RecordingWriter(path)
        channels = {
            t: w.channel(t, ty, schema_of(message_class(ty)), "bench", 1) for t, ty in types.items()
        }
        for i, (topic, payload, stamp) in enumerate(payloads):
            w.write(channels[topic], payload, seq=i, receive_ns=stamp + 1000, stamp_ns=stamp)
        w.close()
        best_vind = max(best_vind, len(payloads) / (time.perf_counter() - t0))
        path = folder / "ref.mcap"
        t0 = time.perf_counter()
        with path.open("wb") as f, ProtobufWriter(f) as ref:
            for i, (topic, proto, stamp) in enumerate(protos):
                ref.write_message(
                    topic, proto, log_time=stamp + 1000, publish_time=stamp, sequence=i
                )
        best_ref = max(best_ref, len(protos) / (time.perf_counter() - t0))
    return {
        "writer_vind_msgs_per_s": best_vind,
        "writer_mcap_protobuf_msgs_per_s": best_ref,
        "writer_ratio_vind_over_mcap_protobuf": best_vind / best_ref,
    }


def run(
    scales: tuple[float, ...] = (1.0, 2.0, 4.0, 8.0), duration_s: float = 10.0, repeats: int = 5
) -> dict[str, float]:
    figures: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        figures.update(_writers(20_000 // 2, repeats, folder))
        for scale in scales:
            figures.update(_live(scale, duration_s, folder))
    return figures


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--publisher", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--directory", default="")
    parser.add_argument("--imu-hz", type=float, default=BASE_IMU_HZ)
    parser.add_argument("--pose-hz", type=float, default=BASE_POSE_HZ)
    parser.add_argument("--duration-s", type=float, default=10.0)
    parser.add_argument("--scales", type=float, nargs="+", default=[1.0, 2.0, 4.0, 8.0])
    ns = parser.parse_args()
    if ns.publisher:
        return _publish(ns)
    for key, value in run(tuple(ns.scales), ns.duration_s).items():
        print(f"{key:48s} {value:14.6g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
